// flatrate — the flight scorer (plant/include/flatrate/plant/flight_metrics.hpp).
#include "flatrate/plant/flight_metrics.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace flatrate {
namespace plant {

namespace {

using Eigen::Matrix3d;
using Eigen::Vector3d;

/// The attitude a flat reference implies: z_B along a + g e_z, x_B towards the yaw
/// (Mellinger & Kumar 2011, eq 4-6 there).
Matrix3d reference_attitude(const Vector3d& a_ref, double yaw, double g) {
  Vector3d z = a_ref + Vector3d(0, 0, g);
  const double nz = z.norm();
  z = nz > 1e-6 ? Vector3d(z / nz) : Vector3d::UnitZ();
  const Vector3d x_c(std::cos(yaw), std::sin(yaw), 0.0);
  Vector3d y = z.cross(x_c);
  const double ny = y.norm();
  y = ny > 1e-6 ? Vector3d(y / ny) : Vector3d::UnitY();
  Matrix3d R;
  R.col(0) = y.cross(z);
  R.col(1) = y;
  R.col(2) = z;
  return R;
}

double rotation_angle(const Matrix3d& R) {
  const double c = std::max(-1.0, std::min(1.0, 0.5 * (R.trace() - 1.0)));
  return std::acos(c);
}

bool finite3(const Vector3d& v) { return std::isfinite(v.x()) && std::isfinite(v.y()) && std::isfinite(v.z()); }

}  // namespace

FlightScorer::FlightScorer(const RotorGeometryD& geometry, const Settings& settings)
    : geometry_(geometry), s_(settings) {
  m_.has_event = settings.has_event;
  m_.event_time = settings.event_time - settings.measured_from;
}

bool FlightScorer::add(const GroundTruth& tr, const VehicleState<double>& est, const FlatReference<double>& ref,
                       const double* n_cmd, int nr) {
  const double t = tr.t;
  const Vector3d e_p = tr.p_W - ref.p;
  const double en = e_p.norm();
  bool n_finite = true;
  for (int i = 0; i < nr; ++i) n_finite = n_finite && std::isfinite(n_cmd[i]);
  const bool finite = finite3(tr.p_W) && finite3(tr.v_W) && finite3(est.p_W) && finite3(est.v_W) && n_finite;
  if (!finite) {
    m_.crashed = true;
    m_.crash_reason = "non-finite value";
  } else if (en > 1.0) {
    m_.crashed = true;
    m_.crash_reason = "position error above 1 m";
  } else if (tr.p_W.z() < 0.15 + s_.ground_z) {
    m_.crashed = true;
    m_.crash_reason = "ground hit";
  }
  if (measured(t) && finite) {
    ++count_;
    sum_e2_ += en * en;
    sum_e2_xyz_ += e_p.cwiseAbs2();
    m_.max_position_error = std::max(m_.max_position_error, en);
    m_.max_z_error = std::max(m_.max_z_error, std::abs(e_p.z()));
    const Matrix3d R = tr.q_WB.normalized().toRotationMatrix();
    // With the heading free (yaw given up) the reference heading is the vehicle's own.
    const double yaw_ref = ref.follow_heading ? std::atan2(R(1, 0), R(0, 0)) : ref.yaw;
    const Matrix3d Rd = reference_attitude(ref.a, yaw_ref, s_.gravity);
    const double ea = rotation_angle(Rd.transpose() * R);
    sum_a2_ += ea * ea;
    const double eh = std::remainder(std::atan2(R(1, 0), R(0, 0)) - yaw_ref, 2.0 * M_PI);
    sum_h2_ += eh * eh;
    e_z_.push_back(e_p.z());
    sum_est2_ += (est.p_W - tr.p_W).squaredNorm();
    for (int i = 0; i < nr; ++i)
      if (!(i == s_.stopped_rotor && t >= s_.event_time))
        m_.max_rotor_saturation = std::max(m_.max_rotor_saturation, n_cmd[i] / geometry_.rotor(i).n_max);
    m_.max_speed = std::max(m_.max_speed, ref.v.norm());
    m_.max_tilt = std::max(m_.max_tilt, std::acos(std::max(-1.0, std::min(1.0, R(2, 2)))));
    if (m_.has_event && t >= s_.event_time) {
      m_.altitude_loss = std::max(m_.altitude_loss, ref.p.z() - tr.p_W.z());
      m_.lateral_deviation = std::max(m_.lateral_deviation, e_p.head<2>().norm());
      if (en >= 0.1) last_outside_ = t;
    }
  }
  return m_.crashed;
}

FlightMetrics FlightScorer::finish(double t_end) const {
  FlightMetrics m = m_;
  const double nc = static_cast<double>(std::max(count_, 1L));
  m.rms_position_error = std::sqrt(sum_e2_ / nc);
  for (int a = 0; a < 3; ++a) m.rms_position_error_xyz[static_cast<std::size_t>(a)] = std::sqrt(sum_e2_xyz_(a) / nc);
  m.rms_attitude_error = std::sqrt(sum_a2_ / nc);
  m.rms_heading_error = std::sqrt(sum_h2_ / nc);
  const std::size_t tail = std::min(e_z_.size(), static_cast<std::size_t>(std::llround(10.0 / s_.dt)));
  double sum_z = 0;
  for (std::size_t i = e_z_.size() - tail; i < e_z_.size(); ++i) sum_z += e_z_[i];
  m.mean_z_error_last_10s = tail > 0 ? sum_z / static_cast<double>(tail) : 0.0;
  m.rms_estimation_error = std::sqrt(sum_est2_ / nc);
  m.duration = static_cast<double>(count_) * s_.dt;
  if (count_ == 0) {
    // Nothing measured (a crash before the measured part): no error is known, and a 0 would
    // read as a perfect flight (issue 24). NaN here, null in the JSON.
    const double nan = std::numeric_limits<double>::quiet_NaN();
    m.rms_position_error = m.max_position_error = m.max_z_error = m.rms_attitude_error = nan;
    m.rms_heading_error = m.mean_z_error_last_10s = m.rms_estimation_error = nan;
    for (double& x : m.rms_position_error_xyz) x = nan;
  }
  if (m.has_event) {
    if (m.crashed)
      m.recovery_time = -1.0;
    else
      m.recovery_time =
          last_outside_ < 0.0 ? 0.0 : (last_outside_ >= t_end - 2.0 * s_.dt ? -1.0 : last_outside_ - s_.event_time);
  }
  return m;
}

}  // namespace plant
}  // namespace flatrate
