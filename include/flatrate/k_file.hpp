// flatrate — a file of identified lumped parameters k = [k_wx, k_wy, k_wz, k_T] (eq 18), as
// flatrate-identify prints it, for flying with them (flatrate-fly --k, AutopilotOptions::
// lumped_k). Part of flatrate::urdf (the file loaders). docs/identification.md.
#pragma once

#include <Eigen/Core>
#include <string>

#include "flatrate/status.hpp"

namespace flatrate {

/// Read k = [k_wx, k_wy, k_wz, k_T] from a JSON file: flatrate-identify's output (its batch
/// k, or, when the batch has no number for an axis, the ekf / ml one) or {"k": [4 numbers]}.
/// kIoError, kParseError naming what is missing, kInvalidArgument when a k is not positive.
Error read_k_json(const std::string& path, Eigen::Vector4d* k);

/// Read the linear rotor drag d = [d_x, d_y, d_z] [1/s] (AutopilotOptions::rotor_drag) from a
/// JSON file: flatrate-identify's output (its "drag": {"d": [...]}) or {"drag": [3 numbers]}.
/// kIoError; kParseError when there is no drag or an axis has no number (not identified: the
/// drag fit names why in its "unobservable"); kInvalidArgument for a d outside [0, 100].
Error read_drag_json(const std::string& path, Eigen::Vector3d* d);

/// The drag of a command line: "d_x,d_y,d_z" [1/s], or a file for read_drag_json.
Error parse_drag(const std::string& text, Eigen::Vector3d* d);

}  // namespace flatrate
