// autopilot_cost --ticks N [--what tick|imu|all] [--dynamic] [--model FILE.urdf]
//
// A plain program for counting instructions per Autopilot step with callgrind
// (scripts/callgrind-autopilot): the FireFly from examples/models/firefly.urdf, holding a point,
// fed a table of 256 IMU samples around hover built once before the loop (and, with --what all,
// a pose every 50th tick, as the paper's 20 Hz motion capture at 1 kHz), a few mm from the hold point so
// that nothing saturates (the allocation on its fast path, as in a hover). Per iteration:
//   tick: Autopilot::tick only (estimate read, mode, reference, inversion outer loop, rate loop,
//         allocation); imu: on_imu + tick (the EKF prediction too); all: + the pose updates.
// Running it for two N and dividing the difference removes start-up.
#include <cmath>
#include <cstdio>
#include <cstring>
#include <memory>
#include <string>
#include <vector>

#include "flatrate/autopilot/autopilot.hpp"
#include "flatrate/urdf.hpp"

namespace {

using namespace flatrate;

int usage(const char* why) {
  std::fprintf(stderr, "autopilot_cost: %s (usage: autopilot_cost --ticks N [--what tick|imu|all] [--dynamic] "
               "[--model F])\n", why);
  return 2;
}

template <int Rotors>
int run(const RotorGeometryD& g, long ticks, const std::string& what) {
  auto ap = std::make_unique<Autopilot<double, Rotors>>();
  if (!ap->configure(g).ok()) return usage("autopilot rejected the geometry");
  const Eigen::Vector3d p0(0, 0, 1);
  ap->initialize(0.0, p0, Eigen::Quaterniond::Identity());
  ap->hold(Eigen::Vector3d(0.005, -0.003, 1.002), 0.01);  // mm off: the fast path, as in flight
  // the input table: hover readings with zero-mean noise (the sign alternates every sample),
  // so that the open-loop estimate stays at the hold point as a hovering vehicle's would
  std::vector<Eigen::Vector3d> w(256), f(256);
  for (int k = 0; k < 256; ++k) {
    const double s = (k & 1) ? -1.0 : 1.0, a = std::sin(0.0245 * k), b = std::cos(0.031 * k);
    w[static_cast<std::size_t>(k)] = s * Eigen::Vector3d(0.002 * a, -0.0015 * b, 0.001 * a * b);
    f[static_cast<std::size_t>(k)] = Eigen::Vector3d(0, 0, 9.81) + s * Eigen::Vector3d(0.005 * b, 0.004 * a, 0.01 * a);
  }
  ap->on_imu(1e-3, w[0], f[0]);  // tick-only runs on this sample's bias-corrected readings
  const bool imu = what != "tick", poses = what == "all";
  double sink = 0;
  double t = 1e-3;
  for (long i = 0; i < ticks; ++i) {
    t += 1e-3;
    const std::size_t k = static_cast<std::size_t>(i & 255);
    if (imu) ap->on_imu(t, w[k], f[k]);
    if (poses && i % 50 == 49) ap->on_pose(t, p0, Eigen::Quaterniond::Identity());
    const AutopilotOutput<double, Rotors> o = ap->tick(t);
    sink += o.n(0);
  }
  std::printf("%.6g\n", sink);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  long ticks = 0;
  std::string what = "imu", model = std::string(FLATRATE_MODELS_DIR) + "/firefly.urdf";
  bool dynamic = false;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--ticks" && i + 1 < argc)
      ticks = std::atol(argv[++i]);
    else if (a == "--what" && i + 1 < argc)
      what = argv[++i];
    else if (a == "--model" && i + 1 < argc)
      model = argv[++i];
    else if (a == "--dynamic")
      dynamic = true;
    else
      return usage("unknown argument");
  }
  if (ticks <= 0) return usage("--ticks N > 0 is required");
  if (what != "tick" && what != "imu" && what != "all") return usage("--what is tick, imu or all");
  RotorGeometryD g;
  const Error e = load_urdf_geometry(model, &g);
  if (!e.ok()) return usage(e.message.c_str());
  if (dynamic) return run<Eigen::Dynamic>(g, ticks, what);
  if (g.num_rotors != 6) return usage("the fixed-size build is for 6 rotors: use --dynamic");
  return run<6>(g, ticks, what);
}
