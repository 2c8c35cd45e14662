// flatrate firmware replay — the one file that calls flatrate::Autopilot (autopilot_calls.hpp).
#include "autopilot_calls.hpp"

#include <new>
#include <type_traits>
#include <utility>

#include <flatrate/autopilot/autopilot.hpp>

#include "data/quad.hpp"
#include "sampler.hpp"

namespace fw {
namespace {

using Ap6 = flatrate::Autopilot<float, 6>;
using Ap4 = flatrate::Autopilot<float, 4>;
using Trajectory = ReplayTrajectory;

constexpr unsigned kStorage = sizeof(Ap6) > sizeof(Ap4) ? sizeof(Ap6) : sizeof(Ap4);
constexpr unsigned kAlign = alignof(Ap6) > alignof(Ap4) ? alignof(Ap6) : alignof(Ap4);
alignas(kAlign) unsigned char storage[kStorage];
int which = 0;  // rotors of the autopilot living in storage (0: none)

template <int R>
flatrate::Autopilot<float, R>& ap() {
  return *std::launder(reinterpret_cast<flatrate::Autopilot<float, R>*>(storage));
}

// Construct the autopilot for R rotors in the storage (the previous one has a trivial end:
// Eigen fixed-size members only; its destructor is run anyway).
template <int R>
flatrate::Autopilot<float, R>& make() {
  if (which == 6) ap<6>().~Ap6();
  if (which == 4) ap<4>().~Ap4();
  which = R;
  return *new (storage) flatrate::Autopilot<float, R>();
}

flatrate::RotorGeometry<float> quad_geometry() {
  namespace q = fwdata::quad;
  flatrate::RotorGeometry<float> g;
  g.mass = q::kMass;
  for (int i = 0; i < 9; ++i) g.inertia(i / 3, i % 3) = q::kInertia[i];
  for (int i = 0; i < q::kRotors; ++i) {
    const fwdata::RotorRecord& r = q::kRotorRecords[i];
    flatrate::Rotor<float> o;
    o.p_B = Eigen::Vector3f(r.p_B[0], r.p_B[1], r.p_B[2]);
    o.axis_B = Eigen::Vector3f(r.axis_B[0], r.axis_B[1], r.axis_B[2]);
    o.spin = r.spin;
    o.k_n = r.k_n;
    o.k_m = r.k_m;
    o.n_min = r.n_min;
    o.n_max = r.n_max;
    o.tau_up = r.tau_up;
    o.tau_down = r.tau_down;
    g.add_rotor(o);
  }
  return g;
}

// pose_latency_us: the EKF's expected pose latency (PoseEkfOptions::pose_latency; 0: the
// default, learnt from the measurements).
template <int R>
int configure(const flatrate::RotorGeometry<float>& g, int pose_latency_us) {
  typename flatrate::Autopilot<float, R>::Options options;
  options.ekf.pose_latency = static_cast<float>(pose_latency_us) * 1e-6f;
  return static_cast<int>(make<R>().configure(g, options).status);
}


template <int R>
int on_imu(ApiTime t, const float* w, const float* f) {
  return static_cast<int>(ap<R>().on_imu(t, Eigen::Vector3f(w[0], w[1], w[2]), Eigen::Vector3f(f[0], f[1], f[2])));
}

// hold, follow, on_pose and on_rotor_speeds are the rotor-count-independent core's (detail::AutopilotCore, the
// base of both Autopilots): one out-of-line body each for both vehicles.
using Core = flatrate::detail::AutopilotCore<float, Ap6::Ekf>;
static_assert(std::is_base_of<Core, Ap6>::value && std::is_base_of<Core, Ap4>::value, "one core for both");

__attribute__((noinline, cold)) int hold_core(Core& core, const float* p, float yaw) {
  return static_cast<int>(core.hold(Eigen::Vector3f(p[0], p[1], p[2]), yaw).status);
}

template <int R>
int hold(const float* p, float yaw) {
  return hold_core(ap<R>(), p, yaw);
}

__attribute__((noinline, cold)) int follow_core(Core& core, const void* trajectory, float duration, ApiTime t_start) {
  return static_cast<int>(core.follow(&Trajectory::sample, trajectory, duration, false, t_start).status);
}

template <int R>
int follow(const void* trajectory, float duration, ApiTime t_start) {
  return follow_core(ap<R>(), trajectory, duration, t_start);
}

__attribute__((noinline)) int on_pose_core(Core& core, ApiTime t, const float* p, const float* q) {
  return static_cast<int>(
      core.on_pose(t, Eigen::Vector3f(p[0], p[1], p[2]), Eigen::Quaternionf(q[0], q[1], q[2], q[3])));
}

template <int R>
int on_pose(ApiTime t, const float* p, const float* q) {
  return on_pose_core(ap<R>(), t, p, q);
}

__attribute__((noinline)) int on_rotor_speeds_core(Core& core, ApiTime t, const float* n, int num) {
  return static_cast<int>(core.on_rotor_speeds(t, n, num));
}

template <int R>
int on_rotor_speeds(ApiTime t, const float* n, int num) {
  return on_rotor_speeds_core(ap<R>(), t, n, num);
}

template <int R>
void tick(ApiTime t, TickResult* out) {
  const typename flatrate::Autopilot<float, R>::Output o = ap<R>().tick(t);
  for (int i = 0; i < R; ++i) out->n[i] = o.n(i);
  out->status = static_cast<int>(o.status);
  out->mode = static_cast<int>(o.mode);
  out->saturated = o.saturated;
  out->failure_mask = o.failure_mask;
  out->autopilot_flags = o.autopilot_flags;
}

}  // namespace
}  // namespace fw

// externally_visible: this file is compiled with -fwhole-program (CMakeLists.txt): everything
// else in it is local to it, so that GCC sees which functions only configuration code calls.
#define FW_NOINLINE __attribute__((noinline, used, externally_visible))
// Configuration-time entry points (configure, hold, follow): optimized for size, as the
// library's own configure-time functions are (FLATRATE_COLD).
#define FW_COLD __attribute__((noinline, used, cold, externally_visible))
#define FW_EXPORT __attribute__((externally_visible))

extern "C" {
FW_COLD int fw_configure6(int pose_latency_us) {
  return fw::configure<6>(flatrate::make_firefly<float>(), pose_latency_us);
}
FW_COLD int fw_hold6(const float p[3], float yaw) { return fw::hold<6>(p, yaw); }
FW_COLD int fw_follow6(const void* tr, float d, fw::ApiTime t0) { return fw::follow<6>(tr, d, t0); }
FW_NOINLINE int fw_on_imu6(fw::ApiTime t, const float w[3], const float f[3]) { return fw::on_imu<6>(t, w, f); }
FW_NOINLINE int fw_on_pose6(fw::ApiTime t, const float p[3], const float q[4]) { return fw::on_pose<6>(t, p, q); }
FW_NOINLINE int fw_on_rotor_speeds6(fw::ApiTime t, const float* n, int num) {
  return fw::on_rotor_speeds<6>(t, n, num);
}
FW_NOINLINE void fw_tick6(fw::ApiTime t, fw::TickResult* out) { fw::tick<6>(t, out); }

FW_COLD int fw_configure4(int pose_latency_us) { return fw::configure<4>(fw::quad_geometry(), pose_latency_us); }
FW_COLD int fw_hold4(const float p[3], float yaw) { return fw::hold<4>(p, yaw); }
FW_COLD int fw_follow4(const void* tr, float d, fw::ApiTime t0) { return fw::follow<4>(tr, d, t0); }
FW_NOINLINE int fw_on_imu4(fw::ApiTime t, const float w[3], const float f[3]) { return fw::on_imu<4>(t, w, f); }
FW_NOINLINE int fw_on_pose4(fw::ApiTime t, const float p[3], const float q[4]) { return fw::on_pose<4>(t, p, q); }
FW_NOINLINE int fw_on_rotor_speeds4(fw::ApiTime t, const float* n, int num) {
  return fw::on_rotor_speeds<4>(t, n, num);
}
FW_NOINLINE void fw_tick4(fw::ApiTime t, fw::TickResult* out) { fw::tick<4>(t, out); }

FW_EXPORT unsigned fw_autopilot_storage_bytes() { return fw::kStorage; }
// The parts of the 6-rotor autopilot (through its public types and accessors).
FW_EXPORT unsigned fw_sizeof_part(int part) {
  using Ap = fw::Ap6;
  switch (part) {
    case 0: return sizeof(std::decay_t<decltype(std::declval<const Ap&>().ekf())>);
    case 1: return sizeof(std::decay_t<decltype(std::declval<const Ap&>().allocator())>);
    case 2: return sizeof(Ap::Options);
    case 3: return sizeof(flatrate::RotorGeometry<float>);
    case 4: return sizeof(Ap::Output);
    case 5: return sizeof(fw::Trajectory);
    default: return 0;
  }
}
FW_EXPORT unsigned fw_sizeof_autopilot6() { return sizeof(fw::Ap6); }
FW_EXPORT unsigned fw_sizeof_autopilot4() { return sizeof(fw::Ap4); }
}
