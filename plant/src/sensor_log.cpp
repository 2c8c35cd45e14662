// flatrate — the sensor log of an identification flight (sensor_log.hpp).
#include "sensor_log.hpp"

#include "checked_file.hpp"

#include <cerrno>
#include <cstring>

namespace flatrate {
namespace plant {

SensorLogWriter::~SensorLogWriter() {
  if (file_ == nullptr) return;
  text_.flush(file_);
  std::fclose(file_);
}

Error SensorLogWriter::open(const std::string& path, int num_rotors, double c_rpm, double sigma_gyro,
                            double sigma_accel, const Eigen::Vector4d& k) {
  if (file_ != nullptr) close();
  file_ = std::fopen(path.c_str(), "w");
  if (file_ == nullptr)
    return make_error(Status::kIoError, "cannot write sensor log '%s': %s", path.c_str(), std::strerror(errno));
  path_ = path;
  num_rotors_ = num_rotors;
  failed_ = false;
  std::fprintf(file_, "# flatrate sensor log 1 (docs/identification.md)\n# rotors %d\n# c_rpm %.9g\n", num_rotors, c_rpm);
  std::fprintf(file_, "# sigma_gyro %.9g\n# sigma_accel %.9g\n", sigma_gyro, sigma_accel);
  std::fprintf(file_, "# truth_k %.9g %.9g %.9g %.9g\nt,wx,wy,wz,fx,fy,fz", k(0), k(1), k(2), k(3));
  for (int i = 0; i < num_rotors; ++i) std::fprintf(file_, ",n%d", i + 1);
  if (std::fprintf(file_, "\n") < 0) failed_ = true;
  return ok_error();
}

void SensorLogWriter::write(double t, const Eigen::Vector3d& w, const Eigen::Vector3d& f, const double* n) {
  if (file_ == nullptr) return;
  TextBuffer& b = text_;
  b.fixed(t, 4);  // "%.4f", then ",%.9g" each
  for (double x : {w.x(), w.y(), w.z(), f.x(), f.y(), f.z()}) {
    b.put(',');
    b.general(x, 9);
  }
  for (int i = 0; i < num_rotors_; ++i) {
    b.put(',');
    b.general(n[i], 9);
  }
  b.put('\n');
  if (!b.flush_if_full(file_)) failed_ = true;
}

Error SensorLogWriter::close() {
  if (file_ != nullptr && !text_.flush(file_)) failed_ = true;
  return close_checked_file(&file_, failed_, path_, "sensor log");
}

}  // namespace plant
}  // namespace flatrate
