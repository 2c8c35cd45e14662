// flatrate — the LCM transport (transport.hpp): the bridge's messages (plant/lcm/*.lcm) over
// an LCM URL. Every received payload is validated (lcm_messages.hpp) before it is used; a
// rejected one is counted and dropped, the process keeps running.
#include <lcm/lcm-cpp.hpp>

#include <chrono>
#include <deque>
#include <memory>
#include <string>
#include <vector>

#include "flatrate/plant/lcm_messages.hpp"
#include "flatrate/plant/transport.hpp"
#include "wire.hpp"

namespace flatrate {
namespace plant {

namespace {

using Clock = std::chrono::steady_clock;

/// The channel names under a prefix (docs/lcm.md).
struct Channels {
  explicit Channels(const std::string& p)
      : imu(p + "FLATRATE_IMU"), pose(p + "FLATRATE_POSE"), rotor_speeds(p + "FLATRATE_ROTOR_SPEEDS"),
        rotor_command(p + "FLATRATE_ROTOR_COMMAND"), state(p + "FLATRATE_STATE"), reference(p + "FLATRATE_REFERENCE"),
        status(p + "FLATRATE_STATUS"), waypoints(p + "FLATRATE_WAYPOINTS") {}
  std::string imu, pose, rotor_speeds, rotor_command, state, reference, status, waypoints;
};

// Handlers are subscribed as plain functions (LCM::subscribeFunction), not with LCM's
// member-function subscribe: that one calls `(subs->handler->*subs->handlerMethod)(...)`, and
// GCC 12 with -fsanitize=vptr (part of -fsanitize=undefined, `make sanitize`) miscompiles a
// call through a pointer to member on a member of a pointer: it checks and reads the object at
// a wrong address, so the sanitizer build aborted in the first dispatched message (docs/lcm.md
// has the eight-line reproduction without LCM; clang, and GCC without vptr, are correct).

/// One LCM instance, shared by both ends in one process (memq:// needs that).
struct Bus {
  explicit Bus(const std::string& url) : lcm(url) {}
  lcm::LCM lcm;
};

Error open_bus(const std::string& url, std::shared_ptr<Bus>* out) {
  auto bus = std::make_shared<Bus>(url);
  if (!bus->lcm.good()) return make_error(Status::kIoError, "lcm: cannot open '%s'", url.c_str());
  *out = bus;
  return ok_error();
}

/// Handle messages for up to timeout_s, or until done() says so. Returns false on an LCM error.
template <class Done>
bool pump(lcm::LCM& lcm, double timeout_s, Done done) {
  const Clock::time_point end = Clock::now() + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(timeout_s));
  while (!done()) {
    const double left = std::chrono::duration<double>(end - Clock::now()).count();
    const int ms = left > 0.0 ? static_cast<int>(left * 1000.0 + 0.999) : 0;
    const int r = lcm.handleTimeout(ms);
    if (r < 0) return false;
    if (r == 0 && ms == 0) break;  // nothing pending and no time left
    if (r == 0 && Clock::now() >= end) break;
  }
  return true;
}

template <class Msg>
Error publish(lcm::LCM& lcm, const std::string& channel, const Msg& m, LinkCounters* c) {
  if (lcm.publish(channel, &m) != 0) return make_error(Status::kIoError, "lcm: publish on %s failed", channel.c_str());
  ++c->sent;
  return ok_error();
}

class LcmWorldLink final : public WorldLink {
 public:
  LcmWorldLink(std::shared_ptr<Bus> bus, const std::string& prefix, int num_rotors)
      : bus_(std::move(bus)), ch_(prefix), validator_(num_rotors) {
    bus_->lcm.subscribeFunction(
        ch_.rotor_command, +[](const lcm::ReceiveBuffer* rb, const std::string&, LcmWorldLink* l) { l->on_command(rb); },
        this);
    bus_->lcm.subscribeFunction(
        ch_.reference, +[](const lcm::ReceiveBuffer* rb, const std::string&, LcmWorldLink* l) { l->on_reference(rb); },
        this);
  }
  bool reference_for(std::int64_t utime, FlatReference<double>* ref) const override {
    for (const Kept& k : refs_)
      if (k.utime == utime && k.valid) {
        *ref = k.ref;
        return true;
      }
    return false;
  }
  Error send(const StepOutput& out) override {
    wire::make_frame(out, seq_++, &frame_);
    if (frame_.has_imu) last_imu_ = frame_.imu.utime;
    return publish_frame();
  }
  Error resend() override {
    ++counters_.resent;
    return publish_frame();
  }
  bool receive(double timeout_s, RotorCommand* cmd) override {
    got_ = false;
    answered_ = false;
    pump(bus_->lcm, timeout_s, [this] { return answered_; });
    if (!got_) return false;
    *cmd = newest_;
    return true;
  }
  std::int64_t last_imu_utime() const override { return last_imu_; }
  const LinkCounters& counters() const override { return counters_; }
  std::string last_rejection() const override { return validator_.message(); }

 private:
  // The IMU last: the onboard end ticks on it, with what came before (wire::Deliverer).
  Error publish_frame() {
    LinkCounters* c = &counters_;
    Error e = publish(bus_->lcm, ch_.state, frame_.state, c);
    if (e.ok() && frame_.has_pose) e = publish(bus_->lcm, ch_.pose, frame_.pose, c);
    if (e.ok() && frame_.has_speeds) e = publish(bus_->lcm, ch_.rotor_speeds, frame_.speeds, c);
    if (e.ok() && frame_.has_imu) e = publish(bus_->lcm, ch_.imu, frame_.imu, c);
    return e;
  }
  void on_reference(const lcm::ReceiveBuffer* rb) {
    flatrate::reference_t m;
    if (validator_.decode(rb->data, rb->data_size, &m) != bridge::Rejection::kAccepted) {
      ++counters_.rejected;
      return;
    }
    Kept& k = refs_[next_ref_];  // (not counted in `received`: flatrate-sim calls those commands)
    next_ref_ = (next_ref_ + 1) % refs_.size();
    k.valid = true;
    k.utime = m.utime;
    k.ref = FlatReference<double>();
    for (int i = 0; i < 3; ++i) {
      k.ref.p(i) = m.position[i];
      k.ref.v(i) = m.velocity[i];
      k.ref.a(i) = m.acceleration[i];
      k.ref.j(i) = m.jerk[i];
    }
    k.ref.yaw = m.yaw;
    k.ref.yaw_rate = m.yaw_rate;
  }
  void on_command(const lcm::ReceiveBuffer* rb) {
    flatrate::rotor_command_t m;
    if (validator_.decode(rb->data, rb->data_size, &m) != bridge::Rejection::kAccepted) {
      ++counters_.rejected;
      return;
    }
    ++counters_.received;
    newest_ = wire::to_command(m);
    got_ = true;
    if (m.answers_utime == last_imu_) answered_ = true;
  }

  std::shared_ptr<Bus> bus_;
  Channels ch_;
  bridge::MessageValidator validator_;
  wire::SensorFrame frame_;
  std::int64_t seq_ = 0, last_imu_ = -1;
  RotorCommand newest_;
  bool got_ = false, answered_ = false;
  struct Kept {
    bool valid = false;
    std::int64_t utime = -1;
    FlatReference<double> ref;
  };
  std::array<Kept, 8> refs_{};  // the newest references, by the IMU sample they answer
  std::size_t next_ref_ = 0;
  LinkCounters counters_;
};

class LcmOnboardLink final : public OnboardLink {
 public:
  LcmOnboardLink(std::shared_ptr<Bus> bus, const std::string& prefix, int num_rotors)
      : bus_(std::move(bus)), ch_(prefix), validator_(num_rotors) {
    using Rb = lcm::ReceiveBuffer;
    using Self = LcmOnboardLink;
    lcm::LCM& lcm = bus_->lcm;
    lcm.subscribeFunction(ch_.imu, +[](const Rb* rb, const std::string&, Self* l) { l->on_imu(rb); }, this);
    lcm.subscribeFunction(ch_.pose, +[](const Rb* rb, const std::string&, Self* l) { l->on_pose(rb); }, this);
    lcm.subscribeFunction(
        ch_.rotor_speeds, +[](const Rb* rb, const std::string&, Self* l) { l->on_speeds(rb); }, this);
    lcm.subscribeFunction(
        ch_.waypoints, +[](const Rb* rb, const std::string&, Self* l) { l->on_waypoints(rb); }, this);
  }

  SensorDelivery receive(AutopilotD& ap, double timeout_s) override {
    pump(bus_->lcm, timeout_s, [this] { return !imus_.empty(); });
    SensorDelivery d;
    if (imus_.empty()) return d;
    const flatrate::imu_t imu = imus_.front();
    imus_.pop_front();
    d = deliverer_.deliver(ap, imu);
    rejected(ap);  // the autopilot's own refusals (times out of order, ...) join the count
    // The status runs on the autopilot's clock (its newest accepted IMU sample), not on the
    // stamp of this message: a refused future stamp must not stop the 50 Hz statuses.
    clock_us_ = ap.imu_time().us;
    return d;
  }

  Error send(const AutopilotOutput<double>& out, const SensorDelivery& answered) override {
    wire::make_command(out, answered, seq_, &cmd_);
    have_cmd_ = true;
    Error e = publish(bus_->lcm, ch_.rotor_command, cmd_, &counters_);
    flatrate::reference_t ref;
    wire::make_reference(out, answered.utime, seq_, &ref);
    if (e.ok()) e = publish(bus_->lcm, ch_.reference, ref, &counters_);
    ++seq_;
    const std::int32_t flags = static_cast<std::int32_t>(out.autopilot_flags & 0xffffu) |
                               (rejected_since_status_ ? flatrate::autopilot_status_t::FLAG_REJECTED_MESSAGE : 0);
    const int mode = static_cast<int>(out.mode);
    last_utime_ = clock_us_;
    last_mode_ = mode;
    last_reason_ = out.reason;
    if (e.ok() && (mode != status_mode_ || flags != status_flags_ || clock_us_ - status_utime_ >= 20000 ||
                   clock_us_ < status_utime_)) {
      e = publish_status(clock_us_, mode, flags, out.reason);
      status_flags_ = flags;
    }
    return e;
  }

  Error report_sensors_lost(double silence_s) override {
    char text[160];
    std::snprintf(text, sizeof text, "no IMU sample for %.0f ms: the plant is gone or stalled", silence_s * 1e3);
    return publish_status(last_utime_, last_mode_, status_flags_ | flatrate::autopilot_status_t::FLAG_SENSORS_LOST, text);
  }

  Error report_refused(const std::string& why) override {
    ++counters_.rejected;
    note_ = why;
    note_utime_ = last_utime_;
    return publish_status(last_utime_, last_mode_,
                          (status_flags_ < 0 ? 0 : status_flags_) | flatrate::autopilot_status_t::FLAG_REJECTED_MESSAGE,
                          last_reason_);
  }

  bool take_waypoints(WaypointRequest* r) override {
    if (!have_waypoints_) return false;
    *r = wire::to_request(waypoints_);
    have_waypoints_ = false;
    return true;
  }

  std::uint64_t rejected(const AutopilotD& ap) const override {
    const AutopilotCounters& c = ap.counters();
    ap_rejected_ = c.imu_rejected + c.poses_rejected + c.rotor_speeds_rejected;
    return counters_.rejected + ap_rejected_;
  }
  const LinkCounters& counters() const override { return counters_; }
  std::string last_rejection() const override { return validator_.message(); }

 private:
  Error publish_status(std::int64_t utime, int mode, std::int32_t flags, const char* text) {
    flatrate::autopilot_status_t s;
    s.utime = utime;
    s.seq = status_seq_++;
    s.mode = static_cast<std::int8_t>(mode);
    s.flags = flags;
    const std::uint64_t r = counters_.rejected + ap_rejected_;
    s.rejected_messages = static_cast<std::int32_t>(r > 0x7fffffffu ? 0x7fffffffu : r);
    s.text = text;
    // A refusal's note (report_refused) rides along for a second of the autopilot's clock.
    if (!note_.empty() && utime >= note_utime_ && utime - note_utime_ < 1000000) s.text += "; " + note_;
    if (s.text.size() > static_cast<std::size_t>(bridge::kMaxStringBytes) - 1)
      s.text.resize(static_cast<std::size_t>(bridge::kMaxStringBytes) - 1);
    status_mode_ = mode;
    status_utime_ = utime;
    rejected_since_status_ = false;
    return publish(bus_->lcm, ch_.status, s, &counters_);
  }

  template <class Msg>
  bool accept(const lcm::ReceiveBuffer* rb, Msg* m) {
    if (validator_.decode(rb->data, rb->data_size, m) != bridge::Rejection::kAccepted) {
      ++counters_.rejected;
      rejected_since_status_ = true;
      return false;
    }
    ++counters_.received;
    return true;
  }
  void on_imu(const lcm::ReceiveBuffer* rb) {
    flatrate::imu_t m;
    if (!accept(rb, &m)) return;
    if (m.seq == last_imu_seq_ && m.utime == last_imu_utime_) {  // a lockstep resend: answer again
      if (have_cmd_ && cmd_.answers_utime == m.utime) {
        publish(bus_->lcm, ch_.rotor_command, cmd_, &counters_);
        ++counters_.resent;
      }
      return;
    }
    last_imu_seq_ = m.seq;
    last_imu_utime_ = m.utime;
    imus_.push_back(m);
  }
  void on_pose(const lcm::ReceiveBuffer* rb) {
    flatrate::pose_t m;
    if (!accept(rb, &m) || (m.seq == last_pose_seq_ && m.utime == last_pose_utime_)) return;
    last_pose_seq_ = m.seq;
    last_pose_utime_ = m.utime;
    deliverer_.add(m);
  }
  void on_speeds(const lcm::ReceiveBuffer* rb) {
    flatrate::rotor_speeds_t m;
    if (!accept(rb, &m) || (m.seq == last_speeds_seq_ && m.utime == last_speeds_utime_)) return;
    last_speeds_seq_ = m.seq;
    last_speeds_utime_ = m.utime;
    deliverer_.add(m);
  }
  void on_waypoints(const lcm::ReceiveBuffer* rb) {
    flatrate::waypoints_t m;
    if (!accept(rb, &m)) return;
    waypoints_ = m;
    have_waypoints_ = true;
  }

  std::shared_ptr<Bus> bus_;
  Channels ch_;
  bridge::MessageValidator validator_;
  std::deque<flatrate::imu_t> imus_;
  wire::Deliverer deliverer_;
  flatrate::rotor_command_t cmd_;
  bool have_cmd_ = false;
  std::int64_t seq_ = 0, status_seq_ = 0;
  std::int64_t last_imu_seq_ = -1, last_imu_utime_ = -1, last_pose_seq_ = -1, last_pose_utime_ = -1;
  std::int64_t last_speeds_seq_ = -1, last_speeds_utime_ = -1;
  std::int64_t last_utime_ = 0, status_utime_ = -1000000000;
  int last_mode_ = 0, status_mode_ = -1;
  std::int64_t clock_us_ = 0;       // the autopilot's clock at the last receive() [us]
  const char* last_reason_ = "";    // the last tick's reason (static storage)
  std::string note_;                // the last refusal (report_refused)
  std::int64_t note_utime_ = 0;
  std::int32_t status_flags_ = -1;
  bool rejected_since_status_ = false;
  mutable std::uint64_t ap_rejected_ = 0;  // the autopilot's refusals at the last receive()
  flatrate::waypoints_t waypoints_;
  bool have_waypoints_ = false;
  LinkCounters counters_;
};

class LcmTransport final : public Transport {
 public:
  LcmTransport(std::shared_ptr<Bus> bus, const std::string& prefix, int num_rotors)
      : world_(bus, prefix, num_rotors), onboard_(bus, prefix, num_rotors) {}
  WorldLink& world() override { return world_; }
  OnboardLink& onboard() override { return onboard_; }

 private:
  LcmWorldLink world_;
  LcmOnboardLink onboard_;
};

/// Open the bus and build an end (or both) on it.
template <class End, class Base>
Error make_on_bus(const std::string& url, const std::string& prefix, int num_rotors, std::unique_ptr<Base>* out) {
  if (!(num_rotors >= 1 && num_rotors <= kMaxRotors))
    return make_error(Status::kInvalidArgument, "transport: rotor count %d not in 1..%d", num_rotors, kMaxRotors);
  // LCM reads a subscribed channel name as a regular expression, and caps names at
  // LCM_MAX_CHANNEL_NAME_LENGTH (63) characters: a prefix of other characters could hear
  // channels it does not name. FLATRATE_ROTOR_COMMAND is the longest name after the prefix.
  static constexpr std::size_t kMaxPrefix = LCM_MAX_CHANNEL_NAME_LENGTH - (sizeof("FLATRATE_ROTOR_COMMAND") - 1);
  if (prefix.size() > kMaxPrefix)
    return make_error(Status::kInvalidArgument, "transport: prefix '%s' longer than %zu characters", prefix.c_str(),
                      kMaxPrefix);
  for (const char ch : prefix)
    if (!((ch >= 'A' && ch <= 'Z') || (ch >= 'a' && ch <= 'z') || (ch >= '0' && ch <= '9') || ch == '_' || ch == '-'))
      return make_error(Status::kInvalidArgument,
                        "transport: prefix '%s' has a character other than letters, digits, '_' and '-'",
                        prefix.c_str());
  std::shared_ptr<Bus> bus;
  const Error e = open_bus(url, &bus);
  if (e.ok()) *out = std::make_unique<End>(bus, prefix, num_rotors);
  return e;
}

}  // namespace

Error make_lcm_transport(const std::string& url, const std::string& prefix, int num_rotors,
                         std::unique_ptr<Transport>* out) {
  return make_on_bus<LcmTransport>(url, prefix, num_rotors, out);
}

Error make_lcm_world_link(const std::string& url, const std::string& prefix, int num_rotors,
                          std::unique_ptr<WorldLink>* out) {
  return make_on_bus<LcmWorldLink>(url, prefix, num_rotors, out);
}

Error make_lcm_onboard_link(const std::string& url, const std::string& prefix, int num_rotors,
                            std::unique_ptr<OnboardLink>* out) {
  return make_on_bus<LcmOnboardLink>(url, prefix, num_rotors, out);
}

}  // namespace plant
}  // namespace flatrate
