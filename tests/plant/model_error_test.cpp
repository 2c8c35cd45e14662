// Model error of the plant's vehicle (plant/include/flatrate/plant/model_error.hpp, issue 11
// part 1). The plant built from the perturbed geometry must really differ from the nominal one:
// hover speeds, thrust, angular accelerations and motor lag are checked against closed forms
// written with the perturbed mass, inertia, k_n, k_m, CoM and tau, not against the code's own
// scaling.
#include "flatrate/plant/model_error.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <memory>
#include <string>
#include <vector>

#include "flatrate/allocation/rotor_geometry.hpp"
#include "flatrate/plant/multirotor_plant.hpp"
#include "flatrate/plant/world.hpp"
#include "flatrate/urdf.hpp"

namespace fp = flatrate::plant;
using Eigen::Vector3d;
using flatrate::RotorGeometryD;
using flatrate::Status;

namespace {

constexpr double kG = 9.81;
const std::string kFirefly = std::string(FLATRATE_MODELS_DIR) + "/firefly.urdf";
const std::string kQuad = std::string(FLATRATE_MODELS_DIR) + "/quadrotor_x.urdf";

RotorGeometryD load(const std::string& path) {
  RotorGeometryD g;
  const flatrate::Error e = flatrate::load_urdf_geometry(path, &g);
  EXPECT_TRUE(e.ok()) << e.message.c_str();
  return g;
}

fp::ModelError parse(const std::string& spec, std::uint64_t seed = 1) {
  fp::ModelError me;
  const flatrate::Error e = fp::parse_model_error(spec, seed, &me);
  EXPECT_TRUE(e.ok()) << spec << ": " << e.message.c_str();
  return me;
}

RotorGeometryD perturbed(const RotorGeometryD& g, const std::string& spec) {
  RotorGeometryD p;
  const flatrate::Error e = fp::apply_model_error(g, parse(spec), &p);
  EXPECT_TRUE(e.ok()) << e.message.c_str();
  return p;
}

/// An ideal plant (no noise, drag, ground) of geometry g, at rest at 10 m with speeds n.
std::unique_ptr<fp::MultirotorPlant> plant_at(const RotorGeometryD& g, const std::vector<double>& n) {
  fp::PlantConfig c;
  c.sensor_noise = false;
  std::unique_ptr<fp::MultirotorPlant> p;
  EXPECT_TRUE(fp::MultirotorPlant::create(g, c, &p).ok());
  fp::PlantState s;
  s.p_W = Vector3d(0, 0, 10);
  for (std::size_t i = 0; i < n.size(); ++i) s.rotor_speeds[i] = n[i];
  EXPECT_TRUE(p->reset(s).ok());
  return p;
}

/// The nominal hover speed of a vehicle with vertical rotor axes and equal k_n: m g = N k_n n^2.
double hover_speed(double mass, double k_n, int rotors) { return std::sqrt(mass * kG / (rotors * k_n)); }

}  // namespace

TEST(ModelError, ParsesEveryQuantity) {
  const fp::ModelError e = parse("mass=0.2, inertia=-0.1,kn=-0.15,km=0.05,tau=0.3,com_x=0.1,com_y=-0.02,com_z=0.01,tilt=0.03");
  EXPECT_DOUBLE_EQ(e.mass, 0.2);
  EXPECT_DOUBLE_EQ(e.inertia, -0.1);
  EXPECT_DOUBLE_EQ(e.k_n, -0.15);
  EXPECT_DOUBLE_EQ(e.k_m, 0.05);
  EXPECT_DOUBLE_EQ(e.tau, 0.3);
  EXPECT_EQ(e.com, Vector3d(0.1, -0.02, 0.01));
  EXPECT_DOUBLE_EQ(e.tilt, 0.03);
  EXPECT_FALSE(e.none());
  EXPECT_TRUE(parse("").none());
  EXPECT_TRUE(parse("none").none());
  EXPECT_TRUE(parse("mass=0").none());
}

TEST(ModelError, OutOfRangeAndBadSpecsAreRejectedWithTheQuantityNamed) {
  struct Case {
    const char* spec;
    const char* words;
  } cases[] = {
      {"mass=0.7", "mass = 0.7 is outside [-0.5, 0.5]"},
      {"kn=-0.51", "kn = -0.51 is outside [-0.5, 0.5]"},
      {"tilt=1", "tilt = 1 is outside"},
      {"com_y=0.6", "com_y = 0.6 is outside"},
      {"random:0.6", "random:0.6 is outside [0, 0.5]"},
      {"random:-0.1", "random:-0.1 is outside"},
      {"mass=nan", "no finite number"},
      {"mass=", "no finite number"},
      {"weight=0.1", "unknown quantity 'weight'"},
      {"mass", "bad item 'mass'"},
      {"mass=0.1,", "bad item ''"},
  };
  for (const Case& c : cases) {
    fp::ModelError me;
    me.mass = 0.123;
    const flatrate::Error e = fp::parse_model_error(c.spec, 1, &me);
    EXPECT_EQ(e.status, Status::kInvalidArgument) << c.spec;
    EXPECT_NE(std::string(e.message.c_str()).find(c.words), std::string::npos) << c.spec << ": " << e.message.c_str();
    EXPECT_TRUE(me.none()) << c.spec;  // nothing half-parsed is left behind
  }
  fp::ModelError code;
  code.inertia = -0.8;
  RotorGeometryD out;
  EXPECT_EQ(fp::apply_model_error(load(kFirefly), code, &out).status, Status::kInvalidArgument);
}

// random:F draws from the seed: reproducible, different across seeds, inside its bounds; named
// items after it override what it drew.
TEST(ModelError, RandomIsSeededAndBounded) {
  const fp::ModelError a = parse("random:0.2", 5), b = parse("random:0.2", 5), c = parse("random:0.2", 6);
  EXPECT_EQ(a.mass, b.mass);
  EXPECT_EQ(a.com, b.com);
  EXPECT_EQ(a.tilt_azimuth, b.tilt_azimuth);
  EXPECT_NE(a.mass, c.mass);
  double spread = 0.0;
  for (std::uint64_t seed = 1; seed <= 200; ++seed) {
    const fp::ModelError e = parse("random:0.2", seed);
    for (double f : {e.mass, e.inertia, e.k_n, e.k_m, e.tau}) {
      EXPECT_LE(std::abs(f), 0.2);
      spread = std::max(spread, std::abs(f));
    }
    EXPECT_LE(e.com.norm(), 0.2 / 5.0 + 1e-15);
    for (double t : e.tilt_rotor) EXPECT_LE(t, 0.02 + 1e-15);
  }
  EXPECT_GT(spread, 0.19);  // the draws fill the interval
  const fp::ModelError o = parse("random:0.2,mass=0.3", 5);
  EXPECT_EQ(o.mass, 0.3);
  EXPECT_EQ(o.k_n, a.k_n);
}

// The plant with 20 % more mass and 15 % less k_n: its own hover speeds (World::reset_hover)
// are the closed form sqrt(1.2 m g / (6 * 0.85 k_n)), and at the nominal hover speeds (what the
// autopilot believes holds it) it accelerates by g (0.85 / 1.2 - 1).
TEST(ModelError, MassAndThrustConstantChangeHoverSpeedAndThrust) {
  for (const std::string& path : {kFirefly, kQuad}) {
    const RotorGeometryD g = load(path);
    const RotorGeometryD p = perturbed(g, "mass=0.2,kn=-0.15");
    const int nr = g.num_rotors;
    std::unique_ptr<fp::World> w;
    fp::WorldConfig wc;
    wc.noise = false;
    ASSERT_TRUE(fp::World::create(p, wc, &w).ok());
    ASSERT_TRUE(w->reset_hover(Vector3d(0, 0, 2)).ok());
    const double n_true = hover_speed(1.2 * g.mass, 0.85 * g.rotor(0).k_n, nr);
    for (int i = 0; i < nr; ++i)
      EXPECT_NEAR(w->initial_state().rotor_speeds[static_cast<std::size_t>(i)], n_true, 1e-9 * n_true) << path;
    EXPECT_GT(n_true, 1.1 * hover_speed(g.mass, g.rotor(0).k_n, nr));  // really another vehicle

    const std::vector<double> n0(static_cast<std::size_t>(nr), hover_speed(g.mass, g.rotor(0).k_n, nr));
    const fp::GroundTruth nominal = plant_at(g, n0)->truth();
    const fp::GroundTruth wrong = plant_at(p, n0)->truth();
    EXPECT_NEAR(nominal.a_W.z(), 0.0, 1e-9) << path;
    EXPECT_NEAR(wrong.a_W.z(), kG * (0.85 / 1.2 - 1.0), 1e-9) << path;
    EXPECT_LT(wrong.a_W.head<2>().norm(), 1e-9);
  }
}

// Inertia and moment constant: a roll and a yaw torque from the same speeds give angular
// accelerations scaled by 1 / (1 + inertia) and by (1 + km) / (1 + inertia).
TEST(ModelError, InertiaAndMomentConstantScaleAngularAcceleration) {
  const RotorGeometryD g = load(kFirefly);
  const double n0 = hover_speed(g.mass, g.rotor(0).k_n, 6);
  std::vector<double> roll(6), yaw(6);
  for (int i = 0; i < 6; ++i) {
    const double y = g.rotor(i).p_B.y();
    roll[static_cast<std::size_t>(i)] = n0 + (y > 0 ? 20.0 : -20.0);              // left side faster: roll
    yaw[static_cast<std::size_t>(i)] = n0 + (g.rotor(i).spin > 0 ? 30.0 : -30.0);  // ccw faster: yaw
  }
  const RotorGeometryD p = perturbed(g, "inertia=0.25,km=-0.2");
  const Vector3d r_nom = plant_at(g, roll)->truth().dw_B, r_err = plant_at(p, roll)->truth().dw_B;
  const Vector3d y_nom = plant_at(g, yaw)->truth().dw_B, y_err = plant_at(p, yaw)->truth().dw_B;
  ASSERT_GT(std::abs(r_nom.x()), 1.0);
  ASSERT_GT(std::abs(y_nom.z()), 0.1);
  EXPECT_NEAR(r_err.x(), r_nom.x() / 1.25, 1e-9 * std::abs(r_nom.x()));
  EXPECT_NEAR(y_err.z(), y_nom.z() * 0.8 / 1.25, 1e-9 * std::abs(y_nom.z()));
}

// CoM offset d along x_B at the nominal hover speeds: the thrust m g e_z acts at -d from the
// CoM, a pitch torque d_x m g about y_B, so dw_y = d_x m g / J_yy (no roll, no yaw).
TEST(ModelError, CentreOfMassOffsetPitchesTheVehicle) {
  const RotorGeometryD g = load(kFirefly);
  double arm = 0.0;
  for (int i = 0; i < 6; ++i) arm += g.rotor(i).p_B.head<2>().norm() / 6.0;
  const RotorGeometryD p = perturbed(g, "com_x=0.1");
  const double d_x = 0.1 * arm;
  EXPECT_NEAR((p.rotor(0).p_B - g.rotor(0).p_B).x(), -d_x, 1e-15);
  const std::vector<double> n0(6, hover_speed(g.mass, g.rotor(0).k_n, 6));
  const Vector3d dw = plant_at(p, n0)->truth().dw_B;
  ASSERT_NEAR(g.inertia(0, 1), 0.0, 1e-12);  // the closed form below needs a diagonal inertia
  ASSERT_NEAR(g.inertia(1, 2), 0.0, 1e-12);
  EXPECT_NEAR(dw.y(), d_x * g.mass * kG / g.inertia(1, 1), 1e-9);
  EXPECT_NEAR(dw.x(), 0.0, 1e-9);
  EXPECT_NEAR(dw.z(), 0.0, 1e-9);
}

// Rotor axes tilted by theta about their arms: each thrust leans tangentially, together a yaw
// torque -sin(theta) sum_i R_i F_i (R_i the arm), F_i = m g / 6 at hover; the reaction
// moments (cos(theta) k_m F, alternating spins) still cancel.
TEST(ModelError, RotorTiltYawsTheVehicle) {
  const RotorGeometryD g = load(kFirefly);
  const double theta = 0.05;
  const RotorGeometryD p = perturbed(g, "tilt=0.05");
  double torque = 0.0;
  const double F = g.mass * kG / 6.0;
  for (int i = 0; i < 6; ++i) {
    EXPECT_NEAR(p.rotor(i).axis_B.z(), std::cos(theta), 1e-12);
    torque -= std::sin(theta) * g.rotor(i).p_B.head<2>().norm() * F;
  }
  const std::vector<double> n0(6, hover_speed(g.mass, g.rotor(0).k_n, 6));
  const fp::GroundTruth t = plant_at(p, n0)->truth();
  EXPECT_NEAR(t.dw_B.z(), torque / g.inertia(2, 2), 1e-9);
  EXPECT_NEAR(t.a_W.z(), kG * (std::cos(theta) - 1.0), 1e-9);  // less lift
  // random tilt: every axis leans by at most F/10, so lift drops by at most 1 - cos(F/10)
  const RotorGeometryD r = perturbed(g, "random:0.5");
  for (int i = 0; i < 6; ++i) EXPECT_GE(r.rotor(i).axis_B.z(), std::cos(0.05) - 1e-12);
}

// Motor time constants scaled by 1 + tau: a step from n0 to c follows c + (n0 - c) e^(-t/tau').
TEST(ModelError, MotorTimeConstantChangesTheLag) {
  const RotorGeometryD g = load(kQuad);
  const RotorGeometryD p = perturbed(g, "tau=0.4");
  const double n0 = hover_speed(g.mass, g.rotor(0).k_n, g.num_rotors);
  auto plant = plant_at(p, std::vector<double>(static_cast<std::size_t>(g.num_rotors), n0));
  const std::vector<double> cmd(static_cast<std::size_t>(g.num_rotors), n0 + 100.0);
  fp::StepOutput out;
  for (int k = 0; k < 20; ++k) out = plant->step(cmd.data(), g.num_rotors);
  const double tau = 1.4 * g.rotor(0).tau_up;
  EXPECT_NEAR(out.truth.rotor_speeds[0], n0 + 100.0 * (1.0 - std::exp(-0.02 / tau)), 1e-9);
  EXPECT_GT(std::abs(out.truth.rotor_speeds[0] - (n0 + 100.0 * (1.0 - std::exp(-0.02 / g.rotor(0).tau_up)))), 1.0);
}
