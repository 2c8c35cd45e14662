// flatrate — the waypoint CSV reader shared by flatrate-plan and flatrate-fly (compiled
// in flatrate::urdf, the library of the file loaders; this header needs only Eigen).
//
// Format: one waypoint per line, "x,y,z" or "x,y,z,yaw" [m, rad];
// fields separated by commas (or semicolons), blanks around fields ignored; a line with
// no comma or semicolon may separate its fields by blanks ("x y z"). '#' starts a comment
// that runs to the end of the line. Blank lines are skipped; CRLF line ends are accepted.
// Lines may be of any length. Numbers are read in the C locale whatever the process
// locale is, and must be finite.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "flatrate/status.hpp"

namespace flatrate {

/// Largest number of waypoints the reader accepts (the C ABI's planner limit).
constexpr int kMaxWaypoints = 1000000;

/// Parse waypoint CSV text. `source` names the text in messages ("path:line: ...").
/// `dims` is 3 (x, y, z), 4 (x, y, z, yaw), or 0 to accept either (every line must then
/// have the same count). On success *out is dims x n, one column per waypoint, n >= 2.
/// Errors (*out unchanged): kParseError (a field that is not a number, an empty field, a
/// wrong field count, a NUL byte), kInvalidArgument (a NaN or infinite value, fewer than
/// two waypoints, more than kMaxWaypoints, dims not 0, 3 or 4). The message gives
/// "source:line".
Error parse_waypoints_csv(const std::string& text, const std::string& source, Eigen::MatrixXd* out, int dims = 0);

/// Read waypoint CSV from a file (path "-": standard input). kIoError when it cannot be
/// opened or read; otherwise as parse_waypoints_csv with the path as source.
Error read_waypoints_csv(const std::string& path, Eigen::MatrixXd* out, int dims = 0);

/// The same for x, y, z waypoints only (a line with a yaw field is an error).
Error read_waypoints_csv(const std::string& path, std::vector<Eigen::Vector3d>* out);

}  // namespace flatrate
