// flatrate firmware replay — sizes of the Autopilot on the host (the target prints its own):
// float and double, 6 and 4 rotors. Only the class layouts are instantiated here.
#include <cstdio>

#include <flatrate/autopilot/autopilot.hpp>

extern "C" void fw_print_host_sizes() {
  std::printf("H sizeof_autopilot_float6=%zu sizeof_autopilot_float4=%zu sizeof_autopilot_double6=%zu "
              "sizeof_autopilot_double4=%zu\n",
              sizeof(flatrate::Autopilot<float, 6>), sizeof(flatrate::Autopilot<float, 4>),
              sizeof(flatrate::Autopilot<double, 6>), sizeof(flatrate::Autopilot<double, 4>));
}
