// Identification on the Simbody plant's data (include/flatrate/identify.hpp, issue 11 parts
// 3-5): short `identify` flights with the paper's noise, on the FireFly and on a quadrotor,
// whose plant differs from the URDF (model error), so the truth is not the estimators' starting
// point. The estimates are asserted against the plant's own k (the sensor log's truth_k, i.e.
// lumped_parameters of the perturbed geometry), not against the estimators' model.
#include "flatrate/identify.hpp"

#include <gtest/gtest.h>

#include <cctype>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <string>

#include "flatrate/allocation/allocation_matrix.hpp"
#include "flatrate/k_file.hpp"
#include "flatrate/plant/flight.hpp"
#include "flatrate/plant/world.hpp"
#include "flatrate/urdf.hpp"

namespace fp = flatrate::plant;
using flatrate::Status;

namespace {

const std::string kModels = FLATRATE_MODELS_DIR;

std::string tmp(const std::string& name) { return ::testing::TempDir() + "flatrate_identify_" + name; }

/// Fly `scenario` for `duration` s with the paper's noise and a model error; the sensor log's path.
std::string fly_log(const std::string& urdf, const std::string& scenario, double duration, const std::string& error,
                    std::uint64_t seed = 1, bool noise = true, double rotor_drag = fp::FlightConfig{}.rotor_drag) {
  fp::FlightConfig c;
  c.noise = noise;
  c.rotor_drag = rotor_drag;
  c.urdf_path = kModels + "/" + urdf;
  c.scenario = scenario;
  c.duration = duration;
  c.seed = seed;
  c.model_error = error;
  // one file per flight: ctest runs the tests of this file as separate processes, side by side
  std::string tag = error;
  for (char& ch : tag)
    if (!std::isalnum(static_cast<unsigned char>(ch))) ch = '_';
  c.sensor_log_path =
      tmp(urdf + "_" + scenario + "_" + std::to_string(static_cast<int>(duration * 1000)) + "ms_" + tag + "_" +
          std::to_string(seed) + (noise ? "" : "_exact") + "_cd" + std::to_string(rotor_drag) + ".csv");
  fp::FlightMetrics m;
  const flatrate::Error e = fp::fly(c, &m);
  EXPECT_TRUE(e.ok()) << e.message.c_str();
  EXPECT_FALSE(m.crashed) << m.crash_reason;
  return c.sensor_log_path;
}

flatrate::RotorGeometryD load(const std::string& urdf) {
  flatrate::RotorGeometryD g;
  EXPECT_TRUE(flatrate::load_urdf_geometry(kModels + "/" + urdf, &g).ok());
  return g;
}

double rel(double estimate, double truth) { return std::abs(estimate / truth - 1.0); }

void write(const std::string& path, const std::string& text) { std::ofstream(path) << text; }

}  // namespace

// Parts 3-4: 6 s of the identify manoeuvre on a plant 20 % heavier, with 15 % less k_n, 10 %
// more inertia and k_m than the URDF says; the estimators start from the URDF's k (so 12-30 %
// off). Targets: each k_w within 5 % after the 3 s (issue 11), k_T within 2 %; the batch fit
// within 1 % on roll, pitch and thrust (yaw: 1.02 % and 0.83 % low on this short 6 s flight, noise:
// sigma ~0.5 %; 1.4-1.6 % low before the rotor drag yaw moment was modelled, docs/identification.md
// "Yaw bias"; bound 2 %, was 4 %).
class IdentifyOnPlant : public ::testing::TestWithParam<const char*> {};

TEST_P(IdentifyOnPlant, EstimatesMatchThePlantsTruth) {
  const std::string urdf = GetParam();
  const std::string path = fly_log(urdf, "identify", 6.0, "mass=0.2,kn=-0.15,inertia=0.1,km=0.1");
  flatrate::SensorLog log;
  ASSERT_TRUE(flatrate::read_sensor_log(path, &log).ok());
  ASSERT_TRUE(log.has_truth);
  const flatrate::RotorGeometryD g = load(urdf);
  const Eigen::Vector4d k_urdf = flatrate::lumped_parameters(g);
  const Eigen::Vector4d& truth = log.truth_k;
  // the plant really differs: k_w by 0.85 * 1.1 / 1.1 ... closed forms of eq (18) with the errors
  EXPECT_NEAR(truth(0) / k_urdf(0), 0.85 / 1.1, 1e-7);  // the header holds 9 digits
  EXPECT_NEAR(truth(2) / k_urdf(2), 0.85 * 1.1 / 1.1, 1e-7);
  EXPECT_NEAR(truth(3) / k_urdf(3), 0.85 / 1.2, 1e-7);
  EXPECT_EQ(log.num_rotors, g.num_rotors);
  EXPECT_NEAR(log.t(log.t.size() - 1) - log.t(0), 6.0, 0.01);

  const flatrate::IdentifyResult r = flatrate::identify(log, g);
  ASSERT_EQ(r.status, Status::kOk) << r.message.c_str();
  for (int a = 0; a < 3; ++a) {
    ASSERT_TRUE(r.ekf[a].valid) << a;
    EXPECT_LT(rel(r.ekf[a].value, truth(a)), 0.05) << urdf << " axis " << a << ": " << r.ekf[a].value << " vs " << truth(a);
    EXPECT_GT(r.rate_std[a], a < 2 ? 0.8 : 0.1) << "excitation of axis " << a;
  }
  // the trace after 3 s of excitation: every k_w within 5 %
  for (std::size_t i = 0; i < r.trace.t.size(); ++i) {
    if (r.trace.t[i] < 3.0) continue;
    for (int a = 0; a < 3; ++a) {
      ASSERT_LT(rel(r.trace.k[i](a), truth(a)), 0.05) << urdf << " axis " << a << " at t " << r.trace.t[i];
    }
  }
  ASSERT_TRUE(r.ml.valid);
  EXPECT_LT(rel(r.ml.value, truth(3)), 0.02) << r.ml.value << " vs " << truth(3);
  ASSERT_EQ(r.batch_status, Status::kOk) << r.batch_message;
  for (int a : {0, 1, 3}) EXPECT_LT(rel(r.batch[a].value, truth(a)), 0.01) << urdf << " batch " << a;
  EXPECT_LT(rel(r.batch[2].value, truth(2)), 0.02) << urdf << " batch yaw";
  for (int a = 0; a < 4; ++a) EXPECT_GT(r.batch[a].sigma, 0.0);
  // The fitted yaw damping against the plant's physics: a yaw rate w_z moves hub i at
  // w_z l_i tangentially, its drag c_d n_i w_z l_i gives the moment c_d n_i l_i^2 w_z, so
  // d_z = c_d sum n_i l_i^2 / J_zz (c_d: the world's rotor drag, which the fit is not told;
  // n_i: the log's readings averaged; J_zz: the URDF's times 1.1, the model error).
  double sum_nl2 = 0.0;
  for (int i = 0; i < g.num_rotors; ++i)
    sum_nl2 += log.rotor_speeds.col(i).mean() * g.rotor(i).p_B.head<2>().squaredNorm();
  const double d_plant = fp::WorldConfig{}.rotor_drag * sum_nl2 / (1.1 * g.inertia(2, 2));
  ASSERT_TRUE(r.batch_yaw_damping.valid);
  std::printf("[ identify ] %s: yaw damping fitted %.4f +- %.4f 1/s, plant %.4f 1/s; batch k_wz error %+.3f %%\n",
              urdf.c_str(), r.batch_yaw_damping.value, r.batch_yaw_damping.sigma, d_plant,
              100 * (r.batch[2].value / truth(2) - 1));
  EXPECT_NEAR(r.batch_yaw_damping.value, d_plant, 3 * r.batch_yaw_damping.sigma) << urdf;

  // Issue 26 part 2: the linear drag D beside k against the plant's physics. A translation v
  // moves every hub at v, so the drag is -c_d sum n_i v_perp: d_x = d_y = c_d sum n_i / m
  // (c_d the world's, the fit is not told; n_i the readings averaged; m 1.2 x the URDF's, the
  // model error). The plant's rotor drag has no part along the rotor axes, and the flights no
  // body drag: d_z = 0.
  double sum_n = 0.0;
  for (int i = 0; i < g.num_rotors; ++i) sum_n += log.rotor_speeds.col(i).mean();
  const double d_xy = fp::FlightConfig{}.rotor_drag * sum_n / (1.2 * g.mass);
  ASSERT_EQ(r.drag_status, Status::kOk) << r.drag_message;
  const double d_truth[3] = {d_xy, d_xy, 0.0};
  for (int a = 0; a < 3; ++a) {
    ASSERT_TRUE(r.drag[a].valid) << urdf << " drag axis " << a << ": " << r.drag_message;
    std::printf("[ identify ] %s: d_%c %.4f +- %.4f 1/s, plant %.4f 1/s\n", urdf.c_str(), "xyz"[a], r.drag[a].value,
                r.drag[a].sigma, d_truth[a]);
    EXPECT_NEAR(r.drag[a].value, d_truth[a], 3 * r.drag[a].sigma) << urdf << " drag axis " << a;
    EXPECT_GT(r.drag[a].sigma, 0.0);
    EXPECT_LT(r.drag[a].sigma, 0.05 * d_xy) << urdf << " drag axis " << a;  // identified, not just bounded
  }

  // flatrate-identify's JSON round-trips through read_k_json (what flatrate-fly --k reads)
  const std::string json = tmp(urdf + "_k.json");
  write(json, flatrate::identify_json(log, r));
  Eigen::Vector4d k;
  ASSERT_TRUE(flatrate::read_k_json(json, &k).ok());
  for (int a = 0; a < 4; ++a) EXPECT_NEAR(k(a), r.batch[a].value, 1e-5 * r.batch[a].value);
  // ... and its drag through read_drag_json (what flatrate-fly --drag-compensation reads)
  Eigen::Vector3d d;
  ASSERT_TRUE(flatrate::read_drag_json(json, &d).ok());
  for (int a = 0; a < 3; ++a) EXPECT_NEAR(d(a), r.drag[a].value, 1e-5 * d_xy);
}

INSTANTIATE_TEST_SUITE_P(Models, IdentifyOnPlant, ::testing::Values("firefly.urdf", "quadrotor_x.urdf"));

// Without the gyroscopic correction the roll and pitch estimates are biased by w x J w (the
// reason for IdentifyOptions::gyroscopic): measured 0.8-1.2 % on the FireFly at these rates (0.3 rad/s yaw),
// once the yaw rate has come up (the whole 20 s manoeuvre).
TEST(Identify, GyroscopicCouplingIsRemoved) {
  const std::string path = fly_log("firefly.urdf", "identify", 20.0, "");
  flatrate::SensorLog log;
  ASSERT_TRUE(flatrate::read_sensor_log(path, &log).ok());
  const flatrate::RotorGeometryD g = load("firefly.urdf");
  flatrate::IdentifyOptions o;
  o.batch = false;
  const flatrate::IdentifyResult with = flatrate::identify(log, g, o);
  o.gyroscopic = false;
  const flatrate::IdentifyResult without = flatrate::identify(log, g, o);
  ASSERT_TRUE(with.ekf[0].valid && without.ekf[0].valid);
  for (int a = 0; a < 2; ++a) {
    EXPECT_LT(rel(with.ekf[a].value, log.truth_k(a)), 0.003) << a;
    EXPECT_GT(rel(without.ekf[a].value, log.truth_k(a)), 0.005) << a;
    EXPECT_GT(rel(without.ekf[a].value, log.truth_k(a)), 3.0 * rel(with.ekf[a].value, log.truth_k(a))) << a;
  }
}

// Issue 26 part 2, the k_wz bias: with exact sensors the batch k_wz used to stay 1.1-1.3 % low.
// Flying the same flight with the plant's rotor drag off (FlightConfig::rotor_drag = 0) made it
// vanish; the cause is the rotor drag's yaw moment (docs/identification.md, "Yaw bias"), which the
// fit now models. Truth: the plant's k (the log's truth_k) and its m / J_zz from the model error.
TEST(Identify, RotorDragYawMomentRemovesTheKwzBias) {
  const std::string error = "mass=0.2,kn=-0.15,inertia=0.1,km=0.1";
  const flatrate::RotorGeometryD g = load("firefly.urdf");
  flatrate::SensorLog with_drag, no_drag;
  ASSERT_TRUE(flatrate::read_sensor_log(fly_log("firefly.urdf", "identify", 12.0, error, 1, false), &with_drag).ok());
  ASSERT_TRUE(flatrate::read_sensor_log(fly_log("firefly.urdf", "identify", 12.0, error, 1, false, 0.0), &no_drag).ok());
  flatrate::IdentifyOptions o;
  const flatrate::IdentifyResult modelled = flatrate::identify(with_drag, g, o);
  const flatrate::IdentifyResult drag_off = flatrate::identify(no_drag, g, o);
  o.batch_rotor_drag_moment = false;
  const flatrate::IdentifyResult unmodelled = flatrate::identify(with_drag, g, o);
  for (const flatrate::IdentifyResult* r : {&modelled, &drag_off, &unmodelled})
    ASSERT_EQ(r->batch_status, Status::kOk) << r->batch_message;
  const double truth = with_drag.truth_k(2);
  const double e_modelled = modelled.batch[2].value / truth - 1, e_off = drag_off.batch[2].value / truth - 1,
               e_unmodelled = unmodelled.batch[2].value / truth - 1;
  std::printf("[ identify ] exact sensors, batch k_wz error: drag modelled %+.3f %%, plant drag off %+.3f %%, "
              "drag unmodelled %+.3f %%\n", 100 * e_modelled, 100 * e_off, 100 * e_unmodelled);
  EXPECT_LT(e_unmodelled, -0.006);              // the old bias is in this log (-0.78 %)
  EXPECT_LT(std::abs(e_modelled), 0.004);       // and modelled it is gone
  EXPECT_LT(std::abs(e_modelled - e_off), 0.0015);  // as far as without rotor drag
  // the nuisance m / J_zz against the plant's: mass 1.2 x, inertia 1.1 x the URDF's
  ASSERT_TRUE(modelled.batch_drag_moment.valid);
  const double m_over_j = 1.2 * g.mass / (1.1 * g.inertia(2, 2));
  EXPECT_NEAR(modelled.batch_drag_moment.value / m_over_j, 1.0, 0.1) << modelled.batch_drag_moment.value;
  // the hover-equivalent damping against c_d sum n_i l_i^2 / J_zz of the plant
  double sum_nl2 = 0.0;
  for (int i = 0; i < g.num_rotors; ++i)
    sum_nl2 += with_drag.rotor_speeds.col(i).mean() * g.rotor(i).p_B.head<2>().squaredNorm();
  const double d_plant = fp::FlightConfig{}.rotor_drag * sum_nl2 / (1.1 * g.inertia(2, 2));
  EXPECT_NEAR(modelled.batch_yaw_damping.value / d_plant, 1.0, 0.05) << modelled.batch_yaw_damping.value;

  // The drag D from the exact-sensor log: d_x = d_y = c_d sum n_i / m of the plant within 1 %
  // (the fit's systematic error, measured -0.4 % and -0.1 % on the 20 s flight), d_z = 0 within
  // 2 % of d_x (measured 1.3 %: the thrust row's own unmodelled timing, a small d_z-like term).
  // Without the plant's rotor drag the fit finds (almost) none.
  double sum_n = 0.0;
  for (int i = 0; i < g.num_rotors; ++i) sum_n += with_drag.rotor_speeds.col(i).mean();
  const double d_xy = fp::FlightConfig{}.rotor_drag * sum_n / (1.2 * g.mass);
  ASSERT_EQ(modelled.drag_status, Status::kOk) << modelled.drag_message;
  ASSERT_EQ(drag_off.drag_status, Status::kOk) << drag_off.drag_message;
  std::printf("[ identify ] exact sensors, drag d = %.4f %.4f %.4f 1/s, plant %.4f %.4f 0; plant drag off: %.2e %.2e %.2e\n",
              modelled.drag[0].value, modelled.drag[1].value, modelled.drag[2].value, d_xy, d_xy,
              drag_off.drag[0].value, drag_off.drag[1].value, drag_off.drag[2].value);
  for (int a = 0; a < 2; ++a) EXPECT_NEAR(modelled.drag[a].value / d_xy, 1.0, 0.01) << a;
  EXPECT_LT(std::abs(modelled.drag[2].value), 0.02 * d_xy);
  for (int a = 0; a < 3; ++a) EXPECT_LT(std::abs(drag_off.drag[a].value), 0.01 * d_xy) << a;
}

// Part 5, bad input: a hover has no excitation on any rate axis; each is named and given no
// number, k_T is still identified (a scale needs no variation, ref. [13]).
TEST(Identify, UnexcitedAxesAreNamedAndGetNoNumber) {
  const std::string path = fly_log("firefly.urdf", "hover", 3.0, "");
  flatrate::SensorLog log;
  ASSERT_TRUE(flatrate::read_sensor_log(path, &log).ok());
  const flatrate::IdentifyResult r = flatrate::identify(log, load("firefly.urdf"));
  EXPECT_EQ(r.status, Status::kLimited);
  const std::string msg = r.message.c_str();
  for (const char* name : {"k_wx", "k_wy", "k_wz"}) EXPECT_NE(msg.find(name), std::string::npos) << msg;
  for (int a = 0; a < 3; ++a) EXPECT_FALSE(r.ekf[a].valid);
  EXPECT_TRUE(r.ml.valid);
  EXPECT_LT(rel(r.ml.value, log.truth_k(3)), 0.02);
  const std::string json = flatrate::identify_json(log, r);
  EXPECT_NE(json.find("\"k_wx\": null, \"k_wy\": null, \"k_wz\": null"), std::string::npos) << json;
  EXPECT_NE(json.find("\"unobservable\": [\"k_wx\", \"k_wy\", \"k_wz\"]"), std::string::npos) << json;
  // a hover barely moves: the drag gets no number on any axis, and says why
  for (int a = 0; a < 3; ++a) EXPECT_FALSE(r.drag[a].valid) << a << ": " << r.drag_velocity_std(a);
  EXPECT_NE(r.drag_message.find("drag not excited, no number given: d_x (velocity std"), std::string::npos)
      << r.drag_message;
  EXPECT_NE(json.find("\"drag\": {\"d\": [null, null, null]"), std::string::npos) << json;
  EXPECT_NE(json.find("\"unobservable\": [\"d_x\", \"d_y\", \"d_z\"]"), std::string::npos) << json;
}

TEST(Identify, BadLogsAreRejectedWithTheReason) {
  flatrate::SensorLog log;
  const std::string hdr = "# rotors 4\nt,wx,wy,wz,fx,fy,fz,n1,n2,n3,n4\n";
  struct Case {
    const char* name;
    std::string text;
    Status status;
    const char* words;
  } cases[] = {
      {"empty", "", Status::kInvalidArgument, "has no data rows"},
      {"header_only", hdr, Status::kInvalidArgument, "has no data rows"},
      {"all_nan", hdr + "0,nan,0,0,0,0,9.8,1,1,1,1\n", Status::kInvalidArgument, "every row holds NaN"},
      {"bad_header", "t,wx,wy\n0,0,0\n", Status::kParseError, ":1: expected the column header"},
      {"columns", hdr + "0,0,0,0,0,0,9.8,1,1,1\n", Status::kParseError, ":3: 10 fields, the header has 11"},
      {"garbage", hdr + "0,0,0,0,0,0,9.8,1,1,1,x1\n", Status::kParseError, ":3: 'x1' is not a number"},
      {"time", hdr + "0.1,0,0,0,0,0,9.8,1,1,1,1\n0.1,0,0,0,0,0,9.8,1,1,1,1\n", Status::kParseError, ":4: time 0.1 does not increase"},
      {"truth", "# truth_k 1 2\n" + hdr, Status::kParseError, ":1: '# truth_k' needs 4 numbers"},
      {"negative_speed", hdr + "0,0,0,0,0,0,9.8,1,-1,1,1\n", Status::kParseError, ":3: rotor speed n2 = -1 is negative"},
  };
  for (const Case& c : cases) {
    const std::string path = tmp(std::string(c.name) + ".csv");
    write(path, c.text);
    const flatrate::Error e = flatrate::read_sensor_log(path, &log);
    EXPECT_EQ(e.status, c.status) << c.name << ": " << e.message.c_str();
    EXPECT_NE(std::string(e.message.c_str()).find(c.words), std::string::npos) << c.name << ": " << e.message.c_str();
  }
  EXPECT_EQ(flatrate::read_sensor_log(tmp("does_not_exist.csv"), &log).status, Status::kIoError);

  // NaN rows are skipped and counted; the rest is read.
  std::string text = hdr;
  for (int i = 0; i < 10; ++i) {
    char row[128];
    std::snprintf(row, sizeof row, "%g,%s,0,0,0,0,9.8,500,500,500,500\n", 0.001 * i, i == 4 || i == 7 ? "nan" : "0");
    text += row;
  }
  write(tmp("nan.csv"), text);
  ASSERT_TRUE(flatrate::read_sensor_log(tmp("nan.csv"), &log).ok());
  EXPECT_EQ(log.skipped_rows, 2);
  EXPECT_EQ(log.first_skipped_line, 7);
  EXPECT_EQ(log.t.size(), 8);
  EXPECT_EQ(log.num_rotors, 4);
  // too short, and a rotor count the URDF does not have
  flatrate::IdentifyResult r = flatrate::identify(log, load("quadrotor_x.urdf"));
  EXPECT_EQ(r.status, Status::kInvalidArgument);
  EXPECT_NE(std::string(r.message.c_str()).find("too short: 8 samples"), std::string::npos) << r.message.c_str();
  r = flatrate::identify(log, load("firefly.urdf"));
  EXPECT_EQ(r.status, Status::kInvalidArgument);
  EXPECT_NE(std::string(r.message.c_str()).find("4 rotor columns, the URDF's vehicle 6 rotors"), std::string::npos);

  // k files
  Eigen::Vector4d k;
  write(tmp("k1.json"), "{\"k\": [1e-5, 2e-5, 3e-6, 7e-6]}");
  ASSERT_TRUE(flatrate::read_k_json(tmp("k1.json"), &k).ok());
  EXPECT_EQ(k, Eigen::Vector4d(1e-5, 2e-5, 3e-6, 7e-6));
  write(tmp("k2.json"), "{\"k\": [1e-5, -2e-5, 3e-6, 7e-6]}");
  EXPECT_EQ(flatrate::read_k_json(tmp("k2.json"), &k).status, Status::kInvalidArgument);
  write(tmp("k3.json"), "{\"ekf\": {\"k_wx\": 1e-5, \"k_wy\": 2e-5, \"k_wz\": null}, \"ml\": {\"k_T\": 7e-6}, "
                        "\"batch\": {\"k\": [null, null, null, null]}}");
  const flatrate::Error e = flatrate::read_k_json(tmp("k3.json"), &k);
  EXPECT_EQ(e.status, Status::kParseError);
  EXPECT_NE(std::string(e.message.c_str()).find("no number for k_wz"), std::string::npos) << e.message.c_str();

  // drag files and the command line's d_x,d_y,d_z (flatrate-fly --drag-compensation)
  Eigen::Vector3d d;
  write(tmp("d1.json"), "{\"drag\": [0.2, 0.25, 0.01]}");
  ASSERT_TRUE(flatrate::read_drag_json(tmp("d1.json"), &d).ok());
  EXPECT_EQ(d, Eigen::Vector3d(0.2, 0.25, 0.01));
  write(tmp("d2.json"), "{\"drag\": {\"d\": [0.17, null, 0.001], \"status\": \"ok\"}}");
  const flatrate::Error ed = flatrate::read_drag_json(tmp("d2.json"), &d);
  EXPECT_EQ(ed.status, Status::kParseError);
  EXPECT_NE(std::string(ed.message.c_str()).find("no number for d_y"), std::string::npos) << ed.message.c_str();
  EXPECT_EQ(d, Eigen::Vector3d(0.2, 0.25, 0.01));  // unchanged
  write(tmp("d3.json"), "{\"drag\": [0.2, -0.1, 0]}");
  EXPECT_EQ(flatrate::read_drag_json(tmp("d3.json"), &d).status, Status::kInvalidArgument);
  EXPECT_EQ(flatrate::read_drag_json(tmp("k1.json"), &d).status, Status::kParseError);  // no drag in it
  EXPECT_EQ(flatrate::read_drag_json(tmp("no_such_file.json"), &d).status, Status::kIoError);
  ASSERT_TRUE(flatrate::parse_drag("0.3,0.3,0", &d).ok());
  EXPECT_EQ(d, Eigen::Vector3d(0.3, 0.3, 0.0));
  EXPECT_EQ(flatrate::parse_drag("0.3,x,0", &d).status, Status::kParseError);
  EXPECT_EQ(flatrate::parse_drag("0.3,nan,0", &d).status, Status::kParseError);
  EXPECT_EQ(flatrate::parse_drag("0.3,200,0", &d).status, Status::kInvalidArgument);
  EXPECT_EQ(d, Eigen::Vector3d(0.3, 0.3, 0.0));
}

// Issue 27 N3: every estimate is checked to lie within a factor max_factor (2) of the URDF's k,
// and a start farther than that from it is refused before anything is estimated (started 1000x
// low, the EKFs once ended 4-157x off with a sigma of 0.2 %, and from 1e-300 x with sigma 0).
// At the edges of the factor (1.9x and 2x off; truth = the URDF's k: no model error) every
// estimate reaches the plant's truth as from the URDF's own k.
TEST(Identify, StartsWithinTheStatedFactorReachTheTruthFartherAreRefused) {
  const std::string path = fly_log("firefly.urdf", "identify", 6.0, "", 3);
  flatrate::SensorLog log;
  ASSERT_TRUE(flatrate::read_sensor_log(path, &log).ok());
  const flatrate::RotorGeometryD g = load("firefly.urdf");
  const Eigen::Vector4d k_urdf = flatrate::lumped_parameters(g);
  flatrate::IdentifyOptions o;
  ASSERT_EQ(o.max_factor, 2.0);  // the factor docs/identification.md and flatrate-identify state
  for (double scale : {0.5, 1 / 1.9, 1.9, 2.0}) {
    o.k_initial = scale * k_urdf;
    const flatrate::IdentifyResult r = flatrate::identify(log, g, o);
    ASSERT_EQ(r.status, Status::kOk) << "scale " << scale << ": " << r.message;
    for (int a = 0; a < 3; ++a) {
      ASSERT_TRUE(r.ekf[a].valid);
      EXPECT_LT(rel(r.ekf[a].value, log.truth_k(a)), 0.05) << "scale " << scale << " axis " << a;
    }
    ASSERT_TRUE(r.ml.valid);
    EXPECT_LT(rel(r.ml.value, log.truth_k(3)), 0.02) << "scale " << scale;
    for (int a : {0, 1, 3}) EXPECT_LT(rel(r.batch[a].value, log.truth_k(a)), 0.01) << "scale " << scale << " batch " << a;
    EXPECT_LT(rel(r.batch[2].value, log.truth_k(2)), 0.04) << "scale " << scale << " batch yaw";
  }
  for (double scale : {1e-3, 1e-300, 0.49, 2.05, 100.0}) {
    o.k_initial = scale * k_urdf;
    const flatrate::IdentifyResult r = flatrate::identify(log, g, o);
    EXPECT_EQ(r.status, Status::kInvalidArgument) << scale;
    EXPECT_NE(r.message.find("the start k_wx"), std::string::npos) << r.message;
    EXPECT_NE(r.message.find("within [1/2, 2] x the URDF's k"), std::string::npos) << r.message;
    for (int a = 0; a < 3; ++a) EXPECT_FALSE(r.ekf[a].valid);
  }
  // one component off is enough
  o.k_initial = k_urdf;
  o.k_initial(3) *= 3.0;
  const flatrate::IdentifyResult r = flatrate::identify(log, g, o);
  EXPECT_EQ(r.status, Status::kInvalidArgument);
  EXPECT_NE(r.message.find("the start k_T"), std::string::npos) << r.message;
  o.max_factor = 1.0;
  EXPECT_EQ(o.validate().status, Status::kInvalidArgument);
}

// Issue 27 N4: with no thrust (rotor speeds all 0) or a broken accelerometer (1e200) k_T is not
// identified; it gets no number, is named and listed as unobservable, and the status is not kOk
// (flatrate-identify exits 1). The same log as it was identifies all four (the control case).
TEST(Identify, NoThrustOrABrokenAccelerometerLeaveKTUnidentified) {
  const std::string path = fly_log("firefly.urdf", "identify", 4.0, "", 4);
  flatrate::SensorLog log;
  ASSERT_TRUE(flatrate::read_sensor_log(path, &log).ok());
  const flatrate::RotorGeometryD g = load("firefly.urdf");
  const flatrate::IdentifyResult good = flatrate::identify(log, g);
  ASSERT_EQ(good.status, Status::kOk) << good.message;
  EXPECT_LT(rel(good.ml.value, log.truth_k(3)), 0.02);

  flatrate::SensorLog still = log;
  still.rotor_speeds.setZero();
  flatrate::IdentifyResult r = flatrate::identify(still, g);
  EXPECT_EQ(r.status, Status::kLimited);
  EXPECT_FALSE(r.ml.valid);
  EXPECT_FALSE(r.identified[3]);
  EXPECT_FALSE(r.batch[3].valid);
  EXPECT_NE(r.message.find("k_T (ML: the rotors do not turn"), std::string::npos) << r.message;
  std::string json = flatrate::identify_json(still, r);
  EXPECT_NE(json.find("\"ml\": {\"k_T\": null, \"sigma\": null}"), std::string::npos) << json;
  EXPECT_NE(json.find("\"k_T\"]}"), std::string::npos) << json;  // last in "unobservable"

  flatrate::SensorLog broken = log;
  broken.f_B.col(2).setConstant(1e200);
  r = flatrate::identify(broken, g);
  EXPECT_EQ(r.status, Status::kLimited);
  EXPECT_FALSE(r.ml.valid);
  EXPECT_FALSE(r.batch[3].valid);
  EXPECT_NE(r.message.find("not identified, no number given: k_T (ML: the accelerometer reads f_z up to 1e+200 m/s^2"),
            std::string::npos) << r.message;
  json = flatrate::identify_json(broken, r);
  EXPECT_NE(json.find("\"unobservable\": [\"k_T\"]"), std::string::npos) << json;
  // the rate axes do not depend on the accelerometer
  for (int a = 0; a < 3; ++a) {
    ASSERT_TRUE(r.ekf[a].valid) << a;
    EXPECT_EQ(r.ekf[a].value, good.ekf[a].value) << a;
  }
}

// Issue 27 N5: a FireFly log identified with the tilted hexacopter's URDF (the same six rotors,
// each tilted by 20 deg: another allocation matrix) once exited 0 with k_wz 5.6x off. The yaw
// row A_3 of the wrong URDF makes the EKF's k_wz end more than the factor 2 from its start: it is
// refused and named. The same log with the FireFly's URDF identifies all four (the control case).
TEST(Identify, AUrdfThatDoesNotFitTheLogIsRefused) {
  const std::string path = fly_log("firefly.urdf", "identify", 6.0, "", 5);
  flatrate::SensorLog log;
  ASSERT_TRUE(flatrate::read_sensor_log(path, &log).ok());
  const flatrate::IdentifyResult right = flatrate::identify(log, load("firefly.urdf"));
  ASSERT_EQ(right.status, Status::kOk) << right.message;
  for (int a = 0; a < 3; ++a) EXPECT_LT(rel(right.ekf[a].value, log.truth_k(a)), 0.05) << a;

  const flatrate::RotorGeometryD tilted = load("hexacopter_tilted.urdf");
  ASSERT_EQ(tilted.num_rotors, log.num_rotors);  // the rotor count cannot tell them apart
  const flatrate::IdentifyResult r = flatrate::identify(log, tilted);
  EXPECT_EQ(r.status, Status::kLimited);
  EXPECT_FALSE(r.ekf[2].valid);
  EXPECT_FALSE(r.batch[2].valid);
  EXPECT_NE(r.message.find("k_wz (EKF: the estimate"), std::string::npos) << r.message;
  EXPECT_NE(r.message.find("beyond the factor 2"), std::string::npos) << r.message;
  const std::string json = flatrate::identify_json(log, r);
  EXPECT_NE(json.find("\"k_wz\": null"), std::string::npos) << json;
  const std::size_t unobservable = json.rfind("\"unobservable\"");
  ASSERT_NE(unobservable, std::string::npos) << json;
  EXPECT_NE(json.find("\"k_wz\"", unobservable), std::string::npos) << json;
}
