// flatrate — internal to the flight runner: the sensor log of an identification flight (issue
// 11 part 3; format in docs/identification.md, read by flatrate::read_sensor_log). One row per
// IMU sample: the bias-corrected gyro and specific force (the autopilot's EKF biases removed,
// as the paper's Sec. III-D assumes) and the quantized rotor speed readings of eq (19).
#pragma once

#include <Eigen/Core>
#include <cstdio>
#include <string>

#include "flatrate/status.hpp"
#include "text_buffer.hpp"

namespace flatrate {
namespace plant {

class SensorLogWriter {
 public:
  SensorLogWriter() = default;
  SensorLogWriter(const SensorLogWriter&) = delete;
  SensorLogWriter& operator=(const SensorLogWriter&) = delete;
  ~SensorLogWriter();

  /// Create the file; the header records the rotor count, eq (19)'s c_rpm, the sensors' noise
  /// per sample and the plant's true k (eq 18).
  Error open(const std::string& path, int num_rotors, double c_rpm, double sigma_gyro, double sigma_accel,
             const Eigen::Vector4d& truth_k);
  bool is_open() const { return file_ != nullptr; }
  /// One row: time [s], w_B [rad/s], f_B [m/s^2] (both bias-corrected), rotor speed readings [rad/s].
  void write(double t, const Eigen::Vector3d& w_B, const Eigen::Vector3d& f_B, const double* n);
  /// Flush and close; kIoError when any write failed.
  Error close();

 private:
  std::FILE* file_ = nullptr;
  std::string path_;
  int num_rotors_ = 0;
  bool failed_ = false;
  TextBuffer text_;  // rows not yet written (a block at a time)
};

}  // namespace plant
}  // namespace flatrate
