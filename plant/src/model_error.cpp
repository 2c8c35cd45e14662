// flatrate — model error of the plant's vehicle (plant/include/flatrate/plant/model_error.hpp).
#include "flatrate/plant/model_error.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>
#include <string_view>
#include <utility>

#include "../../src/parse_number.hpp"  // locale-independent numbers (internal, header-only)

namespace flatrate {
namespace plant {

namespace {

constexpr double kLimit = 0.5;  // issue 11: every quantity within [-0.5, 0.5]

Error out_of_range(const char* name, double v) {
  return make_error(Status::kInvalidArgument, "model error: %s = %g is outside [-0.5, 0.5]", name, v);
}

bool in_range(double v) { return std::isfinite(v) && v >= -kLimit && v <= kLimit; }

/// Mean distance of the rotor hubs from the body z axis [m] (the arm length).
double mean_arm(const RotorGeometryD& g) {
  double s = 0.0;
  for (int i = 0; i < g.num_rotors; ++i) s += g.rotor(i).p_B.head<2>().norm();
  return g.num_rotors > 0 ? s / g.num_rotors : 0.0;
}

/// Draw the random:F error from its own stream of the seed.
void draw_random(double f, std::uint64_t seed, ModelError* e) {
  std::mt19937_64 rng(seed ^ 0x6d6f64656c457272ULL);  // "modelErr": not the sensors' stream
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  e->mass = f * u(rng);
  e->inertia = f * u(rng);
  e->k_n = f * u(rng);
  e->k_m = f * u(rng);
  e->tau = f * u(rng);
  Eigen::Vector3d d;
  do {
    d = Eigen::Vector3d(u(rng), u(rng), u(rng));
  } while (d.squaredNorm() > 1.0);
  e->com = (f / 5.0) * d;
  e->random_tilt = true;
  e->tilt = 0.0;
  for (int i = 0; i < kMaxRotors; ++i) {
    e->tilt_rotor[static_cast<std::size_t>(i)] = (f / 10.0) * 0.5 * (u(rng) + 1.0);
    e->tilt_azimuth[static_cast<std::size_t>(i)] = M_PI * u(rng);
  }
}

}  // namespace

bool ModelError::none() const {
  if (mass != 0.0 || inertia != 0.0 || k_n != 0.0 || k_m != 0.0 || tau != 0.0 || !com.isZero(0.0) || tilt != 0.0)
    return false;
  if (random_tilt)
    for (double t : tilt_rotor)
      if (t != 0.0) return false;
  return true;
}

Error validate(const ModelError& e) {
  const std::pair<const char*, double> q[] = {{"mass", e.mass},   {"inertia", e.inertia}, {"kn", e.k_n},
                                              {"km", e.k_m},      {"tau", e.tau},         {"com_x", e.com.x()},
                                              {"com_y", e.com.y()}, {"com_z", e.com.z()}, {"tilt", e.tilt}};
  for (const auto& p : q)
    if (!in_range(p.second)) return out_of_range(p.first, p.second);
  if (e.random_tilt)
    for (int i = 0; i < kMaxRotors; ++i) {
      const std::size_t k = static_cast<std::size_t>(i);
      if (!in_range(e.tilt_rotor[k]) || !std::isfinite(e.tilt_azimuth[k])) return out_of_range("tilt", e.tilt_rotor[k]);
    }
  return ok_error();
}

Error parse_model_error(const std::string& spec, std::uint64_t seed, ModelError* out) {
  *out = ModelError();
  const std::string_view all = detail::trim_blanks(spec);
  if (all.empty() || all == "none") return ok_error();
  ModelError e;
  std::size_t pos = 0;
  while (pos <= all.size()) {
    std::size_t comma = all.find(',', pos);
    if (comma == std::string_view::npos) comma = all.size();
    const std::string_view item = detail::trim_blanks(all.substr(pos, comma - pos));
    pos = comma + 1;
    const std::string it(item);
    const bool is_random = item.substr(0, 7) == "random:";
    const std::size_t eq = is_random ? 6 : item.find('=');
    if (eq == std::string_view::npos || eq == 0)
      return make_error(Status::kInvalidArgument,
                        "model error: bad item '%s' (NAME=FRACTION with NAME mass, inertia, kn, km, tau, com_x, "
                        "com_y, com_z, tilt; or random:FRACTION)", it.c_str());
    const std::string name(detail::trim_blanks(item.substr(0, eq)));
    double v = 0.0;
    if (detail::parse_finite_double(item.substr(eq + 1), &v) != detail::NumberParse::kOk)
      return make_error(Status::kInvalidArgument, "model error: '%s' has no finite number", it.c_str());
    if (is_random) {
      if (!(v >= 0.0 && v <= kLimit))
        return make_error(Status::kInvalidArgument, "model error: random:%g is outside [0, 0.5]", v);
      draw_random(v, seed, &e);
      continue;
    }
    if (!in_range(v)) return out_of_range(name.c_str(), v);
    if (name == "mass") {
      e.mass = v;
    } else if (name == "inertia") {
      e.inertia = v;
    } else if (name == "kn" || name == "k_n") {
      e.k_n = v;
    } else if (name == "km" || name == "k_m") {
      e.k_m = v;
    } else if (name == "tau") {
      e.tau = v;
    } else if (name == "com_x") {
      e.com.x() = v;
    } else if (name == "com_y") {
      e.com.y() = v;
    } else if (name == "com_z") {
      e.com.z() = v;
    } else if (name == "tilt") {
      e.tilt = v;
      e.random_tilt = false;
    } else {
      return make_error(Status::kInvalidArgument,
                        "model error: unknown quantity '%s' (mass, inertia, kn, km, tau, com_x, com_y, com_z, tilt, "
                        "random)", name.c_str());
    }
  }
  Error err = validate(e);
  if (!err.ok()) return err;
  *out = e;
  return ok_error();
}

Error apply_model_error(const RotorGeometryD& nominal, const ModelError& e, RotorGeometryD* plant) {
  Error err = validate(e);
  if (!err.ok()) return err;
  RotorGeometryD g = nominal;
  g.mass *= 1.0 + e.mass;
  g.inertia *= 1.0 + e.inertia;
  const Eigen::Vector3d d_B = mean_arm(nominal) * e.com;  // the CoM offset [m]
  for (int i = 0; i < g.num_rotors; ++i) {
    RotorD& r = g.rotor(i);
    r.k_n *= 1.0 + e.k_n;
    r.k_m *= 1.0 + e.k_m;
    r.tau_up *= 1.0 + e.tau;
    r.tau_down *= 1.0 + e.tau;
    if (e.random_tilt) {
      const std::size_t k = static_cast<std::size_t>(i);
      const double phi = e.tilt_azimuth[k];
      // turning about e_z x (cos phi, sin phi, 0) leans the axis towards azimuth phi
      r.axis_B = (Eigen::AngleAxisd(e.tilt_rotor[k], Eigen::Vector3d(-std::sin(phi), std::cos(phi), 0.0)) * r.axis_B)
                     .normalized();
    } else if (e.tilt != 0.0) {
      Eigen::Vector3d radial(r.p_B.x(), r.p_B.y(), 0.0);
      if (radial.norm() > 1e-9) r.axis_B = (Eigen::AngleAxisd(e.tilt, radial.normalized()) * r.axis_B).normalized();
    }
    r.p_B -= d_B;  // hub relative to the plant's true CoM
  }
  g.p_com_root = nominal.p_com_root + d_B;
  err = validate(g);
  if (!err.ok()) return make_error(err.status, "model error: the perturbed vehicle is invalid: %s", err.message.c_str());
  *plant = g;
  return ok_error();
}

std::string model_error_json(const ModelError& e) {
  char buf[512];
  double tilt = e.tilt;
  if (e.random_tilt) {
    tilt = 0.0;
    for (double t : e.tilt_rotor) tilt = std::max(tilt, t);
  }
  std::snprintf(buf, sizeof buf,
                "{\"mass\": %.6g, \"inertia\": %.6g, \"k_n\": %.6g, \"k_m\": %.6g, \"tau\": %.6g, "
                "\"com\": [%.6g, %.6g, %.6g], \"tilt\": %.6g%s}",
                e.mass, e.inertia, e.k_n, e.k_m, e.tau, e.com.x(), e.com.y(), e.com.z(), tilt,
                e.random_tilt ? ", \"tilt_random\": true" : "");
  return buf;
}

}  // namespace plant
}  // namespace flatrate
