// flatrate — the transport's shared conversions (wire.hpp) and the direct transport
// (transport.hpp).
#include "flatrate/plant/transport.hpp"

#include <cmath>

#include "wire.hpp"

namespace flatrate {
namespace plant {

std::int64_t to_utime(double t) { return static_cast<std::int64_t>(std::llround(t * 1e6)); }
double from_utime(std::int64_t utime) { return static_cast<double>(utime) / 1e6; }

namespace wire {

namespace {
void put3(double (&dst)[3], const Eigen::Vector3d& v) {
  for (int i = 0; i < 3; ++i) dst[i] = v(i);
}
void put4(double (&dst)[4], const Eigen::Quaterniond& q) {
  dst[0] = q.w();
  dst[1] = q.x();
  dst[2] = q.y();
  dst[3] = q.z();
}
Eigen::Vector3d get3(const double (&s)[3]) { return Eigen::Vector3d(s[0], s[1], s[2]); }
Eigen::Quaterniond get4(const double (&s)[4]) { return Eigen::Quaterniond(s[0], s[1], s[2], s[3]); }
}  // namespace

void make_frame(const StepOutput& out, std::int64_t seq, SensorFrame* f) {
  f->has_imu = out.has_imu;
  if (out.has_imu) {
    f->imu.utime = to_utime(out.imu.t);
    f->imu.seq = seq;
    put3(f->imu.gyro, out.imu.w_B);
    put3(f->imu.accel, out.imu.f_B);
  }
  f->has_pose = out.has_pose;
  if (out.has_pose) {
    f->pose.utime = to_utime(out.pose.t_delivered);
    f->pose.seq = seq;
    f->pose.sample_utime = to_utime(out.pose.t_sample);
    put3(f->pose.position, out.pose.p_W);
    put4(f->pose.orientation, out.pose.q_WB);
  }
  f->has_speeds = out.has_rotor_speeds;
  if (out.has_rotor_speeds) {
    const int n = out.rotor_speeds.num_rotors;
    f->speeds.utime = to_utime(out.rotor_speeds.t);
    f->speeds.seq = seq;
    f->speeds.num_rotors = static_cast<std::int8_t>(n);
    f->speeds.speed.assign(out.rotor_speeds.speeds.begin(), out.rotor_speeds.speeds.begin() + n);
  }
  const GroundTruth& g = out.truth;
  f->state.utime = to_utime(g.t);
  f->state.seq = seq;
  put3(f->state.position, g.p_W);
  put3(f->state.velocity, g.v_W);
  put4(f->state.orientation, g.q_WB);
  put3(f->state.angular_velocity, g.w_B);
  put3(f->state.acceleration, g.a_W);
  put3(f->state.wind, g.wind_W);
}

void make_command(const AutopilotOutput<double>& out, const SensorDelivery& answered, std::int64_t seq,
                  flatrate::rotor_command_t* m) {
  m->utime = answered.utime;
  m->seq = seq;
  m->answers_utime = answered.utime;
  m->num_rotors = static_cast<std::int8_t>(out.n.size());
  m->speed.assign(out.n.data(), out.n.data() + out.n.size());
}

void make_reference(const AutopilotOutput<double>& out, std::int64_t utime, std::int64_t seq,
                    flatrate::reference_t* m) {
  const FlatReference<double>& r = out.reference;
  m->utime = utime;
  m->seq = seq;
  put3(m->position, r.p);
  put3(m->velocity, r.v);
  put3(m->acceleration, r.a);
  put3(m->jerk, r.j);
  m->yaw = r.yaw;
  m->yaw_rate = r.yaw_rate;
}

RotorCommand to_command(const flatrate::rotor_command_t& m) {
  RotorCommand c;
  c.utime = m.utime;
  c.answers_utime = m.answers_utime;
  c.num_rotors = m.num_rotors;
  for (int i = 0; i < c.num_rotors && i < kMaxRotors; ++i) c.n[static_cast<std::size_t>(i)] = m.speed[static_cast<std::size_t>(i)];
  return c;
}

WaypointRequest to_request(const flatrate::waypoints_t& m) {
  WaypointRequest r;
  for (const std::vector<double>& p : m.position) r.waypoints.emplace_back(p[0], p[1], p[2]);
  r.max_velocity = m.max_velocity;
  r.max_acceleration = m.max_acceleration;
  r.cost = static_cast<trajectory::Cost>(m.cost);
  r.start_utime = m.start_utime;
  return r;
}

SensorDelivery Deliverer::deliver(AutopilotD& ap, const flatrate::imu_t& imu) {
  SensorDelivery d;
  d.imu = true;
  d.utime = imu.utime;
  d.t = from_utime(imu.utime);
  ap.on_imu(d.t, get3(imu.gyro), get3(imu.accel));
  for (const flatrate::pose_t& p : poses_)
    if (ap.on_pose(from_utime(p.sample_utime), get3(p.position), get4(p.orientation)) == Status::kOk)
      d.pose_used = true;
  for (const flatrate::rotor_speeds_t& s : speeds_)
    ap.on_rotor_speeds(from_utime(s.utime), s.speed.data(), static_cast<int>(s.speed.size()));
  poses_.clear();
  speeds_.clear();
  return d;
}

}  // namespace wire

namespace {

/// Both ends in one object: the messages are handed over as values (no encoding).
class DirectTransport final : public Transport, public WorldLink, public OnboardLink {
 public:
  WorldLink& world() override { return *this; }
  OnboardLink& onboard() override { return *this; }

  // --- world end ---
  Error send(const StepOutput& out) override {
    wire::make_frame(out, seq_++, &frame_);
    fresh_ = true;
    if (frame_.has_imu) last_imu_ = frame_.imu.utime;
    ++counters_.sent;
    return ok_error();
  }
  Error resend() override { return ok_error(); }
  bool receive(double, RotorCommand* cmd) override {
    if (!has_cmd_) return false;
    *cmd = wire::to_command(cmd_);
    has_cmd_ = false;
    ++counters_.received;
    return true;
  }
  std::int64_t last_imu_utime() const override { return last_imu_; }

  // --- onboard end ---
  SensorDelivery receive(AutopilotD& ap, double) override {
    SensorDelivery d;
    if (!fresh_) return d;
    fresh_ = false;
    if (frame_.has_pose) deliverer_.add(frame_.pose);
    if (frame_.has_speeds) deliverer_.add(frame_.speeds);
    if (frame_.has_imu) d = deliverer_.deliver(ap, frame_.imu);
    return d;
  }
  Error send(const AutopilotOutput<double>& out, const SensorDelivery& answered) override {
    wire::make_command(out, answered, cmd_seq_++, &cmd_);
    has_cmd_ = true;
    return ok_error();
  }
  Error report_sensors_lost(double) override { return ok_error(); }
  bool take_waypoints(WaypointRequest*) override { return false; }
  Error report_refused(const std::string&) override {
    ++counters_.rejected;
    return ok_error();
  }
  std::uint64_t rejected(const AutopilotD& ap) const override {
    const AutopilotCounters& c = ap.counters();
    return counters_.rejected + c.imu_rejected + c.poses_rejected + c.rotor_speeds_rejected;
  }

  const LinkCounters& counters() const override { return counters_; }
  std::string last_rejection() const override { return std::string(); }

 private:
  wire::SensorFrame frame_;
  bool fresh_ = false;
  std::int64_t seq_ = 0, cmd_seq_ = 0, last_imu_ = -1;
  flatrate::rotor_command_t cmd_;
  bool has_cmd_ = false;
  wire::Deliverer deliverer_;
  LinkCounters counters_;
};

}  // namespace

Error make_direct_transport(int num_rotors, std::unique_ptr<Transport>* out) {
  if (!(num_rotors >= 1 && num_rotors <= kMaxRotors))
    return make_error(Status::kInvalidArgument, "transport: rotor count %d not in 1..%d", num_rotors, kMaxRotors);
  *out = std::make_unique<DirectTransport>();
  return ok_error();
}

Error make_transport(const std::string& kind, const std::string& url, const std::string& prefix, int num_rotors,
                     std::unique_ptr<Transport>* out) {
  if (kind == "direct") return make_direct_transport(num_rotors, out);
  if (kind == "lcm") return make_lcm_transport(url, prefix, num_rotors, out);
  return make_error(Status::kInvalidArgument, "unknown transport '%s' (direct, lcm)", kind.c_str());
}

}  // namespace plant
}  // namespace flatrate
