// flatrate — the waypoint CSV reader (include/flatrate/waypoints.hpp).
#include "flatrate/waypoints.hpp"

#include <cstdio>
#include <fstream>
#include <iostream>
#include <iterator>
#include <sstream>
#include <string_view>

#include "parse_number.hpp"

namespace flatrate {
namespace {

// Split one comment-free, non-blank line into its fields.
std::vector<std::string_view> split_fields(std::string_view line) {
  std::vector<std::string_view> fields;
  const bool delimited = line.find_first_of(",;") != std::string_view::npos;
  if (delimited) {
    std::size_t pos = 0;
    while (true) {
      const std::size_t sep = line.find_first_of(",;", pos);
      fields.push_back(detail::trim_blanks(line.substr(pos, sep == std::string_view::npos ? std::string_view::npos
                                                                                            : sep - pos)));
      if (sep == std::string_view::npos) break;
      pos = sep + 1;
    }
  } else {
    std::size_t pos = 0;
    while (pos < line.size()) {
      while (pos < line.size() && detail::is_blank(line[pos])) ++pos;
      if (pos >= line.size()) break;
      std::size_t end = pos;
      while (end < line.size() && !detail::is_blank(line[end])) ++end;
      fields.push_back(line.substr(pos, end - pos));
      pos = end;
    }
  }
  return fields;
}

// A field for a message: at most 40 characters.
std::string shown(std::string_view field) {
  if (field.size() <= 40) return std::string(field);
  return std::string(field.substr(0, 37)) + "...";
}

}  // namespace

Error parse_waypoints_csv(const std::string& text, const std::string& source, Eigen::MatrixXd* out, int dims) {
  if (out == nullptr) return make_error(Status::kInvalidArgument, "parse_waypoints_csv: output pointer is null");
  if (dims != 0 && dims != 3 && dims != 4)
    return make_error(Status::kInvalidArgument, "parse_waypoints_csv: dims must be 0, 3 or 4, got %d", dims);
  const char* src = source.c_str();
  std::vector<double> values;  // row after row
  int width = dims;
  long long count = 0;
  const std::string_view all(text);
  std::size_t start = 0;
  long long lineno = 0;
  while (start < all.size()) {
    std::size_t nl = all.find('\n', start);
    if (nl == std::string_view::npos) nl = all.size();
    std::string_view line = all.substr(start, nl - start);
    start = nl + 1;
    ++lineno;
    const std::size_t hash = line.find('#');
    if (hash != std::string_view::npos) line = line.substr(0, hash);
    if (line.find('\0') != std::string_view::npos)
      return make_error(Status::kParseError, "%s:%lld: NUL byte in the line", src, lineno);
    if (detail::trim_blanks(line).empty()) continue;
    const std::vector<std::string_view> fields = split_fields(line);
    const int n = static_cast<int>(fields.size());
    if (width == 0) {
      if (n != 3 && n != 4)
        return make_error(Status::kParseError, "%s:%lld: expected x,y,z or x,y,z,yaw, got %d fields", src, lineno, n);
      width = n;
    } else if (n != width) {
      if (dims != 0)
        return make_error(Status::kParseError, "%s:%lld: expected %d fields (%s), got %d", src, lineno, width,
                          width == 3 ? "x,y,z" : "x,y,z,yaw", n);
      return make_error(Status::kParseError, "%s:%lld: %d fields, but the first waypoint has %d", src, lineno, n,
                        width);
    }
    static const char* const names[4] = {"x", "y", "z", "yaw"};
    for (int k = 0; k < n; ++k) {
      if (fields[static_cast<std::size_t>(k)].empty())
        return make_error(Status::kParseError, "%s:%lld: field %d (%s) is empty", src, lineno, k + 1, names[k]);
      double v = 0;
      const detail::NumberParse p = detail::parse_finite_double(fields[static_cast<std::size_t>(k)], &v);
      if (p != detail::NumberParse::kOk)
        return make_error(p == detail::NumberParse::kNotFinite ? Status::kInvalidArgument : Status::kParseError,
                          "%s:%lld: %s '%s' %s", src, lineno, names[k],
                          shown(fields[static_cast<std::size_t>(k)]).c_str(), detail::number_parse_problem(p));
      values.push_back(v);
    }
    if (++count > kMaxWaypoints)
      return make_error(Status::kInvalidArgument, "%s:%lld: more than %d waypoints", src, lineno, kMaxWaypoints);
  }
  if (count < 2)
    return make_error(Status::kInvalidArgument, "%s: need at least 2 waypoints, got %lld", src, count);
  Eigen::MatrixXd w(width, static_cast<Eigen::Index>(count));
  for (long long i = 0; i < count; ++i)
    for (int d = 0; d < width; ++d)
      w(d, static_cast<Eigen::Index>(i)) = values[static_cast<std::size_t>(i * width + d)];
  *out = std::move(w);
  return ok_error();
}

Error read_waypoints_csv(const std::string& path, Eigen::MatrixXd* out, int dims) {
  if (out == nullptr) return make_error(Status::kInvalidArgument, "read_waypoints_csv: output pointer is null");
  std::string text;
  if (path == "-") {
    text.assign(std::istreambuf_iterator<char>(std::cin), std::istreambuf_iterator<char>());
    if (std::cin.bad()) return make_error(Status::kIoError, "cannot read waypoints from standard input");
    return parse_waypoints_csv(text, "<stdin>", out, dims);
  }
  std::ifstream in(path, std::ios::binary);
  if (!in) return make_error(Status::kIoError, "cannot open waypoints file '%s'", path.c_str());
  std::ostringstream ss;
  ss << in.rdbuf();
  if (in.bad()) return make_error(Status::kIoError, "cannot read waypoints file '%s'", path.c_str());
  return parse_waypoints_csv(ss.str(), path, out, dims);
}

Error read_waypoints_csv(const std::string& path, std::vector<Eigen::Vector3d>* out) {
  if (out == nullptr) return make_error(Status::kInvalidArgument, "read_waypoints_csv: output pointer is null");
  Eigen::MatrixXd w;
  const Error e = read_waypoints_csv(path, &w, 3);
  if (!e.ok()) return e;
  std::vector<Eigen::Vector3d> v(static_cast<std::size_t>(w.cols()));
  for (Eigen::Index i = 0; i < w.cols(); ++i) v[static_cast<std::size_t>(i)] = w.col(i);
  *out = std::move(v);
  return ok_error();
}

}  // namespace flatrate
