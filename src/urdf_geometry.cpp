// flatrate — vehicles from URDF (flatrate::urdf). Semantics in docs/urdf.md.
//
// urdfdom gives the kinematic tree and the inertials; tinyxml2 reads what urdfdom
// ignores: the RotorS motor-model plugin blocks (<gazebo><plugin
// filename="librotors_gazebo_motor_model.so">) and flatrate's own <flatrate:rotor/>
// elements. Nothing here prints: urdfdom's console_bridge output is captured while
// parsing and folded into the returned message.
#include "flatrate/urdf.hpp"

#include <tinyxml2.h>

#include <Eigen/Dense>
#include <Eigen/Geometry>
#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <map>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include <console_bridge/console.h>
#include <urdf_model/model.h>
#include <urdf_parser/urdf_parser.h>

#include "flatrate/control/types.hpp"  // kGravity
#include "parse_number.hpp"

namespace flatrate {
namespace {

using Eigen::Isometry3d;
using Eigen::Matrix3d;
using Eigen::Vector3d;

// ---------------------------------------------------------------------------------------
// urdfdom logs through console_bridge. While we parse, route its messages into a string
// (the first error is what the user needs) and restore the previous handler afterwards.
class CaptureHandler : public console_bridge::OutputHandler {
 public:
  void log(const std::string& text, console_bridge::LogLevel level, const char*, int) override {
    if (level >= console_bridge::CONSOLE_BRIDGE_LOG_ERROR && first_error.empty()) first_error = text;
  }
  std::string first_error;
};

class ScopedCapture {
 public:
  ScopedCapture() : previous_level_(console_bridge::getLogLevel()) {
    console_bridge::useOutputHandler(&handler_);
    console_bridge::setLogLevel(console_bridge::CONSOLE_BRIDGE_LOG_ERROR);
  }
  ~ScopedCapture() {
    console_bridge::restorePreviousOutputHandler();
    console_bridge::setLogLevel(previous_level_);
  }
  ScopedCapture(const ScopedCapture&) = delete;
  ScopedCapture& operator=(const ScopedCapture&) = delete;
  const std::string& first_error() const { return handler_.first_error; }

 private:
  CaptureHandler handler_;
  console_bridge::LogLevel previous_level_;
};

Isometry3d to_isometry(const urdf::Pose& pose) {
  Isometry3d T = Isometry3d::Identity();
  Eigen::Quaterniond q(pose.rotation.w, pose.rotation.x, pose.rotation.y, pose.rotation.z);
  if (q.norm() > 0) q.normalize();
  T.linear() = q.toRotationMatrix();
  T.translation() = Vector3d(pose.position.x, pose.position.y, pose.position.z);
  return T;
}

// Inertia of a point mass m at r about the origin: m (|r|^2 I - r r^T) (parallel axis).
Matrix3d point_inertia(double m, const Vector3d& r) {
  return m * (r.squaredNorm() * Matrix3d::Identity() - r * r.transpose());
}

// ---------------------------------------------------------------------------------------
// Rotor constants as read from the file. NaN marks "not given".
struct RotorSpec {
  std::string joint;
  std::string source;  // "motor-model plugin" or "flatrate:rotor", for messages
  int line = 0;        // line of the element, for messages
  int order = 0;       // document order of the first element naming this joint
  int index = -1;      // motorNumber / index, -1 when absent
  int spin = 0;        // +1 ccw, -1 cw, 0 not given
  double k_n = NAN, k_m = NAN, n_min = NAN, n_max = NAN, tau_up = NAN, tau_down = NAN;
  double drag = 0.0, rolling = 0.0;
};

// Strict number parsing: the whole text must be one finite double, read in the C locale
// whatever LC_NUMERIC the host process set (std::from_chars). NaN and inf are refused:
// NaN would otherwise read as "not given" and take a default.
detail::NumberParse parse_double(const char* text, double* out) {
  if (text == nullptr) return detail::NumberParse::kNotANumber;
  return detail::parse_finite_double(text, out);
}

std::string trimmed(const char* text) {
  std::string s = text ? text : "";
  const auto b = s.find_first_not_of(" \t\r\n");
  if (b == std::string::npos) return "";
  const auto e = s.find_last_not_of(" \t\r\n");
  return s.substr(b, e - b + 1);
}

// Parse "ccw"/"cw" (case-insensitive). Returns 0 for anything else.
int parse_spin(const std::string& s) {
  std::string l = s;
  std::transform(l.begin(), l.end(), l.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  if (l == "ccw") return 1;
  if (l == "cw") return -1;
  return 0;
}

bool is_motor_plugin(const tinyxml2::XMLElement* e) {
  if (std::strcmp(e->Name(), "plugin") != 0) return false;
  const char* filename = e->Attribute("filename");
  return filename != nullptr && std::strstr(filename, "rotors_gazebo_motor_model") != nullptr;
}

// Read one RotorS motor-model plugin block into `spec`.
Error read_motor_plugin(const tinyxml2::XMLElement* plugin, RotorSpec* spec) {
  const int line = plugin->GetLineNum();
  auto text_of = [plugin](const char* tag) -> const char* {
    const tinyxml2::XMLElement* c = plugin->FirstChildElement(tag);
    return c ? c->GetText() : nullptr;
  };
  spec->source = "motor-model plugin";
  spec->line = line;
  spec->joint = trimmed(text_of("jointName"));
  if (spec->joint.empty())
    return make_error(Status::kParseError, "motor-model plugin at line %d has no <jointName>", line);
  struct Field {
    const char* tag;
    double* value;
  };
  const Field fields[] = {{"motorConstant", &spec->k_n},          {"momentConstant", &spec->k_m},
                          {"maxRotVelocity", &spec->n_max},       {"timeConstantUp", &spec->tau_up},
                          {"timeConstantDown", &spec->tau_down},  {"rotorDragCoefficient", &spec->drag},
                          {"rollingMomentCoefficient", &spec->rolling}};
  for (const Field& f : fields) {
    const char* t = text_of(f.tag);
    if (t == nullptr) continue;
    const detail::NumberParse p = parse_double(t, f.value);
    if (p != detail::NumberParse::kOk)
      return make_error(Status::kParseError, "motor-model plugin for joint '%s' (line %d): <%s> %s: '%s'",
                        spec->joint.c_str(), line, f.tag, detail::number_parse_problem(p), t);
  }
  if (const char* t = text_of("turningDirection")) {
    spec->spin = parse_spin(trimmed(t));
    if (spec->spin == 0)
      return make_error(Status::kParseError,
                        "motor-model plugin for joint '%s' (line %d): <turningDirection> must be cw or ccw, got '%s'",
                        spec->joint.c_str(), line, t);
  }
  if (const char* t = text_of("motorNumber")) {
    double v = 0;
    if (parse_double(t, &v) != detail::NumberParse::kOk || v < 0 || v > 1e6 || v != std::floor(v))
      return make_error(Status::kParseError, "motor-model plugin for joint '%s' (line %d): bad <motorNumber> '%s'",
                        spec->joint.c_str(), line, t);
    spec->index = static_cast<int>(v);
  }
  return ok_error();
}

// Apply a <flatrate:rotor joint=".." .../> element on top of `spec` (attributes it gives
// override what a plugin block for the same joint said).
Error read_flatrate_rotor(const tinyxml2::XMLElement* e, RotorSpec* spec) {
  const int line = e->GetLineNum();
  const char* joint = e->Attribute("joint");
  if (joint == nullptr || trimmed(joint).empty())
    return make_error(Status::kParseError, "flatrate:rotor element at line %d has no joint attribute", line);
  spec->joint = trimmed(joint);
  spec->source = "flatrate:rotor";
  spec->line = line;
  struct Field {
    const char* name;
    double* value;
  };
  const Field fields[] = {{"k_n", &spec->k_n},       {"k_m", &spec->k_m},           {"n_min", &spec->n_min},
                          {"n_max", &spec->n_max},   {"tau_up", &spec->tau_up},     {"tau_down", &spec->tau_down},
                          {"rotor_drag", &spec->drag}, {"rolling_moment", &spec->rolling}};
  for (const Field& f : fields) {
    const char* t = e->Attribute(f.name);
    if (t == nullptr) continue;
    const detail::NumberParse p = parse_double(t, f.value);
    if (p != detail::NumberParse::kOk)
      return make_error(Status::kParseError, "flatrate:rotor for joint '%s' (line %d): %s %s: '%s'",
                        spec->joint.c_str(), line, f.name, detail::number_parse_problem(p), t);
  }
  if (const char* t = e->Attribute("spin")) {
    spec->spin = parse_spin(trimmed(t));
    if (spec->spin == 0)
      return make_error(Status::kParseError, "flatrate:rotor for joint '%s' (line %d): spin must be cw or ccw, got '%s'",
                        spec->joint.c_str(), line, t);
  }
  if (const char* t = e->Attribute("index")) {
    double v = 0;
    if (parse_double(t, &v) != detail::NumberParse::kOk || v < 0 || v > 1e6 || v != std::floor(v))
      return make_error(Status::kParseError, "flatrate:rotor for joint '%s' (line %d): bad index '%s'",
                        spec->joint.c_str(), line, t);
    spec->index = static_cast<int>(v);
  }
  return ok_error();
}

// Collect rotor constants from the whole document, keyed by joint name.
Error collect_rotor_specs(const tinyxml2::XMLElement* root, std::map<std::string, RotorSpec>* specs) {
  int order = 0;
  // Iterative depth-first walk over all elements (plugin blocks sit inside <gazebo>).
  std::vector<const tinyxml2::XMLElement*> stack{root};
  std::vector<const tinyxml2::XMLElement*> plugins, flatrate_rotors;
  while (!stack.empty()) {
    const tinyxml2::XMLElement* e = stack.back();
    stack.pop_back();
    if (is_motor_plugin(e)) plugins.push_back(e);
    if (std::strcmp(e->Name(), "flatrate:rotor") == 0) flatrate_rotors.push_back(e);
    // Push children in reverse so that they are visited in document order.
    std::vector<const tinyxml2::XMLElement*> children;
    for (const tinyxml2::XMLElement* c = e->FirstChildElement(); c; c = c->NextSiblingElement()) children.push_back(c);
    for (auto it = children.rbegin(); it != children.rend(); ++it) stack.push_back(*it);
  }
  for (const tinyxml2::XMLElement* p : plugins) {
    RotorSpec spec;
    Error err = read_motor_plugin(p, &spec);
    if (!err.ok()) return err;
    if (specs->count(spec.joint))
      return make_error(Status::kParseError, "joint '%s' has two motor-model plugin blocks (lines %d and %d)",
                        spec.joint.c_str(), (*specs)[spec.joint].line, spec.line);
    spec.order = order++;
    (*specs)[spec.joint] = spec;
  }
  std::map<std::string, int> seen_flatrate;
  for (const tinyxml2::XMLElement* e : flatrate_rotors) {
    const char* joint = e->Attribute("joint");
    const std::string name = trimmed(joint);
    if (!name.empty() && seen_flatrate.count(name))
      return make_error(Status::kParseError, "joint '%s' has two flatrate:rotor elements (lines %d and %d)",
                        name.c_str(), seen_flatrate[name], e->GetLineNum());
    RotorSpec spec;
    const bool existing = !name.empty() && specs->count(name) > 0;
    if (existing) spec = (*specs)[name];
    Error err = read_flatrate_rotor(e, &spec);
    if (!err.ok()) return err;
    seen_flatrate[spec.joint] = e->GetLineNum();
    if (!existing) spec.order = order++;
    (*specs)[spec.joint] = spec;
  }
  return ok_error();
}

// Every <link><inertial> of the robot, checked before urdfdom sees it: urdfdom drops or
// ignores an inertial whose numbers it cannot read ("nan", "heavy") instead of failing,
// and docs/urdf.md promises an error naming the link.
Error check_inertials(const tinyxml2::XMLElement* robot) {
  for (const tinyxml2::XMLElement* link = robot->FirstChildElement("link"); link;
       link = link->NextSiblingElement("link")) {
    const char* name = link->Attribute("name");
    const char* lname = name ? name : "(unnamed)";
    for (const tinyxml2::XMLElement* in = link->FirstChildElement("inertial"); in;
         in = in->NextSiblingElement("inertial")) {
      struct Number {
        const tinyxml2::XMLElement* element;
        const char* attribute;
      };
      std::vector<Number> numbers;
      if (const tinyxml2::XMLElement* m = in->FirstChildElement("mass")) numbers.push_back({m, "value"});
      if (const tinyxml2::XMLElement* i = in->FirstChildElement("inertia"))
        for (const char* a : {"ixx", "ixy", "ixz", "iyy", "iyz", "izz"}) numbers.push_back({i, a});
      for (const Number& n : numbers) {
        const char* text = n.element->Attribute(n.attribute);
        if (text == nullptr) continue;  // urdfdom reports missing attributes itself
        double v = 0;
        const detail::NumberParse p = parse_double(text, &v);
        if (p == detail::NumberParse::kOk) {
          if (std::strcmp(n.element->Name(), "mass") == 0 && v < 0)
            return make_error(Status::kInvalidArgument, "link '%s' (line %d): mass must be non-negative, got %g",
                              lname, n.element->GetLineNum(), v);
          continue;
        }
        return make_error(p == detail::NumberParse::kNotANumber ? Status::kParseError : Status::kInvalidArgument,
                          "link '%s' (line %d): <%s %s> %s: '%s'", lname, n.element->GetLineNum(),
                          n.element->Name(), n.attribute, detail::number_parse_problem(p), text);
      }
    }
  }
  return ok_error();
}

// The joints' graph, before urdfdom sees it: urdfdom links its tree with shared pointers both
// ways, so a joint whose child is its own parent or an ancestor makes a cycle of owners that is
// never freed (the urdf fuzzer's leak, issue 27 part 8), and it reads only the first <parent> and
// <child> of a joint, so a second one would be ignored without a word. Refused here: a joint
// without exactly one <parent> and one <child>, a link that is its own parent, a link with two
// parent joints, and a cycle.
Error check_joints(const tinyxml2::XMLElement* robot) {
  std::map<std::string, std::string> parent_of;  // child link -> parent link
  for (const tinyxml2::XMLElement* j = robot->FirstChildElement("joint"); j; j = j->NextSiblingElement("joint")) {
    const char* name = j->Attribute("name");
    const char* jname = name ? name : "(unnamed)";
    int parents = 0, children = 0;
    for (const tinyxml2::XMLElement* e = j->FirstChildElement("parent"); e; e = e->NextSiblingElement("parent"))
      ++parents;
    for (const tinyxml2::XMLElement* e = j->FirstChildElement("child"); e; e = e->NextSiblingElement("child"))
      ++children;
    if (parents != 1 || children != 1)
      return make_error(Status::kParseError, "joint '%s' (line %d) needs one <parent> and one <child>, has %d and %d",
                        jname, j->GetLineNum(), parents, children);
    const char* p = j->FirstChildElement("parent")->Attribute("link");
    const char* c = j->FirstChildElement("child")->Attribute("link");
    if (p == nullptr || c == nullptr) continue;  // urdfdom reports a missing link attribute itself
    if (std::strcmp(p, c) == 0)
      return make_error(Status::kParseError, "joint '%s' (line %d): link '%s' is its own parent", jname,
                        j->GetLineNum(), c);
    if (!parent_of.emplace(c, p).second)
      return make_error(Status::kParseError, "joint '%s' (line %d): link '%s' already has a parent joint", jname,
                        j->GetLineNum(), c);
  }
  for (const auto& edge : parent_of) {  // walk up from each link: a tree reaches its root
    std::string at = edge.second;
    for (std::size_t steps = 0; steps <= parent_of.size(); ++steps) {
      if (at == edge.first)
        return make_error(Status::kParseError, "the joints form a cycle through link '%s'", edge.first.c_str());
      const auto up = parent_of.find(at);
      if (up == parent_of.end()) break;
      at = up->second;
    }
  }
  return ok_error();
}

// A rotor found in the kinematic tree.
struct TreeRotor {
  std::string joint, link;
  Vector3d p_root;     // joint origin in the root frame [m]
  Vector3d axis_root;  // unit joint axis in the root frame
};

}  // namespace

int control_rank(const RotorGeometryD& g) {
  if (g.num_rotors <= 0) return 0;
  Eigen::MatrixXd M(4, g.num_rotors);
  for (int j = 0; j < g.num_rotors; ++j) {
    const RotorD& r = g.rotor(j);
    // Force per unit n^2 is k_n a; its moment about the CoM is p x (k_n a) plus the
    // reaction moment -spin k_m k_n a (DESIGN.md section 3, paper eq 15 row 3).
    M.block<3, 1>(0, j) = r.k_n * (r.p_B.cross(r.axis_B) - double(r.spin) * r.k_m * r.axis_B);
    M(3, j) = r.k_n * r.axis_B.z();  // thrust along z_B
  }
  for (int i = 0; i < 4; ++i) {
    const double s = M.row(i).cwiseAbs().maxCoeff();
    if (s > 0 && std::isfinite(s)) M.row(i) /= s;
  }
  if (!M.allFinite()) return 0;
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(M);
  const Eigen::VectorXd& sv = svd.singularValues();
  if (sv.size() == 0 || !(sv(0) > 0)) return 0;
  int rank = 0;
  for (int i = 0; i < sv.size(); ++i)
    if (sv(i) > 1e-9 * sv(0)) ++rank;
  return rank;
}

Error parse_urdf_vehicle(const std::string& xml, UrdfVehicle* vehicle) {
  if (vehicle == nullptr) return make_error(Status::kInvalidArgument, "parse_urdf_vehicle: output pointer is null");

  // 1. Well-formed XML (tinyxml2 gives a line number; urdfdom would only say "failed").
  tinyxml2::XMLDocument doc;
  if (doc.Parse(xml.c_str(), xml.size()) != tinyxml2::XML_SUCCESS)
    return make_error(Status::kParseError, "URDF is not well-formed XML: %s (line %d)", doc.ErrorName(),
                      doc.ErrorLineNum());
  const tinyxml2::XMLElement* robot = doc.RootElement();
  if (robot == nullptr || std::strcmp(robot->Name(), "robot") != 0)
    return make_error(Status::kParseError, "URDF root element must be <robot>, got <%s>",
                      robot ? robot->Name() : "(none)");

  {
    Error err = check_inertials(robot);
    if (!err.ok()) return err;
    if (!(err = check_joints(robot)).ok()) return err;
  }

  // 2. The URDF model (links, joints, inertials) from urdfdom.
  urdf::ModelInterfaceSharedPtr model;
  {
    ScopedCapture capture;
    try {
      model = urdf::parseURDF(xml);
    } catch (const std::exception& ex) {
      return make_error(Status::kParseError, "URDF rejected by urdfdom: %s", ex.what());
    }
    if (!model)
      return make_error(Status::kParseError, "URDF rejected by urdfdom: %s",
                        capture.first_error().empty() ? "(no reason given)" : capture.first_error().c_str());
  }
  urdf::LinkConstSharedPtr root = model->getRoot();
  if (!root) return make_error(Status::kParseError, "URDF has no root link");

  // 3. Walk the tree at zero joint positions: every link is part of the rigid assembly
  //    (fixed joints, rotor links on continuous joints, and other joints at zero).
  struct Body {
    double m;
    Vector3d c;  // CoM in the root frame
    Matrix3d I;  // inertia about its own CoM, root axes
  };
  std::vector<Body> bodies;
  std::vector<TreeRotor> tree_rotors;
  std::map<std::string, int> joint_types;  // every joint's type, for messages
  std::vector<std::pair<urdf::LinkConstSharedPtr, Isometry3d>> stack{{root, Isometry3d::Identity()}};
  while (!stack.empty()) {
    const urdf::LinkConstSharedPtr link = stack.back().first;
    const Isometry3d T_root_link = stack.back().second;
    stack.pop_back();
    if (link->inertial) {
      const urdf::Inertial& in = *link->inertial;
      if (!std::isfinite(in.mass) || in.mass < 0)
        return make_error(Status::kInvalidArgument, "link '%s': mass must be non-negative and finite, got %g",
                          link->name.c_str(), in.mass);
      Matrix3d Ic;
      Ic << in.ixx, in.ixy, in.ixz, in.ixy, in.iyy, in.iyz, in.ixz, in.iyz, in.izz;
      if (!Ic.allFinite()) return make_error(Status::kInvalidArgument, "link '%s': inertia is not finite", link->name.c_str());
      const Isometry3d T_root_inertial = T_root_link * to_isometry(in.origin);
      const Matrix3d R = T_root_inertial.linear();
      bodies.push_back({in.mass, T_root_inertial.translation(), R * Ic * R.transpose()});
    }
    for (const urdf::JointSharedPtr& joint : link->child_joints) {
      if (!joint) continue;
      joint_types[joint->name] = joint->type;
      const urdf::LinkConstSharedPtr child = model->getLink(joint->child_link_name);
      if (!child) continue;
      const Isometry3d T_root_joint = T_root_link * to_isometry(joint->parent_to_joint_origin_transform);
      if (joint->type == urdf::Joint::CONTINUOUS) {
        Vector3d a(joint->axis.x, joint->axis.y, joint->axis.z);
        if (!a.allFinite() || a.norm() < 1e-12)
          return make_error(Status::kInvalidArgument, "rotor joint '%s': axis is zero or not finite", joint->name.c_str());
        tree_rotors.push_back({joint->name, child->name, T_root_joint.translation(),
                               (T_root_joint.linear() * a.normalized()).normalized()});
      }
      stack.push_back({child, T_root_joint});  // child link frame = joint frame at zero
    }
  }

  // 4. Mass and CoM.
  double mass = 0.0;
  Vector3d mc = Vector3d::Zero();
  for (const Body& b : bodies) {
    mass += b.m;
    mc += b.m * b.c;
  }
  if (!(mass > 0.0))
    return make_error(Status::kInvalidArgument,
                      "total mass is zero: no link of robot '%s' has an <inertial> with positive mass",
                      model->getName().c_str());
  const Vector3d com = mc / mass;

  // 5. Inertia about the CoM, root axes: rotated link inertias plus parallel-axis terms.
  Matrix3d inertia = Matrix3d::Zero();
  for (const Body& b : bodies) inertia += b.I + point_inertia(b.m, b.c - com);
  inertia = 0.5 * (inertia + inertia.transpose());
  {
    Eigen::SelfAdjointEigenSolver<Matrix3d> es(inertia, Eigen::EigenvaluesOnly);
    const Vector3d ev = es.eigenvalues();
    if (!(ev.minCoeff() > 1e-12 * std::max(1.0, ev.cwiseAbs().maxCoeff())))
      return make_error(Status::kInvalidArgument,
                        "inertia of the assembly about its CoM is not positive definite (eigenvalues %g, %g, %g kg m^2)",
                        ev(0), ev(1), ev(2));
  }

  // 6. Rotor constants from the plugin blocks / flatrate:rotor elements.
  std::map<std::string, RotorSpec> specs;
  {
    Error err = collect_rotor_specs(robot, &specs);
    if (!err.ok()) return err;
  }
  if (tree_rotors.empty())
    return make_error(Status::kInvalidArgument, "robot '%s' has no rotors (no continuous joint)",
                      model->getName().c_str());
  for (const auto& kv : specs) {
    const auto it = joint_types.find(kv.first);
    if (it == joint_types.end())
      return make_error(Status::kInvalidArgument, "%s (line %d) names joint '%s', which the URDF does not have",
                        kv.second.source.c_str(), kv.second.line, kv.first.c_str());
    if (it->second != urdf::Joint::CONTINUOUS)
      return make_error(Status::kInvalidArgument, "%s (line %d) names joint '%s', which is not a continuous joint",
                        kv.second.source.c_str(), kv.second.line, kv.first.c_str());
  }

  struct Found {
    TreeRotor tree;
    RotorSpec spec;
  };
  std::vector<Found> found;
  for (const TreeRotor& tr : tree_rotors) {
    const auto it = specs.find(tr.joint);
    if (it == specs.end())
      return make_error(Status::kInvalidArgument,
                        "rotor joint '%s' has no constants: add a RotorS motor-model plugin block or a "
                        "<flatrate:rotor joint=\"%s\" .../> element (docs/urdf.md)",
                        tr.joint.c_str(), tr.joint.c_str());
    RotorSpec s = it->second;
    const char* j = tr.joint.c_str();
    if (s.spin == 0)
      return make_error(Status::kInvalidArgument, "rotor joint '%s': turning direction (cw/ccw) is missing", j);
    struct Req {
      const char* name;
      double value;
    };
    const Req required[] = {{"thrust constant k_n (motorConstant)", s.k_n},
                            {"moment constant k_m (momentConstant)", s.k_m},
                            {"maximum speed n_max (maxRotVelocity)", s.n_max}};
    for (const Req& r : required) {
      if (std::isnan(r.value)) return make_error(Status::kInvalidArgument, "rotor joint '%s': %s is missing", j, r.name);
      if (!(std::isfinite(r.value) && r.value > 0))
        return make_error(Status::kInvalidArgument, "rotor joint '%s': %s must be positive, got %g", j, r.name, r.value);
    }
    // RotorS defaults for the motor time constants (1/80 s up, 1/40 s down); n_min 0.
    if (std::isnan(s.tau_up)) s.tau_up = 1.0 / 80.0;
    if (std::isnan(s.tau_down)) s.tau_down = 1.0 / 40.0;
    if (std::isnan(s.n_min)) s.n_min = 0.0;
    if (!(std::isfinite(s.tau_up) && s.tau_up > 0 && std::isfinite(s.tau_down) && s.tau_down > 0))
      return make_error(Status::kInvalidArgument, "rotor joint '%s': motor time constants must be positive, got up %g, down %g",
                        j, s.tau_up, s.tau_down);
    if (!(std::isfinite(s.n_min) && s.n_min >= 0 && s.n_min < s.n_max))
      return make_error(Status::kInvalidArgument, "rotor joint '%s': speed range must satisfy 0 <= n_min < n_max, got [%g, %g]",
                        j, s.n_min, s.n_max);
    found.push_back({tr, s});
  }
  if (static_cast<int>(found.size()) > kMaxRotors)
    return make_error(Status::kInvalidArgument, "robot has %d rotors, at most %d are supported",
                      static_cast<int>(found.size()), kMaxRotors);

  // 7. Order: by motorNumber / index when every rotor has one, else by document order of
  //    the constants (RotorS files list motors 0..n-1 in order).
  const bool all_indexed =
      std::all_of(found.begin(), found.end(), [](const Found& f) { return f.spec.index >= 0; });
  if (all_indexed) {
    std::sort(found.begin(), found.end(), [](const Found& a, const Found& b) { return a.spec.index < b.spec.index; });
    for (std::size_t i = 1; i < found.size(); ++i)
      if (found[i].spec.index == found[i - 1].spec.index)
        return make_error(Status::kInvalidArgument, "rotor joints '%s' and '%s' share motor number %d",
                          found[i - 1].tree.joint.c_str(), found[i].tree.joint.c_str(), found[i].spec.index);
  } else {
    std::sort(found.begin(), found.end(), [](const Found& a, const Found& b) { return a.spec.order < b.spec.order; });
  }

  // 8. The geometry.
  UrdfVehicle out;
  out.name = model->getName();
  out.root_link = root->name;
  RotorGeometryD& g = out.geometry;
  g.mass = mass;
  g.inertia = inertia;
  g.p_com_root = com;
  for (const Found& f : found) {
    RotorD r;
    r.p_B = f.tree.p_root - com;
    r.axis_B = f.tree.axis_root;
    r.spin = f.spec.spin;
    r.k_n = f.spec.k_n;
    r.k_m = f.spec.k_m;
    r.n_min = f.spec.n_min;
    r.n_max = f.spec.n_max;
    r.tau_up = f.spec.tau_up;
    r.tau_down = f.spec.tau_down;
    g.add_rotor(r);
    out.rotors.push_back({f.tree.joint, f.tree.link, f.spec.drag, f.spec.rolling});
  }

  // 9. Four-axis authority: rank of [moments; thrust] (paper eq 15 generalized).
  const int rank = control_rank(g);
  if (rank < 4)
    return make_error(Status::kInfeasible,
                      "the %d rotors cannot control roll, pitch, yaw and thrust: the 4 x %d map [moments; thrust] "
                      "has rank %d",
                      g.num_rotors, g.num_rotors, rank);

  // 10. Lift: some rotor must push along +z_B (rank 4 also holds when every thrust axis
  //     points down, and then no rotor speed holds the vehicle up). A vehicle that pushes
  //     up but less than its weight loads: flatrate_vehicle_hover_speeds reports LIMITED.
  {
    double lift = 0.0;  // at n_max [N]
    for (int j = 0; j < g.num_rotors; ++j) {
      const RotorD& r = g.rotor(j);
      lift += r.k_n * r.n_max * r.n_max * std::max(0.0, r.axis_B.z());
    }
    const double weight = mass * kGravity;
    if (!(lift > 1e-6 * weight))
      return make_error(Status::kInfeasible,
                        "the rotors cannot lift the vehicle: no thrust axis points up (+z_B, body z is up); "
                        "%d of %d point down or sideways, at n_max they push %.3g N up against a weight of %.3g N",
                        g.num_rotors, g.num_rotors, lift, weight);
  }

  Error err = validate(g);
  if (!err.ok()) return err;
  *vehicle = std::move(out);
  return ok_error();
}

Error parse_urdf_geometry(const std::string& xml, RotorGeometryD* geometry) {
  if (geometry == nullptr) return make_error(Status::kInvalidArgument, "parse_urdf_geometry: output pointer is null");
  UrdfVehicle v;
  Error err = parse_urdf_vehicle(xml, &v);
  if (err.ok()) *geometry = v.geometry;
  return err;
}

Error load_urdf_vehicle(const std::string& path, UrdfVehicle* vehicle) {
  if (vehicle == nullptr) return make_error(Status::kInvalidArgument, "load_urdf_vehicle: output pointer is null");
  std::ifstream in(path, std::ios::binary);
  if (!in) return make_error(Status::kIoError, "cannot open URDF file '%s'", path.c_str());
  std::ostringstream ss;
  ss << in.rdbuf();
  if (in.bad()) return make_error(Status::kIoError, "cannot read URDF file '%s'", path.c_str());
  Error err = parse_urdf_vehicle(ss.str(), vehicle);
  if (!err.ok()) {
    // Prefix the file name; keep the detail.
    Error e;
    e.status = err.status;
    e.message.set("%s: %s", path.c_str(), err.message.c_str());
    return e;
  }
  return err;
}

Error load_urdf_geometry(const std::string& path, RotorGeometryD* geometry) {
  if (geometry == nullptr) return make_error(Status::kInvalidArgument, "load_urdf_geometry: output pointer is null");
  UrdfVehicle v;
  Error err = load_urdf_vehicle(path, &v);
  if (err.ok()) *geometry = v.geometry;
  return err;
}

}  // namespace flatrate
