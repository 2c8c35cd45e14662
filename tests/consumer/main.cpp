// Built by the consumer_find_package test against the installed flatrate only.
#include <cstdio>

#include "flatrate/allocation/rotor_geometry.hpp"

int main() {
  const flatrate::RotorGeometryD g = flatrate::make_firefly<double>();
  const flatrate::Error e = flatrate::validate(g);
  if (!e.ok()) {
    std::fprintf(stderr, "consumer: %s\n", e.message.c_str());
    return 1;
  }
  std::printf("consumer: firefly with %d rotors, mass %.3f kg\n", g.num_rotors, g.mass);
  return g.num_rotors == 6 ? 0 : 1;
}
