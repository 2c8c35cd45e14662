// flatrate — the CSV flight log (flight_log.hpp).
#include "flight_log.hpp"

#include "checked_file.hpp"

#include <cerrno>
#include <cstring>

namespace flatrate {
namespace plant {

FlightLog::~FlightLog() {
  if (file_ == nullptr) return;
  text_.flush(file_);
  std::fclose(file_);
}

Error FlightLog::open(const std::string& path, int num_rotors) {
  if (file_ != nullptr) close();
  file_ = std::fopen(path.c_str(), "w");
  if (file_ == nullptr)
    return make_error(Status::kIoError, "cannot write log '%s': %s", path.c_str(), std::strerror(errno));
  path_ = path;
  num_rotors_ = num_rotors;
  failed_ = false;
  std::fprintf(file_,
               "t,measured,pose_used,"
               "px,py,pz,vx,vy,vz,qw,qx,qy,qz,wx,wy,wz,ax,ay,az,"
               "px_est,py_est,pz_est,vx_est,vy_est,vz_est,qw_est,qx_est,qy_est,qz_est,"
               "wx_est,wy_est,wz_est,ax_est,ay_est,az_est,"
               "px_ref,py_ref,pz_ref,vx_ref,vy_ref,vz_ref,ax_ref,ay_ref,az_ref,jx_ref,jy_ref,jz_ref,yaw_ref,"
               "wx_cmd,wy_cmd,wz_cmd,thrust_cmd,u_wdx,u_wdy,u_wdz,u_T,"
               "wind_x,wind_y,wind_z,saturated,mode");
  for (int i = 0; i < num_rotors; ++i) std::fprintf(file_, ",n_cmd%d", i + 1);
  for (int i = 0; i < num_rotors; ++i) std::fprintf(file_, ",n%d", i + 1);
  if (std::fprintf(file_, "\n") < 0) failed_ = true;
  return ok_error();
}

void FlightLog::write(const GroundTruth& tr, bool measured, bool pose_used, const AutopilotOutput<double>& out) {
  if (file_ == nullptr) return;
  TextBuffer& b = text_;
  const Eigen::Quaterniond q = tr.q_WB.normalized();
  auto g = [&b](double x) {  // ",%.6g"
    b.put(',');
    b.general(x, 6);
  };
  auto v3 = [&g](const Eigen::Vector3d& v) { g(v.x()), g(v.y()), g(v.z()); };
  auto q4 = [&g](const Eigen::Quaterniond& qq) { g(qq.w()), g(qq.x()), g(qq.y()), g(qq.z()); };
  const VehicleState<double>& est = out.state;
  const FlatReference<double>& ref = out.reference;
  b.fixed(tr.t, 4);  // "%.4f,%d,%d"
  b.put(',');
  b.integer(measured ? 1 : 0);
  b.put(',');
  b.integer(pose_used ? 1 : 0);
  v3(tr.p_W), v3(tr.v_W), q4(q), v3(tr.w_B), v3(tr.a_W);
  v3(est.p_W), v3(est.v_W), q4(est.q_WB), v3(est.w_B), v3(est.a_W);
  v3(ref.p), v3(ref.v), v3(ref.a), v3(ref.j);
  g(ref.yaw);
  v3(out.rate_thrust.w_B);
  g(out.rate_thrust.thrust), g(out.u_i(0)), g(out.u_i(1)), g(out.u_i(2)), g(out.u_i(3));
  v3(tr.wind_W);
  b.put(',');  // ",%u,%d"
  b.integer(out.saturated);
  b.put(',');
  b.integer(static_cast<int>(out.mode));
  for (int i = 0; i < num_rotors_; ++i) {  // ",%.5g"
    b.put(',');
    b.general(out.n(i), 5);
  }
  for (int i = 0; i < num_rotors_; ++i) {
    b.put(',');
    b.general(tr.rotor_speeds[static_cast<std::size_t>(i)], 5);
  }
  b.put('\n');
  if (!b.flush_if_full(file_)) failed_ = true;
}

Error FlightLog::close() {
  if (file_ != nullptr && !text_.flush(file_)) failed_ = true;
  return close_checked_file(&file_, failed_, path_, "log");
}

}  // namespace plant
}  // namespace flatrate
