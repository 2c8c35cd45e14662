// Closed-loop flight tests (plant/include/flatrate/plant/flight.hpp, issue 6). Every flight is
// seeded, so the numbers are reproducible; the bounds are the issue's targets where it gives
// one (hover, noise-free hover, diagonal z, rotor failure) and the measured value with a
// margin where it gives none (square, dropout), as docs/flight.md lists.
#include "flatrate/plant/flight.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

namespace fp = flatrate::plant;
using flatrate::Status;

namespace {

const std::string kFirefly = std::string(FLATRATE_MODELS_DIR) + "/firefly.urdf";

fp::FlightConfig config(const std::string& scenario, fp::ControllerType c = fp::ControllerType::kInversion) {
  fp::FlightConfig cfg;
  cfg.urdf_path = kFirefly;
  cfg.scenario = scenario;
  cfg.controller = c;
  cfg.seed = 1;
  return cfg;
}

fp::FlightMetrics fly_ok(const fp::FlightConfig& cfg) {
  fp::FlightMetrics m;
  const flatrate::Error e = fp::fly(cfg, &m);
  EXPECT_TRUE(e.ok()) << e.message.c_str();
  return m;
}

}  // namespace

// Paper Sec. V-A: hover at 1 m for 60 s with the paper's noise (pose 20 Hz, sigma 1 cm).
// Targets: RMS <= 2.2 cm, max <= 6.1 cm.
TEST(Flight, HoverWithPaperNoise) {
  const fp::FlightMetrics m = fly_ok(config("hover"));
  EXPECT_FALSE(m.crashed) << m.crash_reason;
  EXPECT_NEAR(m.duration, 60.0, 1e-6);
  EXPECT_LE(m.rms_position_error, 0.022);
  EXPECT_LE(m.max_position_error, 0.061);
  EXPECT_GT(m.rms_position_error, 0.0);  // noise must show
  EXPECT_EQ(m.max_speed, 0.0);           // the reference stands still
  EXPECT_FALSE(m.has_event);
}

// Issue 27 part 4 (finding N15): rotor vibration of 6 m/s^2 RMS per axis on the IMU (0.06 rad/s
// on the gyroscope; plant/include/flatrate/plant/imu_vibration.hpp). The EKF adapts its noise
// model: at most 5 % of the poses gated (the target; measured 0.3-3.3 %, most at the onset),
// never a degraded mode, the estimate within 3 cm RMS of the truth (measured 1.2-1.3 cm over
// seeds 1-3, bench/README.md). The tracking error, 4-5 cm RMS, is the vibration's path through
// the controller's measured acceleration and rates (bound 10 cm). Without the adaptation the
// same hover gates most poses and loses its position (the finding).
TEST(Flight, VibrationKeepsThePosesAndThePosition) {
  for (const char* sc : {"hover", "diagonal"}) {
    fp::FlightConfig cfg = config(sc);
    cfg.vibration = 6.0;
    if (std::string(sc) == "hover") cfg.duration = 10.0;
    const fp::FlightMetrics m = fly_ok(cfg);
    const double gated = double(m.poses_gated) / double(m.poses_gated + m.poses_fused);
    EXPECT_FALSE(m.crashed) << sc << ": " << m.crash_reason;
    EXPECT_LE(gated, 0.05) << sc;
    EXPECT_EQ(m.degraded_time, 0.0) << sc;
    EXPECT_GE(m.noise_adaptations, 1) << sc;
    EXPECT_LT(m.rms_estimation_error, 0.03) << sc;
    EXPECT_LT(m.rms_position_error, 0.10) << sc;
    EXPECT_GT(m.poses_fused, 150) << sc;
  }
  fp::FlightConfig off = config("hover");
  off.vibration = 6.0;
  off.duration = 10.0;
  off.ekf_adaptation = false;
  const fp::FlightMetrics b = fly_ok(off);
  EXPECT_GT(double(b.poses_gated) / double(b.poses_gated + b.poses_fused), 0.2);
  EXPECT_TRUE(b.crashed || b.degraded_time > 0.0);
  EXPECT_GT(b.rms_estimation_error, 0.1);
}

// Without noise the hover error must stay below 0.5 cm RMS.
TEST(Flight, HoverWithoutNoise) {
  fp::FlightConfig cfg = config("hover");
  cfg.noise = false;
  cfg.duration = 20.0;
  const fp::FlightMetrics m = fly_ok(cfg);
  EXPECT_FALSE(m.crashed) << m.crash_reason;
  EXPECT_LE(m.rms_position_error, 0.005);
}

// The noise-free hover has nothing to reject (its error is round-off), so hold a moving
// flight to the same 0.5 cm as well: the diagonal without noise (measured 0.14 cm).
TEST(Flight, DiagonalWithoutNoise) {
  fp::FlightConfig cfg = config("diagonal");
  cfg.noise = false;
  const fp::FlightMetrics m = fly_ok(cfg);
  EXPECT_FALSE(m.crashed) << m.crash_reason;
  EXPECT_GT(m.max_tilt, 0.1);
  EXPECT_LE(m.rms_position_error, 0.005);
}

// Fig. 6: the 3 m diagonal flight; the height error stays within 2 cm while the attitude changes.
TEST(Flight, DiagonalHeightError) {
  const fp::FlightMetrics m = fly_ok(config("diagonal"));
  EXPECT_FALSE(m.crashed) << m.crash_reason;
  EXPECT_LE(m.max_z_error, 0.02);
  EXPECT_GT(m.max_tilt, 0.1);     // the attitude really changes (> 5.7 deg)
  EXPECT_LE(m.max_speed, 2.0 + 1e-3);  // planner limits of the flight
  EXPECT_GT(m.max_speed, 1.0);
  // no bound in the issue: measured 1.14 cm RMS / 2.06 cm max (seed 1), margin ~1.7x
  EXPECT_LE(m.rms_position_error, 0.02);
  EXPECT_LE(m.max_position_error, 0.035);
}

// Fig. 7/8: the 1.5 m square, minimum snap. No bound in the issue: measured 1.20 cm RMS,
// 2.06 cm max (seed 1).
TEST(Flight, SquareSnap) {
  const fp::FlightMetrics m = fly_ok(config("square-snap"));
  EXPECT_FALSE(m.crashed) << m.crash_reason;
  EXPECT_LE(m.rms_position_error, 0.02);
  EXPECT_LE(m.max_position_error, 0.05);
  EXPECT_GT(m.max_speed, 1.0);
}

// The hexacopter loses rotor 1 in hover: altitude loss <= 0.5 m, lateral deviation <= 0.5 m,
// back within 0.1 m in 5 s, no crash.
TEST(Flight, RotorFailure) {
  fp::FlightConfig cfg = config("rotor-failure");
  cfg.duration = 8.0;
  const fp::FlightMetrics m = fly_ok(cfg);
  EXPECT_FALSE(m.crashed) << m.crash_reason;
  ASSERT_TRUE(m.has_event);
  EXPECT_LE(m.altitude_loss, 0.5);
  EXPECT_LE(m.lateral_deviation, 0.5);
  EXPECT_GE(m.recovery_time, 0.0);  // -1 would mean never back
  EXPECT_LE(m.recovery_time, 5.0);
  EXPECT_GT(m.max_position_error, 0.0);
}

// The same failure, every controller: the library handles it (issue 9): the Autopilot detects
// the stopped rotor from its speed readings, the Allocator gives yaw up, the outer loops follow
// the heading. The issue-6 target: never beyond 0.1 m. The log's mode column (5 = rotor
// failure) shows the autopilot knew, and when.
TEST(Flight, RotorFailureHandledByTheLibraryEveryController) {
  for (fp::ControllerType c : {fp::ControllerType::kInversion, fp::ControllerType::kSe3, fp::ControllerType::kCascade}) {
    fp::FlightConfig cfg = config("rotor-failure", c);
    cfg.duration = 6.0;
    cfg.log_decimation = 1;
    cfg.log_path = ::testing::TempDir() + "flight_test_failure.csv";
    const fp::FlightMetrics m = fly_ok(cfg);
    EXPECT_FALSE(m.crashed) << m.crash_reason;
    EXPECT_LE(m.altitude_loss, 0.1) << fp::controller_name(c);
    EXPECT_LE(m.lateral_deviation, 0.1) << fp::controller_name(c);
    std::ifstream in(cfg.log_path);
    std::string header, row;
    ASSERT_TRUE(static_cast<bool>(std::getline(in, header)));
    // the column index of "mode"
    int col = 0, mode_col = -1;
    for (std::size_t a = 0, b; a <= header.size(); a = b + 1, ++col) {
      b = header.find(',', a);
      if (b == std::string::npos) b = header.size();
      if (header.compare(a, b - a, "mode") == 0) mode_col = col;
    }
    ASSERT_GE(mode_col, 0);
    double t_detect = -1.0;
    while (std::getline(in, row)) {
      std::stringstream ss(row);
      std::string cell;
      double t = 0;
      for (int i = 0; std::getline(ss, cell, ','); ++i) {
        if (i == 0) t = std::stod(cell);
        if (i == mode_col && cell == "5" && t_detect < 0) t_detect = t;
      }
    }
    // settle 5 s + the event at 2 s; the FireFly's rotor spins down with tau 25 ms
    EXPECT_GT(t_detect, 7.0 + 0.04) << fp::controller_name(c);
    EXPECT_LT(t_detect, 7.0 + 0.15) << fp::controller_name(c);
    std::remove(cfg.log_path.c_str());
  }
}

// Replanning in flight (issue 25 part 5): the `replan` scenario, a new goal every 0.5 s for
// 10 s, each planned from the autopilot's reference and handed over there, with the paper's
// noise on the FireFly and the X quadrotor. Each of the 20 goals is handed over or refused (a
// turn the limits cannot make from the state there: INFEASIBLE, the flight goes on with the
// current trajectory); most are handed over; the tracking is within the issue's 2 cm RMS; and at
// each scheduled tick the rotor commands change by no more than the largest tick-to-tick change
// at the flight's other ticks.
TEST(Flight, ReplanEveryHalfSecondTracksAndHandsOverWithoutAStep) {
  for (const char* model : {"firefly.urdf", "quadrotor_x.urdf"}) {
    fp::FlightConfig cfg = config("replan");
    cfg.urdf_path = std::string(FLATRATE_MODELS_DIR) + "/" + model;
    cfg.log_decimation = 1;
    cfg.log_path = ::testing::TempDir() + "flight_test_replan.csv";
    const fp::FlightMetrics m = fly_ok(cfg);
    EXPECT_FALSE(m.crashed) << model << ": " << m.crash_reason;
    EXPECT_EQ(m.replans + m.replans_refused, 20) << model;
    EXPECT_GE(m.replans, 15) << model;  // measured 18 (16 without the replanner's 10 % headroom)
    EXPECT_LE(m.rms_position_error, 0.02) << model;
    // the commands' tick-to-tick change, at the hand-overs (settle 5 s + 0.5 k) and elsewhere
    std::ifstream in(cfg.log_path);
    std::string header, row;
    ASSERT_TRUE(static_cast<bool>(std::getline(in, header)));
    int col = 0, first_n = -1, num_n = 0;
    for (std::size_t a = 0, b; a <= header.size(); a = b + 1, ++col) {
      b = header.find(',', a);
      if (b == std::string::npos) b = header.size();
      if (header.compare(a, 5, "n_cmd") == 0) {
        if (first_n < 0) first_n = col;
        ++num_n;
      }
    }
    ASSERT_GT(num_n, 0);
    std::vector<double> prev;
    double at_handover = 0, elsewhere = 0;
    int handovers_seen = 0;
    while (std::getline(in, row)) {
      std::stringstream ss(row);
      std::string cell;
      double t = 0;
      std::vector<double> n;
      for (int i = 0; std::getline(ss, cell, ','); ++i) {
        if (i == 0) t = std::stod(cell);
        if (i >= first_n && i < first_n + num_n) n.push_back(std::stod(cell));
      }
      if (!prev.empty() && t > 5.0) {
        double step = 0;
        for (int i = 0; i < num_n; ++i) step = std::max(step, std::abs(n[i] - prev[i]));
        const double k = (t - 5.0) / 0.5;
        const bool handover = std::abs(k - std::round(k)) * 0.5 < 0.5e-3 && std::round(k) >= 1 && std::round(k) <= 20;
        if (handover) {
          at_handover = std::max(at_handover, step);
          ++handovers_seen;
        } else {
          elsewhere = std::max(elsewhere, step);
        }
      }
      prev = n;
    }
    EXPECT_EQ(handovers_seen, 20) << model;
    EXPECT_LE(at_handover, elsewhere) << model;
    std::printf("[flight] replan %s: RMS %.4f m, %d hand-overs, %d refused, largest command step at one %.2f rad/s, "
                "elsewhere %.2f rad/s\n",
                model, m.rms_position_error, m.replans, m.replans_refused, at_handover, elsewhere);
    std::remove(cfg.log_path.c_str());
  }
}

// Issue 13 part 2: the tilted hexacopter minus rotor 1 can hover with zero yaw moment, with a
// rotor margin of 0.042. With yaw given up (min_hover_margin 0.1, the former default) it spun
// up and every controller crashed ~2.2 s after the failure; with yaw kept it flies on.
TEST(Flight, TiltedHexacopterSurvivesRotorFailure) {
  for (fp::ControllerType c : {fp::ControllerType::kInversion, fp::ControllerType::kCascade}) {
    fp::FlightConfig cfg = config("rotor-failure", c);
    cfg.urdf_path = std::string(FLATRATE_MODELS_DIR) + "/hexacopter_tilted.urdf";
    cfg.duration = 6.0;
    const fp::FlightMetrics m = fly_ok(cfg);
    EXPECT_FALSE(m.crashed) << fp::controller_name(c) << ": " << m.crash_reason;
    EXPECT_LE(m.altitude_loss, 0.1) << fp::controller_name(c);
    EXPECT_LE(m.lateral_deviation, 0.2) << fp::controller_name(c);
  }
}

// FireFly in strong gusty wind (issue 13 part 2): flights of the campaign beyond its envelope
// (`flatrate-campaign run --vehicles firefly --controllers inversion,se3 --wind-min 20
// --wind-max 25 --seed 20`, flights 82 and 167: steady 22.8 / 24.2 m/s with Dryden gusts to
// ~33 m/s, pose latency 13 / 47 ms) in which the inversion controller, with its roll/pitch rates
// bounded at 10 rad/s, limit-cycled into the ground ("position error above 1 m" within 2 s:
// the FireFly brakes at 48 rad/s^2, so 10 rad/s take 60 deg to stop). With the rates bounded by
// the vehicle's braking authority (AutopilotOptions::rate_brake_angle) both fly; SE(3) flies
// them at 22-24 cm RMS.
TEST(Flight, InversionSurvivesStrongGustyWind) {
  struct Case {
    const char* waypoints;
    double wind, latency;
    std::uint64_t seed;
  };
  const Case cases[] = {
      {"-1.913011, -0.297139, 1.321748\n-0.743425, -1.750451, 2.940039\n1.888383, 0.67357, 1.15083\n"
       "-1.050508, 1.014912, 1.082756\n", 22.803441, 0.013011, 20000142},
      {"-1.022346, -0.836376, 1.673084\n-0.704026, 0.951156, 1.999306\n-0.794984, 0.999622, 2.977285\n",
       24.202184, 0.047188, 20000227},
  };
  const std::string path = ::testing::TempDir() + "flight_test_wind_waypoints.csv";
  for (const Case& c : cases) {
    std::ofstream(path) << c.waypoints;
    fp::FlightConfig cfg = config("diagonal");
    cfg.waypoints_file = path;
    cfg.wind_speed = c.wind;
    cfg.pose_latency = c.latency;
    cfg.seed = c.seed;
    cfg.duration = 2.0;
    cfg.floor = 0.5;
    const fp::FlightMetrics m = fly_ok(cfg);
    EXPECT_FALSE(m.crashed) << "seed " << c.seed << ": " << m.crash_reason;
    EXPECT_LE(m.rms_position_error, 0.05) << "seed " << c.seed;
  }
  std::remove(path.c_str());
}

// 2 s without pose during the diagonal flight: after pose_timeout (0.5 s) the autopilot brakes
// from its estimated velocity to a stop and holds on the IMU alone, and holds there when poses
// return (docs/autopilot.md). No bound in the issue: measured (seed 1, commit of issue 9)
// 2.68 cm RMS, 7.98 cm max for the inversion (the braking reference starts with a 2 m/s^2
// acceleration step); no crash, the error within 10 cm.
TEST(Flight, PoseDropoutBrakesAndHolds) {
  const fp::FlightMetrics m = fly_ok(config("dropout"));
  EXPECT_FALSE(m.crashed) << m.crash_reason;
  EXPECT_LE(m.rms_position_error, 0.035);
  EXPECT_LE(m.max_position_error, 0.10);
}

// Output that cannot be written is an error, never a truncated log with success (issue 13 #3):
// /dev/full accepts the open and fails every write.
TEST(Flight, LogWriteFailureIsAnError) {
  fp::FlightConfig cfg = config("hover");
  cfg.duration = 0.5;
  cfg.settle_time = 0.1;
  cfg.log_path = "/dev/full";
  fp::FlightMetrics m;
  const flatrate::Error e = fp::fly(cfg, &m);
  EXPECT_EQ(e.status, Status::kIoError) << e.message.c_str();
  EXPECT_NE(std::string(e.message.c_str()).find("incomplete"), std::string::npos) << e.message.c_str();
}

// A measured part shorter than a tick has no samples: refused, not an RMS of 0 (issue 13 #14).
TEST(Flight, DurationShorterThanATickIsRefused) {
  fp::FlightConfig cfg = config("hover");
  fp::FlightMetrics m;
  for (double d : {1e-9, 0.0, 0.005}) {
    cfg.duration = d;
    const flatrate::Error e = fp::fly(cfg, &m);
    EXPECT_EQ(e.status, Status::kInvalidArgument) << d;
    EXPECT_NE(std::string(e.message.c_str()).find("duration"), std::string::npos) << e.message.c_str();
  }
}

// The SE(3) baseline flies the same hover (a sanity check of the comparison, not a race).
TEST(Flight, Se3BaselineHovers) {
  fp::FlightConfig cfg = config("hover", fp::ControllerType::kSe3);
  cfg.duration = 10.0;
  const fp::FlightMetrics m = fly_ok(cfg);
  EXPECT_FALSE(m.crashed) << m.crash_reason;
  EXPECT_LE(m.rms_position_error, 0.03);
}

TEST(Flight, DeterministicPerSeed) {
  fp::FlightConfig cfg = config("gust");
  cfg.duration = 4.0;
  const fp::FlightMetrics a = fly_ok(cfg);
  const fp::FlightMetrics b = fly_ok(cfg);
  EXPECT_EQ(a.rms_position_error, b.rms_position_error);  // bit-identical
  EXPECT_EQ(a.max_position_error, b.max_position_error);
  EXPECT_EQ(a.rms_attitude_error, b.rms_attitude_error);
  EXPECT_EQ(a.lateral_deviation, b.lateral_deviation);
  cfg.seed = 2;
  const fp::FlightMetrics c = fly_ok(cfg);
  EXPECT_NE(a.rms_position_error, c.rms_position_error);
  EXPECT_NE(a.max_position_error, c.max_position_error);
}

TEST(Flight, LogHasHeaderAndRows) {
  fp::FlightConfig cfg = config("diagonal");
  cfg.duration = 1.0;
  cfg.settle_time = 0.5;
  cfg.log_path = ::testing::TempDir() + "flight_test_log.csv";
  const fp::FlightMetrics m = fly_ok(cfg);
  std::ifstream in(cfg.log_path);
  ASSERT_TRUE(in.good());
  std::string header, row;
  ASSERT_TRUE(static_cast<bool>(std::getline(in, header)));
  EXPECT_EQ(header.rfind("t,measured,pose_used,px,py,pz", 0), 0u) << header;
  EXPECT_NE(header.find("px_est"), std::string::npos);
  EXPECT_NE(header.find("px_ref"), std::string::npos);
  EXPECT_NE(header.find("n_cmd6"), std::string::npos);  // FireFly: six rotors
  EXPECT_NE(header.find(",n6"), std::string::npos);
  const auto commas = [](const std::string& s) { return std::count(s.begin(), s.end(), ','); };
  int rows = 0;
  while (std::getline(in, row)) {
    EXPECT_EQ(commas(row), commas(header));
    ++rows;
  }
  // 1.5 s at 1 kHz, every 10th tick logged
  EXPECT_EQ(rows, 150);
  EXPECT_NEAR(m.duration, 1.0, 1e-6);
  std::remove(cfg.log_path.c_str());
}

TEST(Flight, JsonCarriesTheIssueKeys) {
  fp::FlightConfig cfg = config("rotor-failure");
  fp::FlightMetrics m;
  m.has_event = true;
  const std::string j = fp::metrics_json(cfg, m);
  for (const char* key : {"\"rms_position_error\"", "\"max_position_error\"", "\"rms_position_error_xyz\"",
                          "\"max_z_error\"", "\"rms_attitude_error\"", "\"max_rotor_saturation\"", "\"duration\"",
                          "\"crashed\"", "\"altitude_loss\"", "\"lateral_deviation\"", "\"recovery_time\""})
    EXPECT_NE(j.find(key), std::string::npos) << key << " missing in " << j;
  EXPECT_EQ(j.front(), '{');
  EXPECT_EQ(j.back(), '}');
}

TEST(Flight, BadInputIsAnError) {
  fp::FlightMetrics m;
  fp::FlightConfig cfg = config("hover");
  cfg.urdf_path = "/nonexistent/vehicle.urdf";
  flatrate::Error e = fp::fly(cfg, &m);
  EXPECT_FALSE(e.ok());
  EXPECT_NE(std::string(e.message.c_str()).find("/nonexistent/vehicle.urdf"), std::string::npos)
      << e.message.c_str();

  cfg = config("loop-the-loop");
  e = fp::fly(cfg, &m);
  EXPECT_EQ(e.status, Status::kInvalidArgument);
  EXPECT_NE(std::string(e.message.c_str()).find("loop-the-loop"), std::string::npos);

  cfg = config("square-wobble");
  EXPECT_EQ(fp::fly(cfg, &m).status, Status::kInvalidArgument);

  cfg = config("hover");
  cfg.duration = std::nan("");
  EXPECT_EQ(fp::fly(cfg, &m).status, Status::kInvalidArgument);

  cfg = config("diagonal");
  cfg.waypoints_file = "/nonexistent/waypoints.csv";
  EXPECT_EQ(fp::fly(cfg, &m).status, Status::kIoError);

  fp::ControllerType t;
  EXPECT_EQ(fp::parse_controller("pid", &t).status, Status::kInvalidArgument);
  EXPECT_TRUE(fp::parse_controller("se3", &t).ok());
  EXPECT_EQ(t, fp::ControllerType::kSe3);
}

TEST(Flight, UserWaypoints) {
  const std::string path = ::testing::TempDir() + "flight_test_waypoints.csv";
  {
    std::ofstream out(path);
    out << "# x, y, z\n0, 0, 1\n1, 0, 1.5\n1, 1, 1\n";
  }
  fp::FlightConfig cfg = config("diagonal");
  cfg.waypoints_file = path;
  const fp::FlightMetrics m = fly_ok(cfg);
  EXPECT_FALSE(m.crashed) << m.crash_reason;
  EXPECT_GT(m.max_speed, 0.3);
  EXPECT_LE(m.rms_position_error, 0.03);

  {
    std::ofstream out(path);
    out << "0, 0, 1\n1, zero, 1\n";
  }
  fp::FlightMetrics bad;
  EXPECT_EQ(fp::fly(cfg, &bad).status, Status::kParseError);
  std::remove(path.c_str());
}

// Without sensor noise the tracking error is what the controller's structure leaves: here the
// inversion controller's feed-forward of jerk (and its rate-level command) must beat the SE(3)
// baseline by the issue's 0.7x on the square (measured 0.19x).
TEST(Flight, InversionBeatsSe3WithoutNoise) {
  fp::FlightConfig cfg = config("square-snap");
  cfg.noise = false;
  const fp::FlightMetrics inv = fly_ok(cfg);
  cfg.controller = fp::ControllerType::kSe3;
  const fp::FlightMetrics se3 = fly_ok(cfg);
  EXPECT_FALSE(inv.crashed);
  EXPECT_FALSE(se3.crashed);
  EXPECT_GT(se3.rms_position_error, 1e-4);
  EXPECT_LE(inv.rms_position_error, 0.7 * se3.rms_position_error);
}

// Issue 11 part 5: the `circle` scenario (1.5 m radius, 4.3 m/s, about 51 deg of tilt,
// constant yaw), cut to its speed-up ramp and 3 s at full speed, inversion against SE(3) on
// the same plant, noise and seed. Target: position RMS <= 0.7x SE(3)'s. The heading target
// (<= 0.05 rad RMS) is not reachable on the FireFly: holding the heading there takes up to
// 9.7 rad/s^2 of yaw acceleration, about five times what its rotors give at 1.6 g, and the
// allocator gives up yaw first (docs/flight.md); Autopilot.CircleHoldsTheHeadingWhenTheYawAxis-
// HasTheAuthority asserts it where the vehicle can. No bound is asserted on it here.
TEST(Flight, CircleInversionAgainstSe3) {
  fp::FlightConfig cfg = config("circle");
  cfg.duration = 6.0;
  const fp::FlightMetrics inv = fly_ok(cfg);
  cfg.controller = fp::ControllerType::kSe3;
  const fp::FlightMetrics se3 = fly_ok(cfg);
  EXPECT_FALSE(inv.crashed) << inv.crash_reason;
  EXPECT_FALSE(se3.crashed) << se3.crash_reason;
  EXPECT_GT(inv.max_tilt, 0.85);  // the flight did reach the tilt it is about
  EXPECT_LE(inv.rms_position_error, 0.7 * se3.rms_position_error);
}

// Issue 11 part 2: the plant's FireFly 20 % heavier and its rotors' thrust constant 15 % low
// (the autopilot flies the URDF's values), in hover and in a steady 3 m/s wind (the gust
// scenario's step, flown 30 s: its last 10 s are steady). Target: |mean z error| <= 2 mm
// over the last 10 s. Without sensor noise: with the paper's noise the 10 s mean of the true
// height is set by the EKF's height estimate (+-2 mm over seeds 1-5, docs/flight.md), not by
// the controller. Without the integral action (accel_k_i = 0) the same flights sit
// centimetres low, which the second half checks.
TEST(Flight, ModelErrorLeavesNoSteadyHeightError) {
  for (const char* scenario : {"hover", "gust"}) {
    fp::FlightConfig cfg = config(scenario);
    cfg.noise = false;
    cfg.model_error = "mass=0.2,kn=-0.15";
    cfg.duration = std::string(scenario) == "hover" ? 20.0 : 30.0;
    fp::FlightMetrics m;
    ASSERT_TRUE(fp::fly(cfg, &m).ok());
    EXPECT_FALSE(m.crashed) << scenario << ": " << m.crash_reason;
    EXPECT_LE(std::abs(m.mean_z_error_last_10s), 0.002) << scenario;
    flatrate::ControllerGains no_integral;
    no_integral.accel_k_i = 0.0;
    ASSERT_TRUE(fp::fly(cfg, no_integral, &m).ok());
    EXPECT_GT(std::abs(m.mean_z_error_last_10s), 0.01) << scenario;
  }
}

namespace {

// Positions p_W of every tick of a truth trace (truth_trace.hpp: t px py pz ... as hex floats).
std::vector<Eigen::Vector4d> read_truth_positions(const std::string& path) {
  std::vector<Eigen::Vector4d> rows;
  std::ifstream in(path);
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    std::istringstream ls(line);
    std::string t, x, y, z;
    ls >> t >> x >> y >> z;
    rows.emplace_back(std::strtod(t.c_str(), nullptr), std::strtod(x.c_str(), nullptr),
                      std::strtod(y.c_str(), nullptr), std::strtod(z.c_str(), nullptr));
  }
  return rows;
}

}  // namespace

// Issue 27 part 7: the flights' default integrator (kFlightIntegrator, fixed 1 ms steps) stays
// within 1 mm of a tight reference (RungeKuttaMerson with error control at 1e-10, landing on
// every tick) 10 s into the measured part of a wind-step flight and a rotor-failure flight,
// paper noise, the same seed (the noise streams do not depend on the integrator). The 1 mm is
// the issue's spec; bench/README.md has the measured errors (about 1e-3 mm) for more flights.
TEST(Flight, DefaultIntegratorWithinAMillimetreOfATightReference) {
  for (const char* scenario : {"gust", "rotor-failure"}) {
    fp::FlightConfig cfg = config(scenario);
    cfg.duration = 10.0;
    cfg.truth_path = ::testing::TempDir() + "flight_test_default_integrator.txt";
    fp::FlightConfig ref = cfg;
    ref.integrator = fp::IntegratorType::kRungeKuttaMerson;
    ref.integrator_accuracy = 1e-10;
    ref.truth_path = ::testing::TempDir() + "flight_test_reference_integrator.txt";
    const fp::FlightMetrics m = fly_ok(cfg);
    const fp::FlightMetrics mr = fly_ok(ref);
    EXPECT_FALSE(m.crashed) << scenario << ": " << m.crash_reason;
    EXPECT_FALSE(mr.crashed) << scenario << ": " << mr.crash_reason;
    const std::vector<Eigen::Vector4d> a = read_truth_positions(cfg.truth_path);
    const std::vector<Eigen::Vector4d> b = read_truth_positions(ref.truth_path);
    std::remove(cfg.truth_path.c_str());
    std::remove(ref.truth_path.c_str());
    ASSERT_EQ(a.size(), 15000u) << scenario;  // settle 5 s + 10 s at 1 kHz
    ASSERT_EQ(b.size(), a.size()) << scenario;
    EXPECT_EQ(a.back()(0), b.back()(0)) << scenario;  // the same tick
    EXPECT_NEAR(a.back()(0), 15.0, 1e-9) << scenario;
    const double err = (a.back().tail<3>() - b.back().tail<3>()).norm();
    double err_max = 0.0;
    for (std::size_t i = 0; i < a.size(); ++i) err_max = std::max(err_max, (a[i].tail<3>() - b[i].tail<3>()).norm());
    std::printf("%s: default integrator %s vs RungeKuttaMerson 1e-10: |dp| %.3g mm at 15 s, %.3g mm max\n", scenario,
                fp::integrator_name(cfg.integrator), err * 1e3, err_max * 1e3);
    EXPECT_LE(err, 1e-3) << scenario;
    EXPECT_GT(err_max, 0.0) << scenario;  // two different integrations were compared
    // the flights are the same flight: the metrics agree far below their own size
    EXPECT_NEAR(m.rms_position_error, mr.rms_position_error, 1e-5) << scenario;
  }
}
