// flatrate-sim: the Simbody plant with its sensors and the scenario's faults as a process of
// its own, speaking the LCM bridge's messages (docs/lcm.md, issue 10). It publishes the
// sensors at their rates and the truth, and flies the rotor commands it receives.
//
//   flatrate-sim --urdf FILE --scenario NAME [--seed S] [--noise paper|none] [--wind SPEED]
//                [--duration S] [--settle S] [--waypoints FILE] [--url URL] [--prefix P]
//                [--lockstep | --realtime] [--hold S] [--wait S] [--resend S] [--truth FILE]
//                [--model-error SPEC] [--integrator NAME] [--accuracy A]
//   (--help lists every option with its meaning, range and default: examples/cli.hpp)
//
// --lockstep (default): each tick advances only when the command answering its IMU sample
//   has arrived; the tick's messages are sent again every --resend (0.1 s) until it comes,
//   and after --wait (5 s) without it the run fails (exit 3). Deterministic: the flight is
//   that of flatrate-fly with the same options, bit for bit.
// --realtime: the wall clock paces the ticks. The newest command is flown; when none has come
//   for --hold (0.1 s), the rotors idle (n_min) until commands come again.
// --truth FILE writes the exact truth trace (truth_trace.hpp). At the end one JSON line on
// stdout: ticks, times, messages, rejections, (real time) when the rotors idled, and the
// command latency (the wall time from publishing a tick's messages, the IMU sample last, to
// receiving the command that answers it: median and 99th percentile over the ticks answered
// within their tick; bench/README.md), and the flight's metrics (`metrics`: flatrate-fly's keys,
// scored against the reference the autopilot publishes; docs/lcm.md).
// Errors: exit 2 with one line on stderr.
#include <algorithm>
#include <cmath>
#include <chrono>
#include <cstdio>
#include <vector>
#include <memory>
#include <string>
#include <thread>

#include "flight_options.hpp"
#include "flatrate/plant/flight.hpp"
#include "flatrate/plant/transport.hpp"
#include "flatrate/plant/truth_trace.hpp"

namespace {

namespace fp = flatrate::plant;
using Clock = std::chrono::steady_clock;

double since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

}  // namespace

int main(int argc, char** argv) {
  fp::FlightConfig flight;
  fp::FlightGains gains;
  std::string url = fp::kDefaultLcmUrl, prefix;
  bool realtime = false;
  double hold = 0.1, wait = 5.0, resend = 0.1;
  std::string truth_path;
  cli::Parser p("flatrate-sim",
                "The Simbody plant with its sensors and the scenario's faults as a process of its own, speaking the "
                "LCM bridge's messages (docs/lcm.md). At the end: the link's counters and latencies and the flight's metrics, one JSON line. "
                "Errors: exit 2 (3: lockstep timed out), one line on stderr.");
  flight_options::add(&p, &flight, &gains, flight_options::kPlant);
  flight_options::add_lcm(&p, &url, &prefix, fp::kDefaultLcmUrl);
  p.flag("--lockstep", "each tick waits for the command answering it: deterministic (the default)",
         [&] { realtime = false; });
  p.flag("--realtime", "the wall clock paces the ticks", [&] { realtime = true; });
  p.real("--hold", "S", "realtime: idle the rotors after this long without a command", "0.1", "s", 0.0, 3600.0, &hold,
         true);
  p.real("--wait", "S", "lockstep: fail after this long without the command", "5", "s", 0.0, 3600.0, &wait, true);
  p.real("--resend", "S", "lockstep: send the tick's messages again this often", "0.1", "s", 0.0, 3600.0, &resend,
         true);
  p.text("--truth", "FILE", "write the exact truth trace", "none", &truth_path);
  if (const int rc = p.parse(argc, argv); rc >= 0) return rc;
  if (const std::string err = flight_options::check(flight); !err.empty()) return p.fail(err);
  auto fail = [&p](const std::string& msg, int rc = 2) {
    p.fail(msg);
    return rc;
  };

  // The world fly() would build for the same options.
  auto setup = std::make_unique<fp::FlightSetup>();
  flatrate::Error e = fp::prepare_flight(flight, gains, setup.get());
  std::unique_ptr<fp::World> world;
  if (e.ok()) e = fp::make_world(*setup, &world);
  std::unique_ptr<fp::WorldLink> link;
  const int nr = setup->geometry.num_rotors;
  if (e.ok()) e = fp::make_lcm_world_link(url, prefix, nr, &link);
  fp::TruthTrace trace;
  if (e.ok() && !truth_path.empty()) e = trace.open(truth_path);
  if (!e.ok()) return fail(e.message.c_str());
  // The flight's metrics, scored as fly() scores them (issue 24 part 6), against the reference
  // the autopilot publishes for each tick (reference_t). Tick k is scored at tick k + 1, when its
  // reference has surely arrived (published right after the command that answers tick k).
  fp::FlightScorer scorer(setup->geometry, fp::scorer_settings(*setup, *world));
  fp::GroundTruth pending_truth;
  std::int64_t pending_utime = -1;
  double pending_n[flatrate::kMaxRotors] = {};
  long scored = 0, unscored = 0;
  auto score_pending = [&] {
    if (pending_utime < 0) return;
    flatrate::FlatReference<double> ref;
    if (link->reference_for(pending_utime, &ref)) {
      flatrate::VehicleState<double> truth_as_estimate;  // the estimate is not on the bus
      truth_as_estimate.p_W = pending_truth.p_W;
      truth_as_estimate.v_W = pending_truth.v_W;
      scorer.add(pending_truth, truth_as_estimate, ref, pending_n, nr);
      ++scored;
    } else {
      ++unscored;
    }
    pending_utime = -1;
  };

  double n[flatrate::kMaxRotors];
  for (int i = 0; i < nr; ++i) n[i] = world->initial_state().rotor_speeds[static_cast<std::size_t>(i)];
  const double dt = world->plant().config().step_size;
  const long ticks = static_cast<long>(std::llround(setup->t_end / dt));
  const Clock::time_point t0 = Clock::now();
  double last_command_t = 0.0, idled_t = -1.0;  // sim time [s]
  bool idle = false;
  long k = 0;
  std::vector<double> latency;  // [s], per answered tick
  latency.reserve(static_cast<std::size_t>(ticks));
  for (; k < ticks; ++k) {
    const fp::StepOutput out = world->step(n, nr);
    if (!flatrate::usable(out.status)) return fail(std::string("plant: ") + out.message.c_str());
    trace.write(out.truth);
    // Before publishing: on one core the woken receiver may run before send() returns.
    const Clock::time_point sent = Clock::now();
    if (!(e = link->send(out)).ok()) return fail(e.message.c_str());
    fp::RotorCommand cmd;
    bool got = false;
    if (!realtime) {
      const Clock::time_point w0 = Clock::now();
      while (!(got = link->receive(resend, &cmd) && cmd.answers_utime == link->last_imu_utime())) {
        if (since(w0) > wait)
          return fail("lockstep: no command answering t = " + std::to_string(out.truth.t) + " s within --wait", 3);
        if (!(e = link->resend()).ok()) return fail(e.message.c_str());
      }
    } else {
      const double left = (k + 1) * dt - since(t0);  // until this tick's end on the wall clock
      got = link->receive(left > 0.0 ? left : 0.0, &cmd);
      const double still = (k + 1) * dt - since(t0);
      if (still > 0.0) std::this_thread::sleep_for(std::chrono::duration<double>(still));
    }
    if (got && cmd.answers_utime == link->last_imu_utime()) latency.push_back(since(sent));
    score_pending();  // the previous tick: its reference came before this tick's command
    if (got && cmd.num_rotors == nr) {
      for (int i = 0; i < nr; ++i) n[i] = cmd.n[static_cast<std::size_t>(i)];
      last_command_t = out.truth.t;
      if (idle) std::fprintf(stderr, "flatrate-sim: commands again at t = %.3f s\n", out.truth.t);
      idle = false;
    } else if (realtime && !idle && out.truth.t - last_command_t > hold) {  // hold the last one, then idle
      idle = true;
      idled_t = out.truth.t;
      for (int i = 0; i < nr; ++i) n[i] = setup->geometry.rotor(i).n_min;
      std::fprintf(stderr, "flatrate-sim: no command for %.0f ms at t = %.3f s: rotors idle\n", hold * 1e3,
                   out.truth.t);
    }
    pending_truth = out.truth;  // scored with the command it got (n) and its reference, next tick
    pending_utime = out.has_imu ? link->last_imu_utime() : -1;
    for (int i = 0; i < nr; ++i) pending_n[i] = n[i];
  }
  // the last tick: its reference may still be on its way
  if (pending_utime >= 0) {
    fp::RotorCommand ignored;
    link->receive(0.05, &ignored);
  }
  score_pending();
  const double wall = since(t0);
  if (!(e = trace.close()).ok()) return fail(e.message.c_str());
  fp::FlightMetrics m = scorer.finish(setup->t_end);
  m.rms_estimation_error = NAN;  // the autopilot's estimate is not on the bus: null in the JSON
  const fp::LinkCounters& lc = link->counters();
  const double sim_t = static_cast<double>(k) * dt;
  auto quantile = [&latency](double q) {
    if (latency.empty()) return 0.0;
    const std::size_t i = std::min(latency.size() - 1, static_cast<std::size_t>(q * static_cast<double>(latency.size())));
    std::nth_element(latency.begin(), latency.begin() + static_cast<long>(i), latency.end());
    return latency[i];
  };
  const double lat50 = quantile(0.5), lat99 = quantile(0.99);
  std::printf(
      "{\"mode\": \"%s\", \"ticks\": %ld, \"sim_time\": %.6f, \"wall_time\": %.6f, \"realtime_factor\": %.4g, "
      "\"messages_sent\": %llu, \"commands_received\": %llu, \"rejected_messages\": %llu, \"resent_frames\": %llu, "
      "\"last_command_time\": %.6f, \"idled_at\": %s, \"latency_median_us\": %.1f, \"latency_p99_us\": %.1f, "
      "\"last_rejection\": \"%s\", \"scored_ticks\": %ld, \"unscored_ticks\": %ld, \"metrics\": %s}\n",
      realtime ? "realtime" : "lockstep", k, sim_t, wall, wall > 0.0 ? sim_t / wall : 0.0,
      static_cast<unsigned long long>(lc.sent), static_cast<unsigned long long>(lc.received),
      static_cast<unsigned long long>(lc.rejected), static_cast<unsigned long long>(lc.resent), last_command_t,
      idled_t >= 0.0 ? std::to_string(idled_t).c_str() : "null", lat50 * 1e6, lat99 * 1e6,
      link->last_rejection().c_str(), scored, unscored, fp::metrics_json(flight, m).c_str());
  return cli::finish(p);
}
