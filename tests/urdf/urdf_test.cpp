// Tests of the URDF loader (include/flatrate/urdf.hpp, src/urdf_geometry.cpp).
#include "flatrate/urdf.hpp"

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <clocale>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "comma_locale.hpp"

namespace flatrate {
namespace {

const std::string kModels = FLATRATE_MODELS_DIR;

bool contains(const Error& e, const char* text) {
  return std::string(e.message.c_str()).find(text) != std::string::npos;
}

// Full-precision number text (std::to_string keeps only 6 decimals).
std::string num(double v) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.17g", v);
  return buf;
}

// --- small URDF builder for the bad-input and semantics cases ---------------------------
std::string inertial(double m, double ixx, double iyy, double izz, const std::string& origin = "") {
  return "<inertial>" + origin + "<mass value=\"" + num(m) + "\"/><inertia ixx=\"" +
         num(ixx) + "\" ixy=\"0\" ixz=\"0\" iyy=\"" + num(iyy) + "\" iyz=\"0\" izz=\"" +
         num(izz) + "\"/></inertial>";
}

std::string rotor_joint(int i, double x, double y, double z, const std::string& parent = "base_link",
                        const std::string& rpy = "0 0 0") {
  const std::string n = std::to_string(i);
  return "<joint name=\"rotor_" + n + "_joint\" type=\"continuous\"><origin xyz=\"" + num(x) + " " +
         num(y) + " " + num(z) + "\" rpy=\"" + rpy + "\"/><axis xyz=\"0 0 1\"/><parent link=\"" +
         parent + "\"/><child link=\"rotor_" + n + "\"/></joint><link name=\"rotor_" + n + "\">" +
         inertial(0.005, 1e-7, 1e-7, 1e-7) + "</link>";
}

std::string flatrate_rotor(int i, const char* spin, const std::string& k_m = "0.016",
                           const std::string& n_max = "838") {
  return "<flatrate:rotor joint=\"rotor_" + std::to_string(i) + "_joint\" spin=\"" + spin +
         "\" k_n=\"8.54858e-6\" k_m=\"" + k_m + "\" n_max=\"" + n_max + "\"/>";
}

std::string motor_plugin(int i, const char* dir, const std::string& motor_constant = "8.54858e-06") {
  return "<gazebo><plugin name=\"m" + std::to_string(i) +
         "\" filename=\"librotors_gazebo_motor_model.so\"><jointName>rotor_" + std::to_string(i) +
         "_joint</jointName><turningDirection>" + dir + "</turningDirection><timeConstantUp>0.0125</timeConstantUp>"
         "<timeConstantDown>0.025</timeConstantDown><maxRotVelocity>838</maxRotVelocity><motorConstant>" +
         motor_constant + "</motorConstant><momentConstant>0.016</momentConstant><motorNumber>" + std::to_string(i) +
         "</motorNumber></plugin></gazebo>";
}

std::string robot(const std::string& body) {
  return "<?xml version=\"1.0\"?><robot name=\"test\" xmlns:flatrate=\"https://github.com/flatrate/flatrate/urdf\">" +
         body + "</robot>";
}

std::string base(double m = 1.0, double ixx = 0.02, double iyy = 0.02, double izz = 0.04) {
  return "<link name=\"base_link\">" + inertial(m, ixx, iyy, izz) + "</link>";
}

// A plain X quadrotor; `spins` gives the four turning directions.
std::string quad(const char* const spins[4], bool rotors_style = false, double ixx = 0.02, double mass = 1.0) {
  std::string b = base(mass, ixx);
  const double a = 0.2 / std::sqrt(2.0);
  const double xy[4][2] = {{a, a}, {-a, a}, {-a, -a}, {a, -a}};
  for (int i = 0; i < 4; ++i) b += rotor_joint(i, xy[i][0], xy[i][1], 0.03);
  for (int i = 0; i < 4; ++i) b += rotors_style ? motor_plugin(i, spins[i]) : flatrate_rotor(i, spins[i]);
  return robot(b);
}
const char* const kAlternating[4] = {"ccw", "cw", "ccw", "cw"};

// Eq (15) of the paper: the FireFly allocation matrix with the eq (16) factors removed.
Eigen::Matrix<double, 4, 6> paper_eq15() {
  const double s = 0.5, c = std::sqrt(3.0) / 2.0;
  Eigen::Matrix<double, 4, 6> A;
  A << s, 1, s, -s, -1, -s,  //
      -c, 0, c, c, 0, -c,    //
      -1, 1, -1, 1, -1, 1,   //
      1, 1, 1, 1, 1, 1;
  return A;
}

// The allocation matrix of a geometry with K = diag(l k_n, l k_n, k_n k_m, k_n) factored
// out (eq 15-16): column j = [(p_j x a_j)_xy / l, -spin_j a_j . e_z ... , a_z].
Eigen::MatrixXd factored_allocation(const RotorGeometryD& g, double l) {
  Eigen::MatrixXd A(4, g.num_rotors);
  for (int j = 0; j < g.num_rotors; ++j) {
    const RotorD& r = g.rotor(j);
    const Eigen::Vector3d m = r.p_B.cross(r.axis_B) - r.spin * r.k_m * r.axis_B;  // moment per unit force
    A(0, j) = m.x() / l;
    A(1, j) = m.y() / l;
    A(2, j) = m.z() / r.k_m;
    A(3, j) = r.axis_B.z();
  }
  return A;
}

// --- the shipped FireFly ----------------------------------------------------------------
TEST(Urdf, FireflyIsTheSameVehicleAsMakeFirefly) {
  UrdfVehicle v;
  const Error err = load_urdf_vehicle(kModels + "/firefly.urdf", &v);
  ASSERT_TRUE(err.ok()) << err.message.c_str();
  const RotorGeometryD& g = v.geometry;
  const RotorGeometryD ref = make_firefly<double>();
  EXPECT_EQ(v.name, "firefly");
  EXPECT_EQ(v.root_link, "base_link");
  ASSERT_EQ(g.num_rotors, 6);
  EXPECT_NEAR(g.mass, ref.mass, 1e-12);
  EXPECT_LT((g.p_com_root - ref.p_com_root).norm(), 1e-12);
  for (int i = 0; i < 6; ++i) {
    const RotorD& r = g.rotor(i);
    const RotorD& e = ref.rotor(i);
    EXPECT_LT((r.p_B - e.p_B).norm(), 1e-12) << "rotor " << i + 1;
    EXPECT_LT((r.axis_B - e.axis_B).norm(), 1e-12) << "rotor " << i + 1;
    EXPECT_EQ(r.spin, e.spin) << "rotor " << i + 1;
    EXPECT_DOUBLE_EQ(r.k_n, e.k_n);
    EXPECT_DOUBLE_EQ(r.k_m, e.k_m);
    EXPECT_DOUBLE_EQ(r.n_min, e.n_min);
    EXPECT_DOUBLE_EQ(r.n_max, e.n_max);
    EXPECT_DOUBLE_EQ(r.tau_up, e.tau_up);
    EXPECT_DOUBLE_EQ(r.tau_down, e.tau_down);
    EXPECT_EQ(v.rotors[static_cast<std::size_t>(i)].joint, "rotor_" + std::to_string(i) + "_joint");
    EXPECT_DOUBLE_EQ(v.rotors[static_cast<std::size_t>(i)].rotor_drag_coefficient, 8.06428e-05);
  }
  // make_firefly treats rotors as point masses; the URDF rotor links also carry their own
  // (RotorS box) inertia, which is the only difference.
  const double m = 0.005;
  const Eigen::Vector3d own(m / 12 * (0.015 * 0.015 + 0.003 * 0.003), m / 12 * (0.1 * 0.1 + 0.003 * 0.003),
                            m / 12 * (0.1 * 0.1 + 0.015 * 0.015));
  const Eigen::Matrix3d expected = ref.inertia + Eigen::Matrix3d(6.0 * own.asDiagonal());
  EXPECT_LT((g.inertia - expected).cwiseAbs().maxCoeff(), 1e-12) << g.inertia;
}

TEST(Urdf, FireflySpinsAndEq15) {
  RotorGeometryD g;
  const Error err = load_urdf_geometry(kModels + "/firefly.urdf", &g);
  ASSERT_TRUE(err.ok()) << err.message.c_str();
  const int spins[6] = {1, -1, 1, -1, 1, -1};  // ccw, cw, ... from front-left at 30 deg
  for (int i = 0; i < 6; ++i) EXPECT_EQ(g.rotor(i).spin, spins[i]);
  const Eigen::MatrixXd A = factored_allocation(g, 0.215);
  EXPECT_LT((A - paper_eq15()).cwiseAbs().maxCoeff(), 1e-12) << A;
  EXPECT_EQ(control_rank(g), 4);
}

TEST(Urdf, FireflyLumpedParametersMatchTheCrossCheck) {
  RotorGeometryD g;
  ASSERT_TRUE(load_urdf_geometry(kModels + "/firefly.urdf", &g).ok());
  const double l = 0.215, kn = g.rotor(0).k_n, km = g.rotor(0).k_m;
  // eq (18) with K of eq (16); REFERENCES.md cross-check values (body inertia only):
  // 5.3e-5, 4.0e-5, 1.4e-6, 5.7e-6. The rotors add ~2 % inertia and 2 % mass.
  EXPECT_NEAR(l * kn / g.inertia(0, 0), 5.3e-5, 0.05 * 5.3e-5);
  EXPECT_NEAR(l * kn / g.inertia(1, 1), 4.0e-5, 0.05 * 4.0e-5);
  EXPECT_NEAR(kn * km / g.inertia(2, 2), 1.4e-6, 0.05 * 1.4e-6);
  EXPECT_NEAR(kn / g.mass, 5.7e-6, 0.05 * 5.7e-6);
}

// --- every shipped model ----------------------------------------------------------------
struct ModelCase {
  const char* file;
  int rotors;
  double tilt_deg;
};

class ShippedModel : public ::testing::TestWithParam<ModelCase> {};

TEST_P(ShippedModel, LoadsValidFullRank) {
  const ModelCase c = GetParam();
  RotorGeometryD g;
  const Error err = load_urdf_geometry(kModels + "/" + c.file, &g);
  ASSERT_TRUE(err.ok()) << err.message.c_str();
  EXPECT_TRUE(validate(g).ok());
  EXPECT_EQ(g.num_rotors, c.rotors);
  EXPECT_EQ(control_rank(g), 4);
  int spin_sum = 0;
  for (int i = 0; i < g.num_rotors; ++i) {
    const RotorD& r = g.rotor(i);
    spin_sum += r.spin;
    EXPECT_EQ(r.spin, i % 2 == 0 ? 1 : -1);  // ccw first, alternating
    EXPECT_NEAR(r.axis_B.norm(), 1.0, 1e-12);
    EXPECT_NEAR(r.axis_B.z(), std::cos(c.tilt_deg * M_PI / 180.0), 1e-12);
    // A tilt is about the arm: the thrust axis stays perpendicular to the arm direction.
    const Eigen::Vector3d arm(r.p_B.x(), r.p_B.y(), 0.0);
    EXPECT_NEAR(arm.normalized().dot(r.axis_B), 0.0, 1e-12);
    EXPECT_NEAR(arm.norm(), 0.215, 1e-12);
  }
  EXPECT_EQ(spin_sum, 0);
  // The CoM is the body frame origin: sum of m_i r_i about it vanishes (checked via the
  // rotors' symmetric layout: their mean horizontal position is zero).
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (int i = 0; i < g.num_rotors; ++i) mean += g.rotor(i).p_B / g.num_rotors;
  EXPECT_NEAR(mean.x(), 0.0, 1e-12);
  EXPECT_NEAR(mean.y(), 0.0, 1e-12);
}

INSTANTIATE_TEST_SUITE_P(Models, ShippedModel,
                         ::testing::Values(ModelCase{"firefly.urdf", 6, 0.0}, ModelCase{"quadrotor_x.urdf", 4, 0.0},
                                           ModelCase{"quadrotor_plus.urdf", 4, 0.0},
                                           ModelCase{"hexacopter_tilted.urdf", 6, 20.0}),
                         [](const ::testing::TestParamInfo<ModelCase>& info) {
                           std::string n = info.param.file;
                           return n.substr(0, n.find('.'));
                         });

TEST(Urdf, QuadrotorLayouts) {
  RotorGeometryD x, p;
  ASSERT_TRUE(load_urdf_geometry(kModels + "/quadrotor_x.urdf", &x).ok());
  ASSERT_TRUE(load_urdf_geometry(kModels + "/quadrotor_plus.urdf", &p).ok());
  const double a = 0.215 / std::sqrt(2.0);
  EXPECT_NEAR(x.rotor(0).p_B.x(), a, 1e-12);  // rotor 1 front-left at 45 deg
  EXPECT_NEAR(x.rotor(0).p_B.y(), a, 1e-12);
  EXPECT_NEAR(p.rotor(0).p_B.x(), 0.215, 1e-12);  // rotor 1 front
  EXPECT_NEAR(p.rotor(0).p_B.y(), 0.0, 1e-12);
  EXPECT_NEAR(p.rotor(1).p_B.y(), 0.215, 1e-12);  // rotor 2 left
  EXPECT_NEAR(x.mass, 1.02, 1e-12);
  EXPECT_NEAR(p.mass, 1.02, 1e-12);
  // Same bodies and rotors, so the same inertia up to the rotors' 45 deg rotation: the
  // z entry is identical, and the x/y entries agree to the rotor-layout difference (zero
  // for a symmetric point-mass layout; the rotor links' own inertia is not axisymmetric).
  EXPECT_NEAR(x.inertia(2, 2), p.inertia(2, 2), 1e-12);
  EXPECT_NEAR(x.inertia(0, 0), p.inertia(0, 0), 1e-12);
}

// --- semantics ---------------------------------------------------------------------------
TEST(Urdf, RotorsBlocksAndFlatrateElementsAgree) {
  RotorGeometryD a, b;
  const Error ea = parse_urdf_geometry(quad(kAlternating, true), &a);
  const Error eb = parse_urdf_geometry(quad(kAlternating, false), &b);
  ASSERT_TRUE(ea.ok()) << ea.message.c_str();
  ASSERT_TRUE(eb.ok()) << eb.message.c_str();
  for (int i = 0; i < 4; ++i) {
    EXPECT_LT((a.rotor(i).p_B - b.rotor(i).p_B).norm(), 1e-15);
    EXPECT_EQ(a.rotor(i).spin, b.rotor(i).spin);
    EXPECT_EQ(a.rotor(i).k_n, b.rotor(i).k_n);
  }
  // flatrate:rotor defaults: n_min 0, RotorS' time constants 1/80 s and 1/40 s.
  EXPECT_EQ(b.rotor(0).n_min, 0.0);
  EXPECT_DOUBLE_EQ(b.rotor(0).tau_up, 1.0 / 80.0);
  EXPECT_DOUBLE_EQ(b.rotor(0).tau_down, 1.0 / 40.0);
}

TEST(Urdf, FlatrateElementOverridesPluginFields) {
  std::string body = base();
  const double a = 0.2 / std::sqrt(2.0);
  const double xy[4][2] = {{a, a}, {-a, a}, {-a, -a}, {a, -a}};
  for (int i = 0; i < 4; ++i) body += rotor_joint(i, xy[i][0], xy[i][1], 0.0);
  for (int i = 0; i < 4; ++i) body += motor_plugin(i, kAlternating[i]);
  body += "<flatrate:rotor joint=\"rotor_2_joint\" n_min=\"100\"/>";
  RotorGeometryD g;
  const Error err = parse_urdf_geometry(robot(body), &g);
  ASSERT_TRUE(err.ok()) << err.message.c_str();
  EXPECT_EQ(g.rotor(2).n_min, 100.0);
  EXPECT_EQ(g.rotor(1).n_min, 0.0);
  EXPECT_EQ(g.rotor(2).n_max, 838.0);
}

TEST(Urdf, OrderFollowsMotorNumberNotDocumentOrder) {
  std::string body = base();
  const double a = 0.2 / std::sqrt(2.0);
  const double xy[4][2] = {{a, a}, {-a, a}, {-a, -a}, {a, -a}};
  for (int i = 3; i >= 0; --i) body += rotor_joint(i, xy[i][0], xy[i][1], 0.0);
  for (int i = 3; i >= 0; --i) body += motor_plugin(i, kAlternating[i]);
  UrdfVehicle v;
  const Error err = parse_urdf_vehicle(robot(body), &v);
  ASSERT_TRUE(err.ok()) << err.message.c_str();
  for (int i = 0; i < 4; ++i) {
    EXPECT_EQ(v.rotors[static_cast<std::size_t>(i)].joint, "rotor_" + std::to_string(i) + "_joint");
    EXPECT_NEAR(v.geometry.rotor(i).p_B.x(), xy[i][0], 1e-12);
  }
}

TEST(Urdf, InertiaIsRotatedShiftedAndCombined) {
  // Base link: 1 kg, inertia diag(1, 2, 3) in an inertial frame yawed by 90 deg and
  // offset by 0.1 m in x. Rotors: 4 x 0.005 kg at z = 0. An arm link (2 kg point mass)
  // hangs off a fixed joint at z = -0.5.
  const std::string origin = "<origin xyz=\"0.1 0 0\" rpy=\"0 0 1.5707963267948966\"/>";
  std::string body = "<link name=\"base_link\">" + inertial(1.0, 1.0, 2.0, 3.0, origin) + "</link>";
  body += "<joint name=\"j\" type=\"fixed\"><origin xyz=\"0 0 -0.5\"/><parent link=\"base_link\"/>"
          "<child link=\"payload\"/></joint><link name=\"payload\">" + inertial(2.0, 0, 0, 0) + "</link>";
  const double xy[4][2] = {{0.2, 0}, {0, 0.2}, {-0.2, 0}, {0, -0.2}};
  for (int i = 0; i < 4; ++i) body += rotor_joint(i, xy[i][0], xy[i][1], 0.0) + flatrate_rotor(i, kAlternating[i]);
  RotorGeometryD g;
  const Error err = parse_urdf_geometry(robot(body), &g);
  ASSERT_TRUE(err.ok()) << err.message.c_str();
  const double M = 1.0 + 2.0 + 4 * 0.005;
  EXPECT_NEAR(g.mass, M, 1e-12);
  const Eigen::Vector3d com(0.1 * 1.0 / M, 0.0, -0.5 * 2.0 / M);
  EXPECT_LT((g.p_com_root - com).norm(), 1e-12);
  auto pt = [](double m, const Eigen::Vector3d& r) {
    return Eigen::Matrix3d(m * (r.squaredNorm() * Eigen::Matrix3d::Identity() - r * r.transpose()));
  };
  Eigen::Matrix3d I = Eigen::Vector3d(2.0, 1.0, 3.0).asDiagonal();  // yawed: x and y swap
  I += pt(1.0, Eigen::Vector3d(0.1, 0, 0) - com) + pt(2.0, Eigen::Vector3d(0, 0, -0.5) - com);
  for (int i = 0; i < 4; ++i) {
    I += pt(0.005, Eigen::Vector3d(xy[i][0], xy[i][1], 0) - com);
    I += Eigen::Matrix3d(Eigen::Vector3d(1e-7, 1e-7, 1e-7).asDiagonal());
  }
  EXPECT_LT((g.inertia - I).cwiseAbs().maxCoeff(), 1e-12) << g.inertia << "\n\n" << I;
  EXPECT_LT((g.rotor(0).p_B - (Eigen::Vector3d(0.2, 0, 0) - com)).norm(), 1e-12);
}

TEST(Urdf, RotorsOnArmLinksComposeTransforms) {
  // Arm links on fixed joints, yawed by 90 deg; the rotor joint sits at x = 0.2 in the arm
  // frame and is tilted by a pitch of 10 deg, so its axis is R_arm * R_pitch * e_z.
  std::string body = base();
  for (int i = 0; i < 4; ++i) {
    const double yaw = M_PI / 2 * i;
    body += "<joint name=\"arm_" + std::to_string(i) + "\" type=\"fixed\"><origin xyz=\"0 0 0.01\" rpy=\"0 0 " +
            num(yaw) + "\"/><parent link=\"base_link\"/><child link=\"arm_link_" + std::to_string(i) +
            "\"/></joint><link name=\"arm_link_" + std::to_string(i) + "\"/>";
    body += rotor_joint(i, 0.2, 0.0, 0.0, "arm_link_" + std::to_string(i), "0 0.17453292519943295 0");
    body += flatrate_rotor(i, kAlternating[i]);
  }
  RotorGeometryD g;
  const Error err = parse_urdf_geometry(robot(body), &g);
  ASSERT_TRUE(err.ok()) << err.message.c_str();
  for (int i = 0; i < 4; ++i) {
    const double yaw = M_PI / 2 * i;
    const Eigen::Matrix3d R = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix() *
                              Eigen::AngleAxisd(0.17453292519943295, Eigen::Vector3d::UnitY()).toRotationMatrix();
    EXPECT_LT((g.rotor(i).axis_B - R.col(2)).norm(), 1e-12);
    const Eigen::Vector3d p_root(0.2 * std::cos(yaw), 0.2 * std::sin(yaw), 0.01);
    EXPECT_LT((g.rotor(i).p_B - (p_root - g.p_com_root)).norm(), 1e-12);
  }
}

TEST(Urdf, LinksOnOtherJointsCountAtZeroPosition) {
  // RotorS attaches its IMU link with a revolute joint with zero limits: its mass belongs to
  // the vehicle, evaluated at the joint's zero position.
  std::string text = quad(kAlternating);
  text.insert(text.rfind("</robot>"),
              "<joint name=\"imu_joint\" type=\"revolute\"><origin xyz=\"0 0 -0.1\"/><axis xyz=\"1 0 0\"/>"
              "<limit lower=\"0\" upper=\"0\" effort=\"0\" velocity=\"0\"/><parent link=\"base_link\"/>"
              "<child link=\"imu_link\"/></joint><link name=\"imu_link\">" +
                  inertial(0.015, 1e-5, 1e-5, 1e-5) + "</link>");
  RotorGeometryD g;
  const Error err = parse_urdf_geometry(text, &g);
  ASSERT_TRUE(err.ok()) << err.message.c_str();
  EXPECT_NEAR(g.mass, 1.0 + 4 * 0.005 + 0.015, 1e-12);
  EXPECT_NEAR(g.p_com_root.z(), (4 * 0.005 * 0.03 - 0.015 * 0.1) / g.mass, 1e-12);
}

// --- bad input: one test each -----------------------------------------------------------
TEST(UrdfErrors, FileMissing) {
  RotorGeometryD g;
  const Error err = load_urdf_geometry("/nonexistent/dir/vehicle.urdf", &g);
  EXPECT_EQ(err.status, Status::kIoError);
  EXPECT_TRUE(contains(err, "/nonexistent/dir/vehicle.urdf")) << err.message.c_str();
  EXPECT_EQ(g.num_rotors, 0);  // untouched
}

TEST(UrdfErrors, XmlMalformed) {
  RotorGeometryD g;
  const Error err = parse_urdf_geometry("<robot name=\"x\">\n<link name=\"a\">\n</robot>", &g);
  EXPECT_EQ(err.status, Status::kParseError);
  EXPECT_TRUE(contains(err, "not well-formed XML")) << err.message.c_str();
  EXPECT_TRUE(contains(err, "line")) << err.message.c_str();
}

TEST(UrdfErrors, UrdfRejectedByUrdfdom) {
  RotorGeometryD g;
  // Well-formed XML, but the joint names a link that does not exist.
  const Error err = parse_urdf_geometry(
      robot(base() + "<joint name=\"j\" type=\"fixed\"><parent link=\"base_link\"/><child link=\"ghost\"/></joint>"), &g);
  EXPECT_EQ(err.status, Status::kParseError);
  EXPECT_TRUE(contains(err, "urdfdom")) << err.message.c_str();
}

TEST(UrdfErrors, NoRotors) {
  RotorGeometryD g;
  const Error err = parse_urdf_geometry(robot(base()), &g);
  EXPECT_EQ(err.status, Status::kInvalidArgument);
  EXPECT_TRUE(contains(err, "no rotors")) << err.message.c_str();
}

TEST(UrdfErrors, RotorSetCannotControlFourAxes) {
  // All four rotors spin the same way: the yaw row is a multiple of the thrust row.
  const char* const same[4] = {"ccw", "ccw", "ccw", "ccw"};
  RotorGeometryD g;
  const Error err = parse_urdf_geometry(quad(same), &g);
  EXPECT_EQ(err.status, Status::kInfeasible);
  EXPECT_TRUE(contains(err, "rank 3")) << err.message.c_str();
  // Three rotors can never give four independent axes.
  std::string body = base();
  for (int i = 0; i < 3; ++i) {
    const double th = 2 * M_PI / 3 * i;
    body += rotor_joint(i, 0.2 * std::cos(th), 0.2 * std::sin(th), 0.0) + flatrate_rotor(i, i % 2 ? "cw" : "ccw");
  }
  const Error err3 = parse_urdf_geometry(robot(body), &g);
  EXPECT_EQ(err3.status, Status::kInfeasible);
  EXPECT_TRUE(contains(err3, "rank 3")) << err3.message.c_str();
}

TEST(UrdfErrors, NonPositiveConstants) {
  RotorGeometryD g;
  std::string body = base();
  const double a = 0.2 / std::sqrt(2.0);
  const double xy[4][2] = {{a, a}, {-a, a}, {-a, -a}, {a, -a}};
  for (int i = 0; i < 4; ++i) body += rotor_joint(i, xy[i][0], xy[i][1], 0.0);
  std::string zero_kn = body, neg_km = body, zero_nmax = body, missing = body;
  for (int i = 0; i < 4; ++i) {
    zero_kn += motor_plugin(i, kAlternating[i], i == 2 ? "0" : "8.54858e-06");
    neg_km += flatrate_rotor(i, kAlternating[i], i == 1 ? "-0.016" : "0.016");
    zero_nmax += flatrate_rotor(i, kAlternating[i], "0.016", i == 3 ? "0" : "838");
    if (i != 0) missing += flatrate_rotor(i, kAlternating[i]);
  }
  Error err = parse_urdf_geometry(robot(zero_kn), &g);
  EXPECT_EQ(err.status, Status::kInvalidArgument);
  EXPECT_TRUE(contains(err, "rotor_2_joint") && contains(err, "k_n") && contains(err, "positive")) << err.message.c_str();
  err = parse_urdf_geometry(robot(neg_km), &g);
  EXPECT_EQ(err.status, Status::kInvalidArgument);
  EXPECT_TRUE(contains(err, "rotor_1_joint") && contains(err, "k_m") && contains(err, "-0.016")) << err.message.c_str();
  err = parse_urdf_geometry(robot(zero_nmax), &g);
  EXPECT_EQ(err.status, Status::kInvalidArgument);
  EXPECT_TRUE(contains(err, "rotor_3_joint") && contains(err, "n_max")) << err.message.c_str();
  err = parse_urdf_geometry(robot(missing), &g);
  EXPECT_EQ(err.status, Status::kInvalidArgument);
  EXPECT_TRUE(contains(err, "rotor_0_joint") && contains(err, "no constants")) << err.message.c_str();
  EXPECT_EQ(g.num_rotors, 0);
}

TEST(UrdfErrors, ZeroMass) {
  RotorGeometryD g;
  std::string body = "<link name=\"base_link\"/>";
  const double a = 0.2 / std::sqrt(2.0);
  const double xy[4][2] = {{a, a}, {-a, a}, {-a, -a}, {a, -a}};
  for (int i = 0; i < 4; ++i) {
    const std::string n = std::to_string(i);
    body += "<joint name=\"rotor_" + n + "_joint\" type=\"continuous\"><origin xyz=\"" + num(xy[i][0]) +
            " " + num(xy[i][1]) + " 0\"/><axis xyz=\"0 0 1\"/><parent link=\"base_link\"/>"
            "<child link=\"rotor_" + n + "\"/></joint><link name=\"rotor_" + n + "\"/>" +
            flatrate_rotor(i, kAlternating[i]);
  }
  const Error err = parse_urdf_geometry(robot(body), &g);
  EXPECT_EQ(err.status, Status::kInvalidArgument);
  EXPECT_TRUE(contains(err, "mass is zero")) << err.message.c_str();
}

TEST(UrdfErrors, InertiaNotPositiveDefinite) {
  RotorGeometryD g;
  const Error err = parse_urdf_geometry(quad(kAlternating, false, -0.5), &g);
  EXPECT_EQ(err.status, Status::kInvalidArgument);
  EXPECT_TRUE(contains(err, "not positive definite")) << err.message.c_str();
}

TEST(UrdfErrors, ConstantsForAJointThatIsNotARotor) {
  RotorGeometryD g;
  std::string text = quad(kAlternating);
  text.insert(text.rfind("</robot>"), flatrate_rotor(7, "ccw"));
  const Error err = parse_urdf_geometry(text, &g);
  EXPECT_EQ(err.status, Status::kInvalidArgument);
  EXPECT_TRUE(contains(err, "rotor_7_joint")) << err.message.c_str();
}

TEST(UrdfErrors, BadTurningDirection) {
  const char* const bad[4] = {"ccw", "clockwise", "ccw", "cw"};
  RotorGeometryD g;
  const Error err = parse_urdf_geometry(quad(bad, true), &g);
  EXPECT_EQ(err.status, Status::kParseError);
  EXPECT_TRUE(contains(err, "turningDirection")) << err.message.c_str();
}

TEST(UrdfErrors, NullOutput) {
  EXPECT_EQ(parse_urdf_geometry(quad(kAlternating), nullptr).status, Status::kInvalidArgument);
  EXPECT_EQ(load_urdf_vehicle(kModels + "/firefly.urdf", nullptr).status, Status::kInvalidArgument);
}

// --- issue 13: bad numbers, rotors that cannot lift, the host's locale -------------------

// `text` with the first occurrence of `from` replaced by `to` (which must exist).
std::string replaced(std::string text, const std::string& from, const std::string& to) {
  const std::size_t at = text.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  if (at != std::string::npos) text.replace(at, from.size(), to);
  return text;
}

TEST(UrdfErrors, MassThatIsNotAFiniteNumberIsAnError) {
  // docs/urdf.md: a link with non-finite mass or inertia is an error naming the link. The
  // base link is the first <mass>; urdfdom alone drops it or ignores it (finding 7).
  const std::string good = quad(kAlternating);
  RotorGeometryD g;
  ASSERT_TRUE(parse_urdf_geometry(good, &g).ok());
  for (const char* bad : {"nan", "NaN", "inf", "-inf", "1e999"}) {
    RotorGeometryD h;
    const Error err = parse_urdf_geometry(replaced(good, "<mass value=\"1\"", std::string("<mass value=\"") + bad + "\""), &h);
    EXPECT_FALSE(err.ok()) << bad;
    EXPECT_TRUE(contains(err, "base_link") && contains(err, "mass")) << bad << ": " << err.message.c_str();
    EXPECT_EQ(h.num_rotors, 0) << bad;
  }
  const Error garbage = parse_urdf_geometry(replaced(good, "<mass value=\"1\"", "<mass value=\"heavy\""), &g);
  EXPECT_EQ(garbage.status, Status::kParseError);
  EXPECT_TRUE(contains(garbage, "base_link") && contains(garbage, "heavy")) << garbage.message.c_str();
  // A rotor link's mass too (the rotors' 5 g are part of the assembly).
  const Error rotor = parse_urdf_geometry(replaced(good, "<mass value=\"0.0050000000000000001\"", "<mass value=\"nan\""), &g);
  EXPECT_EQ(rotor.status, Status::kInvalidArgument);
  EXPECT_TRUE(contains(rotor, "rotor_0")) << rotor.message.c_str();
}

TEST(UrdfErrors, InertiaThatIsNotAFiniteNumberIsAnError) {
  const std::string good = quad(kAlternating);
  for (const char* attr : {"ixx", "ixy", "iyy", "izz"}) {
    const std::string from = std::string(attr) + "=\"" + (attr[1] == 'x' && attr[2] == 'y' ? "0" : attr[1] == 'z' ? "0.040000000000000001" : "0.02") + "\"";
    RotorGeometryD g;
    const Error err = parse_urdf_geometry(replaced(good, from, std::string(attr) + "=\"nan\""), &g);
    EXPECT_EQ(err.status, Status::kInvalidArgument) << attr << ": " << err.message.c_str();
    EXPECT_TRUE(contains(err, "base_link") && contains(err, attr)) << err.message.c_str();
  }
}

TEST(UrdfErrors, RotorsThatCannotLiftAreAnError) {
  // Every thrust axis pointing down (finding 8): full rank, but no thrust along +z_B.
  // (A vehicle that pushes up but less than its weight loads; hover then reports LIMITED.)
  std::string down = quad(kAlternating);
  for (int i = 0; i < 4; ++i) down = replaced(down, "<axis xyz=\"0 0 1\"/>", "<axis xyz=\"0 0 -1\"/>");
  RotorGeometryD g;
  Error err = parse_urdf_geometry(down, &g);
  EXPECT_EQ(err.status, Status::kInfeasible);
  EXPECT_TRUE(contains(err, "cannot lift") && contains(err, "down") && contains(err, "4 of 4")) << err.message.c_str();
  EXPECT_EQ(g.num_rotors, 0);
  // Two rotors (an opposite pair) up, two down: the pair that points up lifts, so it loads.
  std::string mixed = quad(kAlternating);
  mixed = replaced(mixed, "<axis xyz=\"0 0 1\"/>", "<axis xyz=\"0 0 -1\"/>");  // rotor 0
  mixed = replaced(mixed, "<axis xyz=\"0 0 1\"/>", "<axis xyz=\"0 0 X\"/>");   // rotor 1 stays
  mixed = replaced(mixed, "<axis xyz=\"0 0 1\"/>", "<axis xyz=\"0 0 -1\"/>");  // rotor 2
  mixed = replaced(mixed, "<axis xyz=\"0 0 X\"/>", "<axis xyz=\"0 0 1\"/>");
  const Error m = parse_urdf_geometry(mixed, &g);
  EXPECT_TRUE(m.status != Status::kInfeasible || !contains(m, "cannot lift")) << m.message.c_str();
}

TEST(UrdfErrors, TimeConstantThatIsNotAFiniteNumberIsAnError) {
  // tau_up="nan" used to mean "not given" and took the default (finding 9).
  std::string body = base();
  const double a = 0.2 / std::sqrt(2.0);
  const double xy[4][2] = {{a, a}, {-a, a}, {-a, -a}, {a, -a}};
  for (int i = 0; i < 4; ++i) body += rotor_joint(i, xy[i][0], xy[i][1], 0.03);
  for (const char* field : {"tau_up", "tau_down", "n_min", "k_n"}) {
    std::string text = body;
    for (int i = 0; i < 4; ++i) {
      std::string r = flatrate_rotor(i, kAlternating[i]);
      if (i == 2) {
        if (std::string(field) == "k_n")
          r = replaced(r, "k_n=\"8.54858e-6\"", "k_n=\"nan\"");
        else
          r = replaced(r, "/>", std::string(" ") + field + "=\"nan\"/>");
      }
      text += r;
    }
    RotorGeometryD g;
    const Error err = parse_urdf_geometry(robot(text), &g);
    EXPECT_EQ(err.status, Status::kParseError) << field << ": " << err.message.c_str();
    EXPECT_TRUE(contains(err, "rotor_2_joint") && contains(err, field) && contains(err, "finite")) << err.message.c_str();
  }
  // The same in a RotorS block.
  std::string rotors = quad(kAlternating, true);
  rotors = replaced(rotors, "<timeConstantUp>0.0125</timeConstantUp>", "<timeConstantUp>nan</timeConstantUp>");
  RotorGeometryD g;
  const Error err = parse_urdf_geometry(rotors, &g);
  EXPECT_EQ(err.status, Status::kParseError);
  EXPECT_TRUE(contains(err, "rotor_0_joint") && contains(err, "timeConstantUp")) << err.message.c_str();
}

TEST(Urdf, ShippedModelsLoadUnderACommaDecimalLocale) {
  // A host process (autopilot, GUI) may set LC_NUMERIC to a locale whose decimal point is
  // a comma; strtod then reads "8.54858e-06" as 8 (finding 11).
  std::vector<RotorGeometryD> reference;
  const char* models[] = {"firefly", "quadrotor_x", "quadrotor_plus", "hexacopter_tilted"};
  for (const char* m : models) {
    RotorGeometryD g;
    ASSERT_TRUE(load_urdf_geometry(kModels + "/" + m + ".urdf", &g).ok()) << m;
    reference.push_back(g);
  }
  std::string why;
  test::ScopedCommaLocale comma(&why);
  if (!comma.active()) GTEST_SKIP() << why;
  ASSERT_STREQ(std::localeconv()->decimal_point, ",");
  for (std::size_t i = 0; i < reference.size(); ++i) {
    RotorGeometryD g;
    const Error err = load_urdf_geometry(kModels + "/" + models[i] + ".urdf", &g);
    ASSERT_TRUE(err.ok()) << models[i] << ": " << err.message.c_str();
    EXPECT_EQ(g.mass, reference[i].mass) << models[i];
    EXPECT_EQ(g.inertia, reference[i].inertia) << models[i];
    ASSERT_EQ(g.num_rotors, reference[i].num_rotors);
    for (int j = 0; j < g.num_rotors; ++j) {
      EXPECT_EQ(g.rotor(j).k_n, reference[i].rotor(j).k_n) << models[i] << " rotor " << j;
      EXPECT_EQ(g.rotor(j).k_m, reference[i].rotor(j).k_m);
      EXPECT_EQ(g.rotor(j).tau_up, reference[i].rotor(j).tau_up);
      EXPECT_EQ(g.rotor(j).p_B, reference[i].rotor(j).p_B);
    }
  }
}

// Issue 27 N14: the loader refuses a vehicle no rigid body can be (validate() of
// rotor_geometry.hpp, the check every entry point shares): an assembly inertia whose largest
// principal moment exceeds the sum of the other two by over 25 %, and a total mass outside
// [1 g, 10 t]. The same URDF with a physical body loads (the control case).
TEST(UrdfErrors, PhysicallyImpossibleVehiclesAreAnError) {
  RotorGeometryD g;
  const std::string good = quad(kAlternating);
  ASSERT_TRUE(parse_urdf_geometry(good, &g).ok());
  auto replaced = [&](const std::string& from, const std::string& to) {
    std::string x = good;
    std::size_t at = 0, n = 0;
    while ((at = x.find(from, at)) != std::string::npos) {
      x.replace(at, from.size(), to);
      at += to.size();
      ++n;
    }
    EXPECT_GT(n, 0u) << from;
    return x;
  };
  // body diag(0.01, 0.01, 0.1): with the rotors (0.02 kg at 0.2 m) about 0.0104 + 0.0104 < 0.1008
  Error e = parse_urdf_geometry(replaced(inertial(1.0, 0.02, 0.02, 0.04), inertial(1.0, 0.01, 0.01, 0.1)), &g);
  EXPECT_EQ(e.status, Status::kInvalidArgument);
  EXPECT_NE(std::string(e.message.c_str()).find("not a rigid body's: the largest principal moment exceeds"),
            std::string::npos) << e.message.c_str();
  // a body within the bound (J_3 = 1.2 (J_1 + J_2)) loads
  EXPECT_TRUE(parse_urdf_geometry(replaced(inertial(1.0, 0.02, 0.02, 0.04), inertial(1.0, 0.02, 0.02, 0.048)), &g).ok());
  // 1e-300 kg everywhere, and 20 t
  std::string tiny = replaced(inertial(1.0, 0.02, 0.02, 0.04), inertial(1e-300, 0.02, 0.02, 0.04));
  const std::string rotor_mass = "<mass value=\"" + num(0.005) + "\"/>";
  for (std::size_t at; (at = tiny.find(rotor_mass)) != std::string::npos;)
    tiny.replace(at, rotor_mass.size(), "<mass value=\"1e-300\"/>");
  e = parse_urdf_geometry(tiny, &g);
  EXPECT_EQ(e.status, Status::kInvalidArgument);
  EXPECT_NE(std::string(e.message.c_str()).find("vehicle mass 5e-300 kg is outside [0.001, 10000] kg"),
            std::string::npos) << e.message.c_str();
  e = parse_urdf_geometry(replaced(inertial(1.0, 0.02, 0.02, 0.04), inertial(2e4, 0.02, 0.02, 0.04)), &g);
  EXPECT_EQ(e.status, Status::kInvalidArgument);
  EXPECT_NE(std::string(e.message.c_str()).find("is outside [0.001, 10000] kg"), std::string::npos) << e.message.c_str();
}


// The urdf fuzzer's leak (issue 27 part 8): a joint with a second <child> naming its own parent
// made urdfdom's tree of shared pointers a cycle that was never freed. Such joint graphs are
// refused before urdfdom sees them, each with its reason (crash-leak-69892e... in the corpus).
TEST(UrdfErrors, JointsThatAreNoTreeAreRefusedBeforeUrdfdom) {
  const std::string good = quad(kAlternating);
  RotorGeometryD g;
  ASSERT_TRUE(parse_urdf_geometry(good, &g).ok());
  struct Case {
    std::string xml;
    const char* reason;
  };
  const Case cases[] = {
      {replaced(good, "<child link=\"rotor_2\"/>", "<child link=\"base_link\"/><child link=\"rotor_2\"/>"),
       "needs one <parent> and one <child>, has 1 and 2"},
      {replaced(good, "<child link=\"rotor_1\"/>", "<child link=\"base_link\"/>"), "link 'base_link' is its own parent"},
      {replaced(good, "<child link=\"rotor_3\"/>", "<child link=\"rotor_0\"/>"), "'rotor_0' already has a parent joint"},
      {replaced(good, "<parent link=\"base_link\"/><child link=\"rotor_0\"/>",
                "<parent link=\"rotor_1\"/><child link=\"base_link\"/>"),
       "cycle through link"},
  };
  for (const Case& c : cases) {
    const Error e = parse_urdf_geometry(c.xml, &g);
    EXPECT_EQ(e.status, Status::kParseError) << c.reason << ": " << e.message.c_str();
    EXPECT_TRUE(contains(e, c.reason)) << e.message.c_str();
  }
}

}  // namespace
}  // namespace flatrate
