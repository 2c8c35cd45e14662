// flatrate firmware replay — the program (issue 23 part 7; docs/embedded.md). The same source runs
// on the Cortex-M4F in qemu and on the host; both print
//
//   T <flight> <tick> <status> <mode> <saturated> <failure mask> <n_1> .. <n_R>   (floats as bits)
//   S <flight> <summary counters>
//
// and the target adds the cost lines (C ...), measured with platform.hpp's counter around each
// entry point of autopilot_calls.hpp. scripts/firmware-compare checks T and S tick for tick.
//
// Each tick k (time (k + 1) ms) replays, in the order of the recording: the IMU sample, the rotor
// speed reading, the poses that arrive in this tick (sampled earlier), then tick(). The flight's
// hold() is given before the first tick and follow() at its follow tick, as when it was recorded.
#include <cstdint>

#include "autopilot_calls.hpp"
#include "data/firefly.hpp"
#include "data/quad.hpp"
#include "format.hpp"
#include "platform.hpp"
#include "replay_data.hpp"
#include "sampler.hpp"

namespace fw {
namespace {

/// The entry points of one vehicle.
struct Calls {
  int (*configure)(int);
  int (*hold)(const float*, float);
  int (*follow)(const void*, float, ApiTime);
  int (*on_imu)(ApiTime, const float*, const float*);
  int (*on_pose)(ApiTime, const float*, const float*);
  int (*on_rotor_speeds)(ApiTime, const float*, int);
  void (*tick)(ApiTime, TickResult*);
};

/// Count, sum and maximum of a cost [counter ticks].
struct Cost {
  std::uint64_t n = 0, sum = 0;
  std::uint32_t max = 0;
  std::int32_t max_at = -1;
  void add(std::uint32_t c, int at) {
    ++n;
    sum += c;
    if (c > max) {
      max = c;
      max_at = at;
    }
  }
};

struct Flight {
  const char* name;
  int pose_latency_us;  // the EKF's expected pose latency option (0: default)
  int rotors;
  int ticks;
  int follow_tick;
  const float* hold;
  fwdata::TickRecords records;
  const fwdata::PoseRecord* poses;
  int num_poses;
  int segments;
  const float* segment_times;
  const float (*coefficients)[3][12];
};

ReplayTrajectory trajectory;  // static: the plan stays valid while followed

std::uint32_t overhead = 0;  // counter ticks of an empty measurement

void put_cost(const char* flight, const char* what, const Cost& c) {
  put("C ");
  put(flight);
  put(" ");
  put(what);
  put(" n=");
  put_u64(c.n);
  put(" sum=");
  put_u64(c.sum);
  put(" max=");
  put_u64(c.max);
  put(" max_at=");
  put_i64(c.max_at);
  put("\n");
}

// The cost of one measured call, less the empty measurement.
inline std::uint32_t net(std::uint32_t a, std::uint32_t b) {
  const std::uint32_t e = counter_elapsed(a, b);
  return e > overhead ? e - overhead : 0u;
}

int run(const Flight& f, const Calls& calls) {
  int failures = 0;
  if (calls.configure(f.pose_latency_us) != 0) {
    put("E ");
    put(f.name);
    put(" configure failed\n");
    return 1;
  }
  calls.hold(f.hold, 0.0f);
  trajectory.set(f.segments, f.segment_times, f.coefficients);
  Cost imu, speeds, pose, pose20, pose250, tick, loop, loop_pose, loop_core;
  std::uint64_t fused = 0, pose_rejected = 0, saturated_ticks = 0, failure_ticks = 0, late250_fused = 0;
  std::uint64_t modes[6] = {};
  int next_pose = 0;
  float w[3], a[3], n[6];
  for (int k = 0; k < f.ticks; ++k) {
    const std::int64_t t_us = static_cast<std::int64_t>(k + 1) * 1000;
    const ApiTime t = api_time(t_us);
    f.records.read(k, w, a, n);
    if (k == f.follow_tick && calls.follow(&trajectory, trajectory.duration(), t) != 0) {
      put("E follow failed\n");
      ++failures;
    }
    std::uint32_t loop_cost = 0;  // everything of this tick
    std::uint32_t core_cost = 0;  // the IMU sample, the poses and tick() (not the speeds)
    std::uint32_t c0 = counter_now();
    calls.on_imu(t, w, a);
    std::uint32_t c1 = counter_now();
    imu.add(net(c0, c1), k);
    loop_cost += net(c0, c1);
    core_cost += net(c0, c1);
    c0 = counter_now();
    calls.on_rotor_speeds(t, n, f.rotors);
    c1 = counter_now();
    speeds.add(net(c0, c1), k);
    loop_cost += net(c0, c1);
    bool had_pose = false;
    while (next_pose < f.num_poses && f.poses[next_pose].arrival_tick == k) {
      const fwdata::PoseRecord& p = f.poses[next_pose++];
      const std::int64_t late_us = t_us - p.t_sample_us;
      const ApiTime ts = api_time(p.t_sample_us);
      c0 = counter_now();
      const int st = calls.on_pose(ts, p.p, p.q);
      c1 = counter_now();
      const std::uint32_t c = net(c0, c1);
      pose.add(c, k);
      if (late_us == 20000) pose20.add(c, k);
      if (late_us == 250000) pose250.add(c, k);
      loop_cost += c;
      core_cost += c;
      had_pose = true;
      if (st == 0) {
        ++fused;
        if (late_us == 250000) ++late250_fused;
      } else {
        ++pose_rejected;
      }
    }
    TickResult r;
    c0 = counter_now();
    calls.tick(t, &r);
    c1 = counter_now();
    tick.add(net(c0, c1), k);
    loop_cost += net(c0, c1);
    core_cost += net(c0, c1);
    loop.add(loop_cost, k);
    loop_core.add(core_cost, k);
    if (had_pose) loop_pose.add(loop_cost, k);
    saturated_ticks += r.saturated != 0u;
    failure_ticks += r.failure_mask != 0u;
    if (r.mode >= 0 && r.mode < 6) ++modes[r.mode];
    put("T ");
    put(f.name);
    put(" ");
    put_u64(static_cast<std::uint64_t>(k));
    put(" ");
    put_i64(r.status);
    put(" ");
    put_i64(r.mode);
    put(" ");
    put_hex(r.saturated);
    put(" ");
    put_hex(r.failure_mask);
    for (int i = 0; i < f.rotors; ++i) {
      put(" ");
      put_bits(r.n[i]);
    }
    put("\n");
  }
  put("S ");
  put(f.name);
  put(" ticks=");
  put_u64(static_cast<std::uint64_t>(f.ticks));
  put(" poses_fused=");
  put_u64(fused);
  put(" poses_not_fused=");
  put_u64(pose_rejected);
  put(" poses_250ms_fused=");
  put_u64(late250_fused);
  put(" saturated_ticks=");
  put_u64(saturated_ticks);
  put(" failure_ticks=");
  put_u64(failure_ticks);
  put(" modes=");
  for (int i = 0; i < 6; ++i) {
    if (i) put(",");
    put_u64(modes[i]);
  }
  put("\n");
  if (counter_available()) {
    put_cost(f.name, "on_imu", imu);
    put_cost(f.name, "on_rotor_speeds", speeds);
    put_cost(f.name, "on_pose", pose);
    put_cost(f.name, "on_pose_20ms", pose20);
    put_cost(f.name, "on_pose_250ms", pose250);
    put_cost(f.name, "tick", tick);
    put_cost(f.name, "loop", loop);
    put_cost(f.name, "loop_with_pose", loop_pose);
    put_cost(f.name, "loop_imu_pose_tick", loop_core);
  }
  return failures;
}

}  // namespace
}  // namespace fw

int main() {
  using namespace fw;
  if (counter_available()) {
    // Calibration: a loop of 2 x 1,000,000 instructions, and the empty measurement.
    std::uint32_t e = 0;
    for (int i = 0; i < 16; ++i) {
      const std::uint32_t a = counter_now();
      const std::uint32_t b = counter_now();
      e += counter_elapsed(a, b);
    }
    overhead = e / 16;
    put("C calibration loop_instructions=2000000 ticks=");
    put_u64(counter_calibrate(1000000));
    put(" empty_ticks=");
    put_u64(overhead);
    put("\n");
  }
  put("Z sizeof_autopilot6=");
  put_u64(fw_sizeof_autopilot6());
  put(" sizeof_autopilot4=");
  put_u64(fw_sizeof_autopilot4());
  put(" storage=");
  put_u64(fw_autopilot_storage_bytes());
  const char* parts[6] = {"ekf", "allocator", "options", "geometry", "output", "trajectory"};
  for (int i = 0; i < 6; ++i) {
    put(" sizeof_");
    put(parts[i]);
    put("=");
    put_u64(fw_sizeof_part(i));
  }
  put("\n");
  const Calls c6 = {fw_configure6, fw_hold6,  fw_follow6, fw_on_imu6, fw_on_pose6, fw_on_rotor_speeds6,
                    fw_tick6};
  const Calls c4 = {fw_configure4, fw_hold4,  fw_follow4, fw_on_imu4, fw_on_pose4, fw_on_rotor_speeds4,
                    fw_tick4};
  namespace ff = fwdata::firefly;
  namespace qd = fwdata::quad;
  // Each flight twice: the EKF's default latency handling (the horizon learns the latency
  // from the poses; a jump to a larger one is refused as too old), and the horizon kept 250 ms
  // behind (PoseEkfOptions::pose_latency), which can fuse every pose of the recording.
  const Flight flights[4] = {
      {"firefly", 0, ff::kRotors, ff::kTicks, ff::kFollowTick, ff::kHold,
       {fw_blob_firefly, fw_blob_firefly_end, ff::kRotors}, ff::kPoseRecords, ff::kPoses, ff::kSegments,
       ff::kSegmentTimes, ff::kCoefficients},
      {"quad", 0, qd::kRotors, qd::kTicks, qd::kFollowTick, qd::kHold, {fw_blob_quad, fw_blob_quad_end, qd::kRotors},
       qd::kPoseRecords, qd::kPoses, qd::kSegments, qd::kSegmentTimes, qd::kCoefficients},
      {"firefly-L250", 250000, ff::kRotors, ff::kTicks, ff::kFollowTick, ff::kHold,
       {fw_blob_firefly, fw_blob_firefly_end, ff::kRotors}, ff::kPoseRecords, ff::kPoses, ff::kSegments,
       ff::kSegmentTimes, ff::kCoefficients},
      {"quad-L250", 250000, qd::kRotors, qd::kTicks, qd::kFollowTick, qd::kHold,
       {fw_blob_quad, fw_blob_quad_end, qd::kRotors}, qd::kPoseRecords, qd::kPoses, qd::kSegments,
       qd::kSegmentTimes, qd::kCoefficients},
  };
  int failures = 0;
  for (const Flight& f : flights) {
    if (f.records.count() != f.ticks) {
      put("E recorded data and headers disagree\n");
      return 2;
    }
    failures += run(f, f.rotors == 6 ? c6 : c4);
  }
  if (counter_available()) {
    put("M stack_high_water=");
    put_u64(stack_high_water());
    put(" heap_high_water=");
    put_u64(heap_high_water());
    put("\n");
  }
  put(failures == 0 ? "END ok\n" : "END failed\n");
  out_flush();
  return failures == 0 ? 0 : 1;
}
