// The LCM bridge's two programs as separate processes (issue 10): flatrate-sim and
// flatrate-autopilot over udpm (ttl=0: this machine only), each test on its own port and
// channel prefix (the port and the process id: prefix_for). Lockstep flights equal the
// in-process flight of the same seed exactly (truth traces, hex floats); the fault table:
// stale poses, the plant killed, the autopilot killed, malformed messages on every channel.
// Every wait is bounded.
#include <gtest/gtest.h>
#include <lcm/lcm-cpp.hpp>
#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <memory>
#include <mutex>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "flatrate/plant/flight.hpp"
#include "flatrate/plant/lcm_messages.hpp"

extern char** environ;

namespace {

namespace fp = flatrate::plant;
using Clock = std::chrono::steady_clock;

const std::string kUrdf = FLATRATE_MODELS_DIR "/firefly.urdf";

// The autopilot ends this long (wall clock) after the plant's last IMU sample. Long enough that
// a plant descheduled on a loaded machine (CI, two tests per core, the sanitizers) is not
// taken for a finished one, which would fail a lockstep flight that is right.
const char* const kExitAfterSilence = "1";

std::string url(int port) { return "udpm://239.255.76.67:" + std::to_string(port) + "?ttl=0&recv_buf_size=4194304"; }

/// The channel prefix of a test: its port and this process's id. The port keeps the tests of
/// one ctest run apart; the id keeps apart two runs of the suite at once on one host (two
/// build trees, CI jobs that share the network namespace), which use the same ports.
std::string prefix_for(int port) { return "T" + std::to_string(port) + "_" + std::to_string(getpid()) + "_"; }

std::string read_file(const std::string& path) {
  std::ifstream f(path);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}

/// A child process with its stdout in a file.
struct Child {
  pid_t pid = -1;
  std::string out;
  Child(const std::vector<std::string>& args, const std::string& out_path) : out(out_path) {
    std::vector<char*> argv;
    for (const std::string& a : args) argv.push_back(const_cast<char*>(a.c_str()));
    argv.push_back(nullptr);
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_addopen(&fa, 1, out_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    EXPECT_EQ(posix_spawn(&pid, argv[0], &fa, nullptr, argv.data(), environ), 0) << args[0];
    posix_spawn_file_actions_destroy(&fa);
  }
  /// Wait up to timeout_s for the exit; its status code, or -1 (then killed).
  int wait(double timeout_s) {
    const Clock::time_point end = Clock::now() + std::chrono::milliseconds(static_cast<int>(timeout_s * 1000));
    int st = 0;
    while (Clock::now() < end) {
      const pid_t r = waitpid(pid, &st, WNOHANG);
      if (r == pid) {
        pid = -1;
        return WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    kill_now();
    return -1;
  }
  bool alive() const { return pid > 0 && waitpid(pid, nullptr, WNOHANG) == 0; }
  void kill_now() {
    if (pid > 0) {
      ::kill(pid, SIGKILL);
      waitpid(pid, nullptr, 0);
      pid = -1;
    }
  }
  ~Child() { kill_now(); }
  std::string stdout_text() const { return read_file(out); }
};

/// A number from a flat JSON line ("key": value); NaN when absent or null.
double json_number(const std::string& j, const std::string& key) {
  const std::size_t k = j.find("\"" + key + "\": ");
  if (k == std::string::npos) return std::numeric_limits<double>::quiet_NaN();
  const char* p = j.c_str() + k + key.size() + 4;
  char* end = nullptr;
  const double v = std::strtod(p, &end);
  return end == p ? std::numeric_limits<double>::quiet_NaN() : v;
}

std::vector<std::string> flight_args(const std::string& program, const std::vector<std::string>& extra) {
  std::vector<std::string> a = {program, "--urdf", kUrdf};
  a.insert(a.end(), extra.begin(), extra.end());
  return a;
}

/// Listens on a URL in a thread: status messages and pose sample times (validated).
class Listener {
 public:
  Listener(const std::string& u, const std::string& prefix) : lcm_(u), prefix_(prefix) {
    EXPECT_TRUE(lcm_.good());
    // Plain functions, not LCM's member-function subscribe (GCC 12's vptr sanitizer
    // miscompiles that one: plant/src/lcm_transport.cpp, docs/lcm.md).
    using Rb = lcm::ReceiveBuffer;
    lcm_.subscribeFunction(
        prefix + "FLATRATE_STATUS", +[](const Rb* rb, const std::string&, Listener* l) { l->on_status(rb); }, this);
    lcm_.subscribeFunction(
        prefix + "FLATRATE_POSE", +[](const Rb* rb, const std::string&, Listener* l) { l->on_pose(rb); }, this);
    thread_ = std::thread([this] {
      while (!stop_) lcm_.handleTimeout(5);
    });
  }
  ~Listener() {
    stop_ = true;
    thread_.join();
  }
  struct Status {
    flatrate::autopilot_status_t msg;
    Clock::time_point received;
  };
  std::vector<Status> statuses() {
    std::lock_guard<std::mutex> l(m_);
    return statuses_;
  }
  std::vector<std::int64_t> pose_samples() {
    std::lock_guard<std::mutex> l(m_);
    return poses_;
  }
  /// Wait up to timeout_s for a status that satisfies pred; true when one came.
  template <class Pred>
  bool wait_for(double timeout_s, Pred pred) {
    const Clock::time_point end = Clock::now() + std::chrono::milliseconds(static_cast<int>(timeout_s * 1000));
    while (Clock::now() < end) {
      for (const Status& s : statuses())
        if (pred(s)) return true;
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
    return false;
  }
  void publish_raw(const std::string& channel, const std::vector<unsigned char>& b) {
    lcm_.publish(prefix_ + channel, b.data(), static_cast<unsigned>(b.size()));
  }

 private:
  void on_status(const lcm::ReceiveBuffer* rb) {
    Status s;
    s.received = Clock::now();
    if (validator_.decode(rb->data, rb->data_size, &s.msg) != flatrate::bridge::Rejection::kAccepted) return;
    std::lock_guard<std::mutex> l(m_);
    statuses_.push_back(s);
  }
  void on_pose(const lcm::ReceiveBuffer* rb) {
    flatrate::pose_t p;
    if (validator_.decode(rb->data, rb->data_size, &p) != flatrate::bridge::Rejection::kAccepted) return;
    std::lock_guard<std::mutex> l(m_);
    poses_.push_back(p.sample_utime);
  }
  lcm::LCM lcm_;
  std::string prefix_;
  flatrate::bridge::MessageValidator validator_;
  std::mutex m_;
  std::vector<Status> statuses_;
  std::vector<std::int64_t> poses_;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

/// Where two traces part: the first differing line (1-based) and both lines, for the failure
/// message (a flight that parts says when, and in which field, from the hex floats).
std::string first_difference(const std::string& a, const std::string& b) {
  std::istringstream sa(a), sb(b);
  std::string la, lb;
  for (long line = 1;; ++line) {
    const bool ga = static_cast<bool>(std::getline(sa, la)), gb = static_cast<bool>(std::getline(sb, lb));
    if (!ga && !gb) return "no line (the ends differ)";
    if (ga != gb || la != lb)
      return "line " + std::to_string(line) + ":\n  in-process: " + (ga ? la : "(end)") + "\n  processes:  " +
             (gb ? lb : "(end)");
  }
}

std::string work(const std::string& name) { return std::string(FLATRATE_LCM_TEST_DIR) + "/" + name; }

/// Two processes in lockstep; the sim's truth trace must be the in-process flight's.
void expect_lockstep_equals_in_process(const std::string& scenario, int port, const std::vector<std::string>& opts) {
  const std::string prefix = prefix_for(port);
  std::vector<std::string> common = {"--scenario", scenario, "--seed", "7", "--url", url(port), "--prefix", prefix};
  common.insert(common.end(), opts.begin(), opts.end());
  std::vector<std::string> ap_args = common, sim_args = common;
  ap_args.insert(ap_args.end(), {"--exit-after-silence", kExitAfterSilence});
  sim_args.insert(sim_args.end(), {"--lockstep", "--truth", work(scenario + "_sim_truth.txt")});
  Child ap(flight_args(FLATRATE_AUTOPILOT, ap_args), work(scenario + "_ap.json"));
  Child sim(flight_args(FLATRATE_SIM, sim_args), work(scenario + "_sim.json"));
  ASSERT_EQ(sim.wait(60), 0) << sim.stdout_text();
  EXPECT_EQ(ap.wait(10), 0) << ap.stdout_text();

  fp::FlightConfig cfg;
  cfg.urdf_path = kUrdf;
  cfg.scenario = scenario;
  cfg.seed = 7;
  for (std::size_t i = 0; i + 1 < opts.size(); i += 2)
    if (opts[i] == "--duration") cfg.duration = std::stod(opts[i + 1]);
  cfg.truth_path = work(scenario + "_fly_truth.txt");
  fp::FlightMetrics m;
  ASSERT_TRUE(fp::fly(cfg, &m).ok());
  const std::string a = read_file(cfg.truth_path), b = read_file(work(scenario + "_sim_truth.txt"));
  EXPECT_GT(a.size(), 100000u);
  EXPECT_TRUE(a == b) << "truth traces differ: " << cfg.truth_path << " vs the sim's, at " << first_difference(a, b)
                      << "\nsim: " << sim.stdout_text() << "autopilot: " << ap.stdout_text();
  EXPECT_EQ(json_number(sim.stdout_text(), "rejected_messages"), 0.0) << sim.stdout_text();
  EXPECT_EQ(json_number(ap.stdout_text(), "rejected_messages"), 0.0) << ap.stdout_text();
  // The plant ending with the flight is not a lost plant (issue 24 part 6).
  EXPECT_EQ(json_number(ap.stdout_text(), "sensors_lost_reports"), 0.0) << ap.stdout_text();
  // flatrate-sim scores the flight from the bus (the autopilot's reference_t) as fly() does
  // (issue 24 part 6): every tick scored, the same numbers to the JSON's 6 digits.
  EXPECT_EQ(json_number(sim.stdout_text(), "unscored_ticks"), 0.0) << sim.stdout_text();
  for (const char* k : {"rms_position_error", "max_position_error", "max_z_error", "max_rotor_saturation"}) {
    const double got = json_number(sim.stdout_text(), k);
    const double want = k == std::string("rms_position_error")    ? m.rms_position_error
                        : k == std::string("max_position_error")  ? m.max_position_error
                        : k == std::string("max_z_error")         ? m.max_z_error
                                                                  : m.max_rotor_saturation;
    EXPECT_NEAR(got, want, 1e-5 * std::abs(want)) << k << "\nsim: " << sim.stdout_text();
  }
}

TEST(BridgeProcesses, LockstepHoverEqualsTheInProcessFlight) { expect_lockstep_equals_in_process("hover", 7711, {"--duration", "2"}); }

TEST(BridgeProcesses, LockstepDiagonalEqualsTheInProcessFlight) { expect_lockstep_equals_in_process("diagonal", 7712, {}); }
// The `replan` scenario's hand-overs (issue 25 part 5) happen in flatrate-autopilot as in fly().
TEST(BridgeProcesses, LockstepReplanEqualsTheInProcessFlight) {
  expect_lockstep_equals_in_process("replan", 7725, {"--duration", "2.5"});
}

// Poses stop (the dropout scenario: none from settle + 0.5 s): the autopilot reports its
// degraded mode within 50 ms (simulation clock, lockstep) of the pose age passing pose_timeout.
TEST(BridgeProcesses, StalePosesGiveTheDegradedModeWithin50ms) {
  const int port = 7713;
  const std::string prefix = prefix_for(port);
  Listener l(url(port), prefix);
  const std::vector<std::string> common = {"--scenario", "dropout", "--settle", "2", "--duration", "1.5",
                                           "--url", url(port), "--prefix", prefix};
  std::vector<std::string> ap_args = common, sim_args = common;
  ap_args.insert(ap_args.end(), {"--exit-after-silence", kExitAfterSilence});
  sim_args.push_back("--lockstep");
  Child ap(flight_args(FLATRATE_AUTOPILOT, ap_args), work("dropout_ap.json"));
  Child sim(flight_args(FLATRATE_SIM, sim_args), work("dropout_sim.json"));
  ASSERT_EQ(sim.wait(30), 0);
  ASSERT_EQ(ap.wait(10), 0);
  std::this_thread::sleep_for(std::chrono::milliseconds(50));
  const std::vector<std::int64_t> poses = l.pose_samples();
  ASSERT_GT(poses.size(), 20u);
  std::int64_t last_pose = -1;  // the last pose before the dropout starts at 2.5 s
  for (std::int64_t t : poses)
    if (t < 2500000) last_pose = std::max(last_pose, t);
  std::int64_t degraded = -1;
  for (const Listener::Status& s : l.statuses())
    if (s.msg.mode == flatrate::autopilot_status_t::MODE_DEGRADED_HOLD) {
      degraded = s.msg.utime;
      EXPECT_NE(s.msg.text.find("pose_timeout"), std::string::npos) << s.msg.text;
      break;
    }
  ASSERT_GE(degraded, 0) << "no degraded status";
  const flatrate::AutopilotOptions<double> o;
  const double stale_at = last_pose * 1e-6 + o.pose_timeout.seconds();  // the pose age passes the timeout
  EXPECT_GE(degraded * 1e-6, stale_at - 1e-9);
  EXPECT_LE(degraded * 1e-6, stale_at + 0.05);
}

// The plant process dies mid-flight: the autopilot says so (FLAG_SENSORS_LOST) within 50 ms,
// and keeps running.
TEST(BridgeProcesses, PlantKilledIsReportedWithin50ms) {
  const int port = 7714;
  const std::string prefix = prefix_for(port);
  Listener l(url(port), prefix);
  const std::vector<std::string> common = {"--scenario", "hover", "--settle", "0.5", "--duration", "20",
                                           "--url", url(port), "--prefix", prefix};
  std::vector<std::string> sim_args = common;
  sim_args.push_back("--realtime");
  Child ap(flight_args(FLATRATE_AUTOPILOT, common), work("killplant_ap.json"));
  Child sim(flight_args(FLATRATE_SIM, sim_args), work("killplant_sim.json"));
  // Flying: statuses at 50 Hz without the flag.
  ASSERT_TRUE(l.wait_for(10, [](const Listener::Status& s) { return s.msg.utime > 300000; }));
  const Clock::time_point killed = Clock::now();
  sim.kill_now();
  ASSERT_TRUE(l.wait_for(2, [](const Listener::Status& s) {
    return (s.msg.flags & flatrate::autopilot_status_t::FLAG_SENSORS_LOST) != 0;
  }));
  Clock::time_point reported = Clock::now();
  for (const Listener::Status& s : l.statuses())
    if ((s.msg.flags & flatrate::autopilot_status_t::FLAG_SENSORS_LOST) != 0) {
      reported = s.received;
      EXPECT_NE(s.msg.text.find("no IMU sample"), std::string::npos) << s.msg.text;
      break;
    }
  const double latency = std::chrono::duration<double>(reported - killed).count();
  EXPECT_LE(latency, 0.05);
  std::printf("plant killed -> reported after %.1f ms\n", latency * 1e3);
  EXPECT_TRUE(ap.alive());
}

// The autopilot process dies (real time): the plant holds its last command for the hold time,
// then idles the rotors.
TEST(BridgeProcesses, AutopilotKilledThePlantIdlesAfterTheHoldTime) {
  const int port = 7715;
  const std::string prefix = prefix_for(port);
  Listener l(url(port), prefix);
  const std::vector<std::string> common = {"--scenario", "hover", "--settle", "0.5", "--duration", "1.0",
                                           "--url", url(port), "--prefix", prefix};
  std::vector<std::string> sim_args = common;
  sim_args.insert(sim_args.end(), {"--realtime", "--hold", "0.1"});
  Child ap(flight_args(FLATRATE_AUTOPILOT, common), work("killap_ap.json"));
  Child sim(flight_args(FLATRATE_SIM, sim_args), work("killap_sim.json"));
  ASSERT_TRUE(l.wait_for(10, [](const Listener::Status& s) { return s.msg.utime > 400000; }));
  ap.kill_now();
  ASSERT_EQ(sim.wait(10), 0);
  const std::string j = sim.stdout_text();
  const double last = json_number(j, "last_command_time"), idled = json_number(j, "idled_at");
  ASSERT_TRUE(std::isfinite(idled)) << j;
  EXPECT_GT(last, 0.4) << j;
  EXPECT_GE(idled - last, 0.1 - 1e-9) << j;   // held for the hold time ...
  EXPECT_LE(idled - last, 0.1 + 0.0015) << j;  // ... then idle at the next tick
}

// Malformed, truncated, wrong-fingerprint, garbage, wrong num_rotors and NaN messages on every
// channel the two processes listen to: each rejected and counted, the flight unchanged (the
// lockstep truth equals the in-process flight), both processes finish normally.
TEST(BridgeProcesses, BadMessagesOnEveryChannelAreRejectedCountedAndChangeNothing) {
  const int port = 7716;
  const std::string prefix = prefix_for(port);
  Listener l(url(port), prefix);
  const std::vector<std::string> common = {"--scenario", "hover", "--seed", "9", "--duration", "2",
                                           "--url", url(port), "--prefix", prefix};
  std::vector<std::string> ap_args = common, sim_args = common;
  ap_args.insert(ap_args.end(), {"--exit-after-silence", kExitAfterSilence});
  sim_args.insert(sim_args.end(), {"--lockstep", "--truth", work("bad_sim_truth.txt")});
  Child ap(flight_args(FLATRATE_AUTOPILOT, ap_args), work("bad_ap.json"));
  Child sim(flight_args(FLATRATE_SIM, sim_args), work("bad_sim.json"));
  ASSERT_TRUE(l.wait_for(10, [](const Listener::Status&) { return true; }));  // both are up

  // One valid message of each type to spoil.
  flatrate::imu_t imu{};
  imu.utime = 1;
  imu.accel[2] = 9.81;
  flatrate::pose_t pose{};
  pose.utime = 1;
  pose.orientation[0] = 1;
  flatrate::rotor_speeds_t speeds{};
  speeds.utime = 1;
  speeds.num_rotors = 6;
  speeds.speed.assign(6, 400.0);
  flatrate::rotor_command_t cmd{};
  cmd.utime = 1;
  cmd.num_rotors = 6;
  cmd.speed.assign(6, 400.0);
  flatrate::waypoints_t wp{};
  wp.num = 1;
  wp.position = {{0, 0, 1}};
  wp.max_velocity = 1;
  wp.max_acceleration = 1;
  wp.cost = 4;
  auto enc = [](const auto& m) {
    std::vector<unsigned char> b(static_cast<std::size_t>(m.getEncodedSize()));
    m.encode(b.data(), 0, static_cast<int>(b.size()));
    return b;
  };
  const std::vector<unsigned char> garbage = {0xde, 0xad, 0xbe, 0xef, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13};
  int to_autopilot = 0, to_sim = 0;
  auto spoil = [&](const std::string& ch, std::vector<unsigned char> good, bool sim_side) {
    std::vector<unsigned char> truncated(good.begin(), good.end() - 3), longer = good, other = good;
    longer.push_back(0);
    other[0] ^= 0x55;  // another fingerprint
    for (const auto& b : {truncated, longer, other, garbage}) {
      l.publish_raw(ch, b);
      ++(sim_side ? to_sim : to_autopilot);
    }
  };
  spoil("FLATRATE_IMU", enc(imu), false);
  spoil("FLATRATE_POSE", enc(pose), false);
  spoil("FLATRATE_ROTOR_SPEEDS", enc(speeds), false);
  spoil("FLATRATE_WAYPOINTS", enc(wp), false);
  spoil("FLATRATE_ROTOR_COMMAND", enc(cmd), true);
  // NaN in a field, on each channel; a rotor count that is not the vehicle's.
  imu.gyro[1] = std::nan("");
  pose.position[2] = std::nan("");
  speeds.speed[3] = std::nan("");
  wp.position[0][0] = std::nan("");
  cmd.speed[5] = std::nan("");
  l.publish_raw("FLATRATE_IMU", enc(imu));
  l.publish_raw("FLATRATE_POSE", enc(pose));
  l.publish_raw("FLATRATE_ROTOR_SPEEDS", enc(speeds));
  l.publish_raw("FLATRATE_WAYPOINTS", enc(wp));
  l.publish_raw("FLATRATE_ROTOR_COMMAND", enc(cmd));
  to_autopilot += 4;
  to_sim += 1;
  speeds.speed.assign(4, 400.0);
  speeds.num_rotors = 4;
  cmd.speed.assign(4, 400.0);
  cmd.num_rotors = 4;
  l.publish_raw("FLATRATE_ROTOR_SPEEDS", enc(speeds));
  l.publish_raw("FLATRATE_ROTOR_COMMAND", enc(cmd));
  to_autopilot += 1;
  to_sim += 1;

  ASSERT_EQ(sim.wait(30), 0) << sim.stdout_text();
  ASSERT_EQ(ap.wait(10), 0) << ap.stdout_text();
  EXPECT_EQ(json_number(sim.stdout_text(), "rejected_messages"), to_sim) << sim.stdout_text();
  EXPECT_EQ(json_number(ap.stdout_text(), "rejected_messages"), to_autopilot) << ap.stdout_text();
  const std::vector<Listener::Status> st = l.statuses();
  ASSERT_FALSE(st.empty());
  EXPECT_EQ(st.back().msg.rejected_messages, to_autopilot);

  fp::FlightConfig cfg;
  cfg.urdf_path = kUrdf;
  cfg.scenario = "hover";
  cfg.seed = 9;
  cfg.duration = 2;
  cfg.truth_path = work("bad_fly_truth.txt");
  fp::FlightMetrics m;
  ASSERT_TRUE(fp::fly(cfg, &m).ok());
  const std::string a = read_file(cfg.truth_path), b = read_file(work("bad_sim_truth.txt"));
  EXPECT_TRUE(a == b) << "truth traces differ at " << first_difference(a, b);
}

// A ground station sends waypoints (FLATRATE_WAYPOINTS): the autopilot plans from where it is,
// flies them (mode tracking, then holding) and the vehicle ends at the last one.
TEST(BridgeProcesses, WaypointsFromAGroundStationAreFlown) {
  const int port = 7718;
  const std::string prefix = prefix_for(port);
  Listener l(url(port), prefix);
  const std::vector<std::string> common = {"--scenario", "hover", "--settle", "0.5", "--duration", "4",
                                           "--url", url(port), "--prefix", prefix};
  std::vector<std::string> ap_args = common, sim_args = common;
  ap_args.insert(ap_args.end(), {"--exit-after-silence", kExitAfterSilence});
  sim_args.insert(sim_args.end(), {"--lockstep", "--truth", work("waypoints_sim_truth.txt")});
  Child ap(flight_args(FLATRATE_AUTOPILOT, ap_args), work("waypoints_ap.json"));
  Child sim(flight_args(FLATRATE_SIM, sim_args), work("waypoints_sim.json"));
  ASSERT_TRUE(l.wait_for(10, [](const Listener::Status&) { return true; }));
  flatrate::waypoints_t w;
  w.utime = 0;
  w.seq = 0;
  w.num = 2;
  w.position = {{0.3, 0.0, 1.0}, {0.3, 0.3, 1.2}};
  w.max_velocity = 1.0;
  w.max_acceleration = 2.0;
  w.cost = 4;
  w.start_utime = 0;  // from the estimate now (unset, it is the stack's garbage)
  std::vector<unsigned char> b(static_cast<std::size_t>(w.getEncodedSize()));
  w.encode(b.data(), 0, static_cast<int>(b.size()));
  l.publish_raw("FLATRATE_WAYPOINTS", b);
  ASSERT_EQ(sim.wait(30), 0) << sim.stdout_text();
  ASSERT_EQ(ap.wait(10), 0) << ap.stdout_text();
  bool tracked = false;
  for (const Listener::Status& s : l.statuses()) tracked = tracked || s.msg.mode == flatrate::autopilot_status_t::MODE_TRACKING;
  EXPECT_TRUE(tracked);
  EXPECT_EQ(l.statuses().back().msg.mode, flatrate::autopilot_status_t::MODE_HOLDING) << l.statuses().back().msg.text;
  // The last row of the truth trace: t, then p_W.
  const std::string trace = read_file(work("waypoints_sim_truth.txt"));
  const std::size_t last = trace.rfind('\n', trace.size() - 2);
  std::istringstream row(trace.substr(last + 1));
  std::string t, px, py, pz;
  row >> t >> px >> py >> pz;
  EXPECT_NEAR(std::strtod(px.c_str(), nullptr), 0.3, 0.05);
  EXPECT_NEAR(std::strtod(py.c_str(), nullptr), 0.3, 0.05);
  EXPECT_NEAR(std::strtod(pz.c_str(), nullptr), 1.2, 0.05);
}


/// The last row of a truth trace: t, then p_W [m].
Eigen::Vector3d last_truth_position(const std::string& path) {
  const std::string trace = read_file(path);
  const std::size_t last = trace.rfind('\n', trace.size() - 2);
  std::istringstream row(trace.substr(last + 1));
  std::string t, px, py, pz;
  row >> t >> px >> py >> pz;
  return Eigen::Vector3d(std::strtod(px.c_str(), nullptr), std::strtod(py.c_str(), nullptr),
                         std::strtod(pz.c_str(), nullptr));
}

template <class Msg>
std::vector<unsigned char> encode(const Msg& m) {
  std::vector<unsigned char> b(static_cast<std::size_t>(m.getEncodedSize()));
  m.encode(b.data(), 0, static_cast<int>(b.size()));
  return b;
}

// Issue 27, N10: one IMU sample stamped 1e6 s ahead, then one at INT64_MAX, in the middle of a
// lockstep hover. Both pass the validator (a time >= 0) and are refused by the autopilot's
// clock (counted: rejected_messages 2), the real samples after them fly on: the flight ends
// where the in-process flight of the same seed ends (within 1 mm; the two extra ticks at the
// previous tick's time may change the last bits), and the last status is "holding" on the
// plant's clock, not waiting and not 1e6 s away. Before the fix the vehicle sank and never
// recovered.
TEST(BridgeProcesses, AFutureStampedImuSampleIsRefusedAndTheFlightGoesOn) {
  const int port = 7721;
  const std::string prefix = prefix_for(port);
  Listener l(url(port), prefix);
  const std::vector<std::string> common = {"--scenario", "hover", "--seed", "5", "--settle", "1", "--duration",
                                           "3", "--url", url(port), "--prefix", prefix};
  std::vector<std::string> ap_args = common, sim_args = common;
  ap_args.insert(ap_args.end(), {"--exit-after-silence", kExitAfterSilence});
  sim_args.insert(sim_args.end(), {"--lockstep", "--truth", work("future_sim_truth.txt")});
  Child ap(flight_args(FLATRATE_AUTOPILOT, ap_args), work("future_ap.json"));
  Child sim(flight_args(FLATRATE_SIM, sim_args), work("future_sim.json"));
  ASSERT_TRUE(l.wait_for(10, [](const Listener::Status& s) { return s.msg.utime > 500000; }));
  flatrate::imu_t imu{};
  imu.seq = 1 << 30;
  imu.accel[2] = 9.81;
  imu.utime = 1000000000000;  // 1e6 s
  l.publish_raw("FLATRATE_IMU", encode(imu));
  ASSERT_TRUE(l.wait_for(5, [](const Listener::Status& s) { return (s.msg.flags & flatrate::kApClockJump) != 0; }));
  imu.seq += 1;
  imu.utime = std::numeric_limits<std::int64_t>::max();
  l.publish_raw("FLATRATE_IMU", encode(imu));
  ASSERT_EQ(sim.wait(30), 0) << sim.stdout_text();
  ASSERT_EQ(ap.wait(10), 0) << ap.stdout_text();
  EXPECT_EQ(json_number(ap.stdout_text(), "rejected_messages"), 2.0) << ap.stdout_text();
  EXPECT_NEAR(json_number(ap.stdout_text(), "last_time"), 4.0, 0.01) << ap.stdout_text();  // settle + duration
  const std::vector<Listener::Status> st = l.statuses();
  ASSERT_FALSE(st.empty());
  EXPECT_EQ(st.back().msg.mode, flatrate::autopilot_status_t::MODE_HOLDING) << st.back().msg.text;
  EXPECT_NEAR(st.back().msg.utime * 1e-6, 4.0, 0.03);  // the statuses ran at 50 Hz to the end
  std::int64_t latest = 0;
  for (const Listener::Status& s : st) latest = std::max(latest, s.msg.utime);
  EXPECT_LE(latest, 4000000);  // the plant's clock throughout, never the refused stamps

  fp::FlightConfig cfg;
  cfg.urdf_path = kUrdf;
  cfg.scenario = "hover";
  cfg.seed = 5;
  cfg.settle_time = 1;
  cfg.duration = 3;
  cfg.truth_path = work("future_fly_truth.txt");
  fp::FlightMetrics m;
  ASSERT_TRUE(fp::fly(cfg, &m).ok());
  const Eigen::Vector3d a = last_truth_position(cfg.truth_path), b = last_truth_position(work("future_sim_truth.txt"));
  EXPECT_LT((a - b).norm(), 1e-3) << a.transpose() << " vs " << b.transpose();
}

// Replanning over LCM (issue 25 part 5): a local planner sends waypoints_t with a start time
// 2 s into the flight, while the autopilot flies the diagonal (from 0.5 s): the new plan starts
// at the reference there and is handed over then (the message arrives long before, so the test
// does not depend on wall time). No message is refused, the autopilot tracks, and the vehicle
// ends at the new goal, not the diagonal's end.
TEST(BridgeProcesses, WaypointsWithAStartTimeAreHandedOverInFlight) {
  const int port = 7724;
  const std::string prefix = prefix_for(port);
  Listener l(url(port), prefix);
  const std::vector<std::string> common = {"--scenario", "diagonal", "--settle", "0.5", "--duration", "8",
                                           "--url", url(port), "--prefix", prefix};
  std::vector<std::string> ap_args = common, sim_args = common;
  ap_args.insert(ap_args.end(), {"--exit-after-silence", kExitAfterSilence});
  sim_args.insert(sim_args.end(), {"--lockstep", "--truth", work("handover_sim_truth.txt")});
  Child ap(flight_args(FLATRATE_AUTOPILOT, ap_args), work("handover_ap.json"));
  Child sim(flight_args(FLATRATE_SIM, sim_args), work("handover_sim.json"));
  ASSERT_TRUE(l.wait_for(10, [](const Listener::Status&) { return true; }));
  flatrate::waypoints_t w;
  w.utime = 0;
  w.seq = 0;
  w.num = 1;
  w.position = {{2.0, 1.5, 1.3}};  // a turn the diagonal's limits allow from its state at 2 s
  w.max_velocity = 2.0;
  w.max_acceleration = 2.5;
  w.cost = 4;
  w.start_utime = 2000000;
  std::vector<unsigned char> b(static_cast<std::size_t>(w.getEncodedSize()));
  w.encode(b.data(), 0, static_cast<int>(b.size()));
  l.publish_raw("FLATRATE_WAYPOINTS", b);
  ASSERT_EQ(sim.wait(60), 0) << sim.stdout_text();
  ASSERT_EQ(ap.wait(10), 0) << ap.stdout_text();
  EXPECT_EQ(json_number(ap.stdout_text(), "rejected_messages"), 0.0) << ap.stdout_text();
  bool tracked_after = false;
  for (const Listener::Status& s : l.statuses())
    tracked_after = tracked_after || (s.msg.utime > 2000000 && s.msg.mode == flatrate::autopilot_status_t::MODE_TRACKING);
  EXPECT_TRUE(tracked_after);
  EXPECT_EQ(l.statuses().back().msg.mode, flatrate::autopilot_status_t::MODE_HOLDING) << l.statuses().back().msg.text;
  const std::string trace = read_file(work("handover_sim_truth.txt"));
  const std::size_t last = trace.rfind('\n', trace.size() - 2);
  std::istringstream row(trace.substr(last + 1));
  std::string t, px, py, pz;
  row >> t >> px >> py >> pz;
  EXPECT_NEAR(std::strtod(px.c_str(), nullptr), 2.0, 0.05);
  EXPECT_NEAR(std::strtod(py.c_str(), nullptr), 1.5, 0.05);
  EXPECT_NEAR(std::strtod(pz.c_str(), nullptr), 1.3, 0.05);
}

// Issue 27, N11: waypoints the autopilot cannot fly (underground, at 1e7 m and 1e300 m,
// limits of 1e-300 m/s) are rejected messages: counted in rejected_messages, each with a
// status at once carrying FLAG_REJECTED_MESSAGE and "waypoints refused: ..." in its text; the
// vehicle keeps holding the scenario's hover point: the flight is the in-process flight, bit
// for bit (nothing of the refused requests reached the autopilot).
TEST(BridgeProcesses, RefusedWaypointsAreRejectedMessagesWithTheirReasonInTheStatus) {
  const int port = 7722;
  const std::string prefix = prefix_for(port);
  Listener l(url(port), prefix);
  const std::vector<std::string> common = {"--scenario", "hover", "--seed", "9", "--settle", "0.5", "--duration",
                                           "3", "--url", url(port), "--prefix", prefix};
  std::vector<std::string> ap_args = common, sim_args = common;
  ap_args.insert(ap_args.end(), {"--exit-after-silence", kExitAfterSilence});
  sim_args.insert(sim_args.end(), {"--lockstep", "--truth", work("refused_sim_truth.txt")});
  Child ap(flight_args(FLATRATE_AUTOPILOT, ap_args), work("refused_ap.json"));
  Child sim(flight_args(FLATRATE_SIM, sim_args), work("refused_sim.json"));
  ASSERT_TRUE(l.wait_for(10, [](const Listener::Status& s) { return s.msg.utime > 300000; }));
  flatrate::waypoints_t w;
  w.utime = 0;
  w.seq = 0;
  w.num = 2;
  w.max_velocity = 1.0;
  w.max_acceleration = 2.0;
  w.cost = 4;
  w.start_utime = 0;  // from the estimate now (left unset, the stack's garbage was a hand-over time)
  struct Case {
    std::vector<std::vector<double>> p;
    double vmax;
    const char* word;  // in the status text
  };
  const std::vector<Case> cases = {{{{0.3, 0, 1}, {0.3, 0, -5}}, 1.0, "below the floor"},
                                   {{{0.3, 0, 1}, {0.3, 0, 1e7}}, 1.0, "beyond"},
                                   {{{0.3, 0, 1}, {0.3, 0, 1e300}}, 1.0, "beyond"},
                                   {{{0.3, 0, 1}, {0.3, 0.3, 1.2}}, 1e-300, "waypoints refused"}};
  int sent = 0;
  for (const Case& c : cases) {
    w.position = c.p;
    w.max_velocity = c.vmax;
    l.publish_raw("FLATRATE_WAYPOINTS", encode(w));
    ++sent;
    const std::string word = c.word;
    EXPECT_TRUE(l.wait_for(5, [&](const Listener::Status& s) {
      return s.msg.rejected_messages == sent && (s.msg.flags & flatrate::autopilot_status_t::FLAG_REJECTED_MESSAGE) &&
             s.msg.text.find("waypoints refused") != std::string::npos && s.msg.text.find(word) != std::string::npos;
    })) << "case " << sent << ": no status saying '" << word << "'";
  }
  ASSERT_EQ(sim.wait(30), 0) << sim.stdout_text();
  ASSERT_EQ(ap.wait(10), 0) << ap.stdout_text();
  EXPECT_EQ(json_number(ap.stdout_text(), "rejected_messages"), sent) << ap.stdout_text();
  const std::vector<Listener::Status> st = l.statuses();
  ASSERT_FALSE(st.empty());
  EXPECT_EQ(st.back().msg.rejected_messages, sent);
  EXPECT_EQ(st.back().msg.mode, flatrate::autopilot_status_t::MODE_HOLDING) << st.back().msg.text;
  for (const Listener::Status& s : st) EXPECT_NE(s.msg.mode, flatrate::autopilot_status_t::MODE_TRACKING);
  fp::FlightConfig cfg;
  cfg.urdf_path = kUrdf;
  cfg.scenario = "hover";
  cfg.seed = 9;
  cfg.settle_time = 0.5;
  cfg.duration = 3;
  cfg.truth_path = work("refused_fly_truth.txt");
  fp::FlightMetrics m;
  ASSERT_TRUE(fp::fly(cfg, &m).ok());
  const std::string a = read_file(cfg.truth_path), b = read_file(work("refused_sim_truth.txt"));
  EXPECT_TRUE(a == b) << "truth traces differ at " << first_difference(a, b);
}


// The IMU watchdog over the bridge (issue 27): the test is the plant, in real time. Valid IMU
// samples (and poses at the hover point) for 0.3 s, then 0.2 s of IMU samples with a NaN
// (every one rejected by the validator), then valid ones again. While they are refused the
// autopilot ticks on the wall clock and its watchdog flies the controlled descent, said in the
// status (MODE_DEGRADED_DESCENT, kApImuStale) within 100 ms of wall time; when samples come back
// it brakes to a hold.
TEST(BridgeProcesses, RefusedImuSamplesGiveTheWatchdogsDescentThenAHold) {
  const int port = 7723;
  const std::string prefix = prefix_for(port);
  Listener l(url(port), prefix);
  fp::FlightConfig cfg;
  cfg.urdf_path = kUrdf;
  cfg.scenario = "hover";
  fp::FlightGains gains;
  auto setup = std::make_unique<fp::FlightSetup>();
  ASSERT_TRUE(fp::prepare_flight(cfg, gains, setup.get()).ok());
  const Eigen::Vector3d hover = setup->scenario.hover_point;
  const std::vector<std::string> args = {"--scenario", "hover", "--settle", "0", "--duration", "30", "--url",
                                         url(port), "--prefix", prefix, "--exit-after-silence", "0.5"};
  Child ap(flight_args(FLATRATE_AUTOPILOT, args), work("watchdog_ap.json"));
  flatrate::imu_t imu{};
  imu.accel[2] = 9.81;
  flatrate::pose_t pose{};
  pose.orientation[0] = 1;
  for (int i = 0; i < 3; ++i) pose.position[i] = hover(i);
  std::int64_t k = 0;
  int nan_sent = 0;
  // one sample per millisecond of wall time, for `ms` of them
  auto send = [&](int ms, bool valid) {
    const Clock::time_point start = Clock::now();
    for (int i = 0; i < ms; ++i) {
      ++k;
      if (valid && k % 50 == 0) {
        pose.utime = pose.sample_utime = k * 1000;
        pose.seq = k;
        l.publish_raw("FLATRATE_POSE", encode(pose));
      }
      imu.utime = k * 1000;
      imu.seq = k;
      imu.gyro[0] = valid ? 0.0 : std::nan("");
      l.publish_raw("FLATRATE_IMU", encode(imu));
      if (!valid) ++nan_sent;
      std::this_thread::sleep_until(start + std::chrono::milliseconds(i + 1));
    }
  };
  // the autopilot may still be starting: valid samples until it answers, then 0.3 s more
  for (int tries = 0; tries < 100 && l.statuses().empty(); ++tries) send(100, true);
  ASSERT_FALSE(l.statuses().empty()) << "the autopilot never answered";
  send(300, true);
  const Clock::time_point refused_from = Clock::now();
  send(200, false);
  send(1000, true);
  ap.wait(5);
  std::this_thread::sleep_for(std::chrono::milliseconds(50));
  const std::vector<Listener::Status> st = l.statuses();
  bool descent = false, held_after = false;
  Clock::time_point descent_at{};
  for (const Listener::Status& s : st) {
    const bool stale = (s.msg.flags & flatrate::kApImuStale) != 0;
    if (!descent && s.received > refused_from && stale &&
        s.msg.mode == flatrate::autopilot_status_t::MODE_DEGRADED_DESCENT) {
      descent = true;
      descent_at = s.received;
      EXPECT_NE(s.msg.text.find("IMU"), std::string::npos) << s.msg.text;
    }
    if (descent && !stale && s.msg.mode == flatrate::autopilot_status_t::MODE_HOLDING) held_after = true;
  }
  ASSERT_TRUE(descent) << "no watchdog descent in the statuses";
  const double latency = std::chrono::duration<double>(descent_at - refused_from).count();
  EXPECT_LE(latency, 0.1);
  std::printf("IMU refused -> watchdog descent in the status after %.1f ms\n", latency * 1e3);
  EXPECT_TRUE(held_after) << "no hold after the samples came back; last: " << st.back().msg.text;
  EXPECT_EQ(st.back().msg.mode, flatrate::autopilot_status_t::MODE_HOLDING) << st.back().msg.text;
  EXPECT_EQ(json_number(ap.stdout_text(), "rejected_messages"), nan_sent) << ap.stdout_text();
  EXPECT_GT(json_number(ap.stdout_text(), "watchdog_ticks"), 0.0) << ap.stdout_text();
}

}  // namespace
