// Fuzz target: the C ABI entry points that take arrays and structs (flatrate.h):
// flatrate_trajectory_plan (waypoint array + options struct) and the sampling functions,
// flatrate_vehicle_allocate (u_i array + failure mask), flatrate_controller_step
// (reference and state structs with any bit pattern, any struct_size), and
// flatrate_reference_from_sample. The first byte picks the entry point; the rest fills its
// arguments. Properties: no crash, no sanitizer report; every status is a known one and a
// non-zero status has a message; outputs are finite whenever the call succeeds;
// controller_step always writes a finite command with rotor speeds in [0, n_max] once its
// handle and output are valid. The Autopilot's events are fuzz_autopilot.cpp's (a target of
// their own: creating an autopilot per input costs ~50 calls here). (There is no C "vehicle from
// arrays" entry point yet; vehicles come from URDF, fuzzed by fuzz_urdf.)
#include <cmath>
#include <cstdint>
#include <cstring>
#include <initializer_list>

#include "flatrate/flatrate.h"
#include "fuzz_c_util.hpp"

namespace {

using flatrate::fuzz::Bytes;

using flatrate::fuzz::check_status;
using flatrate::fuzz::size_for;
using flatrate::fuzz::vehicle;

// One controller for the whole run.
flatrate_controller* controller() {
  static flatrate_controller* c = [] {
    flatrate_controller* p = nullptr;
    FLATRATE_FUZZ_CHECK(flatrate_controller_create(vehicle(), nullptr, &p) == FLATRATE_OK);
    return p;
  }();
  return c;
}

void fuzz_plan(Bytes& in) {
  const int dims = (in.byte() & 1) ? 4 : 3;
  const int n = in.byte() % 9;  // 0..8 waypoints (the planner's cost grows with them)
  double w[8 * 4];
  for (int i = 0; i < n * dims; ++i) w[i] = in.number();
  flatrate_plan_options o;
  flatrate_plan_options_init(&o);
  o.struct_size = size_for(in, sizeof o);
  o.cost = static_cast<int32_t>(in.byte() % 6);
  o.order = static_cast<int32_t>(5 + in.byte() % 8);
  o.continuity = static_cast<int32_t>(static_cast<int8_t>(in.byte()) % 8);
  o.rest = static_cast<int32_t>(static_cast<int8_t>(in.byte()) % 6);
  o.max_velocity = in.number();
  o.max_acceleration = in.number();
  o.max_jerk = (in.byte() & 1) ? in.number() : 0;
  o.max_snap = (in.byte() & 1) ? in.number() : 0;
  o.per_axis = in.byte() & 1;
  o.reduce_total_time = in.byte() & 1;
  double times[8];
  if (in.byte() & 1) {
    o.num_segment_times = in.byte() % 9;
    for (int i = 0; i < 8; ++i) times[i] = in.number();
    o.segment_times = times;
  }
  flatrate_trajectory* tr = nullptr;
  const int rc = flatrate_trajectory_plan(w, n, dims, (in.byte() & 7) ? &o : nullptr, &tr);
  check_status(rc);
  if (rc < 0) {
    FLATRATE_FUZZ_CHECK(tr == nullptr);
    return;
  }
  FLATRATE_FUZZ_CHECK(tr != nullptr);
  flatrate_trajectory_info info;
  info.struct_size = sizeof info;
  // The maxima are certified here, on the first get_info: a plan whose maxima overflow
  // (waypoints near 1e100 with segment times near 1e-20: the squared snap is 1e360) is
  // reported as NUMERICAL_ERROR, with the struct still written; otherwise they are finite.
  const int ri = flatrate_trajectory_get_info(tr, &info);
  check_status(ri);
  FLATRATE_FUZZ_CHECK(ri == FLATRATE_OK || ri == FLATRATE_NUMERICAL_ERROR);
  FLATRATE_FUZZ_CHECK(std::isfinite(info.total_time) && info.total_time > 0 && std::isfinite(info.cost));
  if (ri == FLATRATE_OK)
    for (double m : info.max_norm) FLATRATE_FUZZ_CHECK(std::isfinite(m) && m >= 0);
  FLATRATE_FUZZ_CHECK(info.num_segments == n - 1 && info.dims == dims);
  // Sampling at fuzzed times, and a batch.
  double ts[4];
  for (double& t : ts) t = in.number();
  double rows[4 * FLATRATE_SAMPLE_COLUMNS];
  const int rs = flatrate_trajectory_sample_times(tr, ts, 4, rows, 4 * FLATRATE_SAMPLE_COLUMNS);
  check_status(rs);
  if (rs == FLATRATE_OK)
    for (int i = 0; i < 4; ++i)
      for (int c = 1; c < FLATRATE_SAMPLE_COLUMNS; ++c) FLATRATE_FUZZ_CHECK(std::isfinite(rows[i * FLATRATE_SAMPLE_COLUMNS + c]));
  const int64_t count = in.raw<int64_t>();
  // The capacity may be short (an error) but never larger than the buffer: a caller who
  // lies about its buffer is beyond any check.
  const int64_t capacity = (in.byte() & 1) ? 4 * FLATRATE_SAMPLE_COLUMNS : in.byte() % (4 * FLATRATE_SAMPLE_COLUMNS + 1);
  check_status(flatrate_trajectory_sample_uniform(tr, in.number(), in.number(), count, rows, capacity));
  flatrate_sample s;
  s.struct_size = size_for(in, sizeof s);
  const int r1 = flatrate_trajectory_sample(tr, in.number(), &s);
  check_status(r1);
  if (r1 == FLATRATE_OK) {
    FLATRATE_FUZZ_CHECK(std::isfinite(s.p[0]) && std::isfinite(s.snap[2]));
    flatrate_reference ref;
    ref.struct_size = size_for(in, sizeof ref);
    check_status(flatrate_reference_from_sample(&s, &ref));
  }
  FLATRATE_FUZZ_CHECK(flatrate_trajectory_destroy(tr) == FLATRATE_OK);
}

void fuzz_allocate(Bytes& in) {
  double u[4];
  for (double& x : u) x = in.number() * 40;
  const uint32_t mask = (in.byte() < 200) ? (in.byte() & 0x3F) : in.raw<uint32_t>();
  double n[6] = {-1, -1, -1, -1, -1, -1};
  flatrate_allocation res;
  res.struct_size = size_for(in, sizeof res);
  const int rc = flatrate_vehicle_allocate(vehicle(), u, mask, n, 6, (in.byte() & 1) ? &res : nullptr);
  check_status(rc);
  if (rc >= 0)
    for (double x : n) FLATRATE_FUZZ_CHECK(std::isfinite(x) && x >= 0 && x <= 838 * (1 + 1e-9));
}

void fuzz_step(Bytes& in) {
  flatrate_reference ref;
  flatrate_state st;
  const uint8_t how = in.byte();
  if (how & 1) {
    in.fill(&ref, sizeof ref);  // any bit pattern
  } else {
    std::memset(&ref, 0, sizeof ref);
    for (double* f : {ref.p, ref.v, ref.a, ref.j, ref.snap})
      for (int i = 0; i < 3; ++i) f[i] = in.number();
    ref.yaw = in.number();
    ref.yaw_rate = in.number();
  }
  if (how & 2) {
    in.fill(&st, sizeof st);
  } else {
    std::memset(&st, 0, sizeof st);
    for (double* f : {st.p_W, st.v_W, st.a_W, st.w_B})
      for (int i = 0; i < 3; ++i) f[i] = in.number();
    for (double& q : st.q_WB) q = in.number();
  }
  ref.struct_size = size_for(in, sizeof ref);
  st.struct_size = size_for(in, sizeof st);
  flatrate_command cmd;
  cmd.struct_size = sizeof cmd;
  const double dt = in.number();
  if (in.byte() == 255) check_status(flatrate_controller_reset(controller()));
  if (in.byte() == 255) check_status(flatrate_controller_set_failure_mask(controller(), in.byte() & 0x3F));
  const int rc = flatrate_controller_step(controller(), (how & 4) ? nullptr : &ref, (how & 8) ? nullptr : &st, dt, &cmd);
  check_status(rc);
  const bool sizes_ok = (how & 4 || ref.struct_size == sizeof ref) && (how & 8 || st.struct_size == sizeof st);
  if (sizes_ok) {  // a command is written (the safe one on bad input)
    FLATRATE_FUZZ_CHECK(cmd.num_rotors == 6);
    if (!(how & 12)) FLATRATE_FUZZ_CHECK(cmd.status == rc);  // with a NULL input rc says so instead
    FLATRATE_FUZZ_CHECK(std::isfinite(cmd.thrust));
    for (int i = 0; i < 3; ++i) FLATRATE_FUZZ_CHECK(std::isfinite(cmd.w_B[i]));
    for (int i = 0; i < 6; ++i) FLATRATE_FUZZ_CHECK(std::isfinite(cmd.n[i]) && cmd.n[i] >= 0 && cmd.n[i] <= 838 * (1 + 1e-9));
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  Bytes in(data, size);
  switch (in.byte() % 3) {
    case 0: fuzz_plan(in); break;
    case 1: fuzz_allocate(in); break;
    default: fuzz_step(in); break;
  }
  return 0;
}
