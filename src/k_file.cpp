// flatrate — reading identified k from JSON (include/flatrate/k_file.hpp).
#include "flatrate/k_file.hpp"

#include <algorithm>
#include <fstream>
#include <sstream>
#include <string_view>
#include <vector>

#include "flatrate/control/rotor_drag.hpp"
#include "parse_number.hpp"

namespace flatrate {

namespace {

const char* const kName[4] = {"k_wx", "k_wy", "k_wz", "k_T"};


}  // namespace

namespace {

/// The array of numbers (or nulls) after "key": [ at or after `from`; false when absent.
bool find_array(const std::string& text, const std::string& key, std::size_t from, std::vector<double>* out,
                std::vector<bool>* present) {
  const std::size_t k = text.find("\"" + key + "\"", from);
  if (k == std::string::npos) return false;
  std::size_t p = text.find_first_not_of(" \t\r\n", k + key.size() + 2);
  if (p == std::string::npos || text[p] != ':') return false;
  p = text.find_first_not_of(" \t\r\n", p + 1);
  if (p == std::string::npos || text[p] != '[') return false;
  const std::size_t end = text.find(']', p);
  if (end == std::string::npos) return false;
  out->clear();
  present->clear();
  for (std::string_view f : detail::split_commas(std::string_view(text).substr(p + 1, end - p - 1))) {
    double v = 0.0;
    if (f == "null") {
      out->push_back(0.0);
      present->push_back(false);
    } else if (detail::parse_finite_double(f, &v) == detail::NumberParse::kOk) {
      out->push_back(v);
      present->push_back(true);
    } else {
      return false;
    }
  }
  return true;
}

/// The number after "key": (null -> false).
bool find_number(const std::string& text, const std::string& key, std::size_t from, double* out) {
  const std::size_t k = text.find("\"" + key + "\"", from);
  if (k == std::string::npos) return false;
  std::size_t p = text.find_first_not_of(" \t\r\n", k + key.size() + 2);
  if (p == std::string::npos || text[p] != ':') return false;
  p = text.find_first_not_of(" \t\r\n", p + 1);
  const std::size_t end = text.find_first_of(",}", p);
  if (p == std::string::npos || end == std::string::npos) return false;
  return detail::parse_finite_double(std::string_view(text).substr(p, end - p), out) == detail::NumberParse::kOk;
}

/// The whole file, or kIoError naming it ("cannot read <what> file '<path>'").
Error read_text(const std::string& path, const char* what, std::string* text) {
  std::ifstream in(path);
  if (!in) return make_error(Status::kIoError, "cannot read %s file '%s'", what, path.c_str());
  std::stringstream ss;
  ss << in.rdbuf();
  *text = ss.str();
  return ok_error();
}

}  // namespace

Error read_k_json(const std::string& path, Eigen::Vector4d* k) {
  std::string text;
  Error e = read_text(path, "k", &text);
  if (!e.ok()) return e;
  std::vector<double> v;
  std::vector<bool> have;
  Eigen::Vector4d out;
  const std::size_t batch = text.find("\"batch\"");
  if (batch != std::string::npos) {  // flatrate-identify's output
    if (!find_array(text, "k", batch, &v, &have) || v.size() != 4)
      return make_error(Status::kParseError, "%s: \"batch\" has no \"k\": [4 numbers]", path.c_str());
    const std::size_t ekf = text.find("\"ekf\"");
    for (int a = 0; a < 4; ++a) {
      if (have[static_cast<std::size_t>(a)]) {
        out(a) = v[static_cast<std::size_t>(a)];
        continue;
      }
      const std::size_t from = a < 3 ? ekf : text.find("\"ml\"");
      if (from == std::string::npos || !find_number(text, kName[a], from, &out(a)))
        return make_error(Status::kParseError, "%s: no number for %s (neither batch nor %s has one: not identified)",
                          path.c_str(), kName[a], a < 3 ? "ekf" : "ml");
    }
  } else {
    if (!find_array(text, "k", 0, &v, &have) || v.size() != 4 || std::find(have.begin(), have.end(), false) != have.end())
      return make_error(Status::kParseError, "%s: expected {\"k\": [k_wx, k_wy, k_wz, k_T]} or flatrate-identify's output",
                        path.c_str());
    out = Eigen::Vector4d(v[0], v[1], v[2], v[3]);
  }
  if (!out.allFinite() || (out.array() <= 0.0).any())
    return make_error(Status::kInvalidArgument, "%s: every k must be positive, got [%g, %g, %g, %g]", path.c_str(), out(0),
                      out(1), out(2), out(3));
  *k = out;
  return ok_error();
}

Error read_drag_json(const std::string& path, Eigen::Vector3d* d) {
  std::string text;
  Error e = read_text(path, "drag", &text);
  if (!e.ok()) return e;
  const std::size_t drag = text.find("\"drag\"");
  if (drag == std::string::npos)
    return make_error(Status::kParseError, "%s: no \"drag\" (flatrate-identify's output or {\"drag\": [3 numbers]})",
                      path.c_str());
  std::vector<double> v;
  std::vector<bool> have;
  // flatrate-identify's {"drag": {"d": [...]}} or a bare {"drag": [...]}
  const bool nested = find_array(text, "d", drag, &v, &have) || find_array(text, "drag", drag, &v, &have);
  if (!nested || v.size() != 3)
    return make_error(Status::kParseError, "%s: \"drag\" has no [d_x, d_y, d_z]", path.c_str());
  const char* const axis[3] = {"d_x", "d_y", "d_z"};
  for (int a = 0; a < 3; ++a)
    if (!have[static_cast<std::size_t>(a)])
      return make_error(Status::kParseError, "%s: no number for %s (not identified: see the drag fit's \"unobservable\")",
                        path.c_str(), axis[a]);
  const Eigen::Vector3d out(v[0], v[1], v[2]);
  e = check_rotor_drag(out, path.c_str());  // the controllers' own rule (control/rotor_drag.hpp)
  if (!e.ok()) return e;
  *d = out;
  return ok_error();
}

Error parse_drag(const std::string& text, Eigen::Vector3d* d) {
  const std::vector<std::string_view> f = detail::split_commas(text);
  if (f.size() != 3) return read_drag_json(text, d);
  Eigen::Vector3d out;
  for (int a = 0; a < 3; ++a)
    if (detail::parse_finite_double(f[static_cast<std::size_t>(a)], &out(a)) != detail::NumberParse::kOk)
      return make_error(Status::kParseError, "rotor drag: '%s' is not three numbers d_x,d_y,d_z [1/s]", text.c_str());
  Error e = check_rotor_drag(out, text.c_str());
  if (!e.ok()) return e;
  *d = out;
  return ok_error();
}

}  // namespace flatrate
