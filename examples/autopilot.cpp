// flatrate-autopilot: the Autopilot (include/flatrate/autopilot/autopilot.hpp) as a process of
// its own, fed from the LCM bridge's sensor channels (docs/lcm.md, issue 10). It flies the
// scenario's trajectory (or a waypoint file), or what arrives on FLATRATE_WAYPOINTS, and
// publishes the rotor commands, the reference and its status.
//
//   flatrate-autopilot --urdf FILE --scenario NAME [--seed S] [--noise paper|none]
//                      [--duration S] [--settle S] [--waypoints FILE] [--controller NAME]
//                      [--gain NAME=VALUE ...] [--url URL] [--prefix P]
//                      [--sensor-timeout S] [--exit-after-silence S] [--no-init]
//   (--help lists every option with its meaning, range and default: examples/cli.hpp)
//
// It ticks once per IMU sample, on the sample's clock, after handing the autopilot the IMU
// sample and the poses and rotor speeds that came before it: the order of flatrate-fly, so a
// lockstep flight with flatrate-sim is the in-process flight. By default its estimate starts
// where the scenario's world starts (at t = 0, level at the hover point), as in flatrate-fly;
// --no-init starts it from the first pose instead (any other plant).
// No IMU sample for --sensor-timeout (wall clock, 0.03 s): a status with FLAG_SENSORS_LOST
// every 10 ms until samples come again. IMU messages that come but are all refused by the
// validator for the autopilot's imu_timeout (50 ms): it ticks on the wall clock (the IMU clock
// plus the silence), so its watchdog flies the controlled descent (issue 27).
// --exit-after-silence S: stop after S seconds without an IMU sample (before the first: at least
// 10 s; 0, the default: never). At the end one JSON line on stdout. Errors: exit 2.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <memory>
#include <string>

#include "flight_options.hpp"
#include "flatrate/autopilot/autopilot.hpp"
#include "flatrate/plant/flight.hpp"
#include "flatrate/plant/replanner.hpp"
#include "flatrate/plant/transport.hpp"

namespace {

namespace fp = flatrate::plant;
using Clock = std::chrono::steady_clock;

double seconds(Clock::duration d) { return std::chrono::duration<double>(d).count(); }

/// The trajectories the autopilot flies from waypoints_t: it keeps pointers, so they live here
/// (the current one, and the one flown until a pending hand-over happens).
struct Requested {
  std::unique_ptr<fp::FlightTrajectory> current, previous;
};

/// Fly the waypoints that arrived, from where the vehicle is now (t [s] on its clock), or with
/// a start time, from the reference at that time, handed over there (replanning, issue 25
/// part 5); the plan certified above `floor` [m] (the floor plus its margin). Waypoints below it or beyond the
/// autopilot's coordinate range (1e6 m) are refused before planning, with the waypoint named.
flatrate::Error fly_request(const fp::WaypointRequest& r, double t, double floor, flatrate::AutopilotD* ap,
                            Requested* traj) {
  for (std::size_t i = 0; i < r.waypoints.size(); ++i) {
    const Eigen::Vector3d& p = r.waypoints[i];
    if (!(p.cwiseAbs().maxCoeff() <= flatrate::AutopilotD::kMaxHoldCoordinate))
      return flatrate::make_error(flatrate::Status::kInvalidArgument, "waypoint %zu is beyond %g m of the origin",
                                  i + 1, flatrate::AutopilotD::kMaxHoldCoordinate);
    if (!(p.z() >= floor))
      return flatrate::make_error(flatrate::Status::kInvalidArgument,
                                  "waypoint %zu: z = %g m is below the floor plus its margin (%g m)", i + 1, p.z(),
                                  floor);
  }
  std::vector<Eigen::Vector3d> w;
  const bool handover = r.start_utime > 0;
  flatrate::trajectory::Sample<double> s;
  if (handover) {
    const flatrate::Error e = ap->reference_at(fp::from_utime(r.start_utime), &s);
    if (!e.ok()) return e;
    w.push_back(s.p);
  } else {
    w.push_back(ap->estimate().p_W);
  }
  for (const Eigen::Vector3d& p : r.waypoints)
    if ((p - w.back()).norm() > 0.01) w.push_back(p);  // the planner needs distinct waypoints
  const flatrate::trajectory::StartState<double> start = flatrate::trajectory::StartState<double>::from_sample(s);
  if (w.size() < 2 && !handover) return ap->hold(w.back(), 0.0);
  if (w.size() < 2) w.push_back(r.waypoints.back());  // in motion at the goal: out and back
  auto next = std::make_unique<fp::FlightTrajectory>();
  flatrate::Error e = fp::plan_flight_trajectory(w, r.cost, r.max_velocity, r.max_acceleration, floor, next.get(),
                                                 handover ? &start : nullptr);
  if (!e.ok()) return e;
  const bool replaces_pending = ap->handover_pending();
  e = handover ? ap->handover(*next, fp::from_utime(r.start_utime)) : ap->follow(*next, t);
  if (!e.ok()) return e;
  if (!handover) traj->previous.reset();
  else if (!replaces_pending) traj->previous = std::move(traj->current);  // flown until the hand-over
  traj->current = std::move(next);
  return e;
}

}  // namespace

int main(int argc, char** argv) {
  fp::FlightConfig flight;
  fp::FlightGains gains;
  std::string url = fp::kDefaultLcmUrl, prefix;
  double sensor_timeout = 0.03, exit_after = 0.0;
  bool init = true;
  cli::Parser p("flatrate-autopilot",
                "The Autopilot as a process of its own, fed from the LCM bridge's sensor channels (docs/lcm.md): it "
                "flies the scenario (or --waypoints, or what arrives on FLATRATE_WAYPOINTS) and publishes the rotor "
                "commands, the reference and its status. At the end one JSON line. Errors: exit 2, one line.");
  flight_options::add(&p, &flight, &gains, flight_options::kControl);
  flight_options::add_lcm(&p, &url, &prefix, fp::kDefaultLcmUrl);
  p.real("--sensor-timeout", "S", "report sensors lost after this long without an IMU sample (wall clock)", "0.03",
         "s", 0.0, 3600.0, &sensor_timeout, true);
  p.real("--exit-after-silence", "S",
         "stop after this long without an IMU sample; before the first sample it waits at least 10 s (the plant "
         "may still be starting)", "0: never", "s", 0.0, 3600.0, &exit_after);
  p.flag("--no-init", "start the estimate from the first pose, not from the scenario's start", [&] { init = false; });
  if (const int rc = p.parse(argc, argv); rc >= 0) return rc;
  if (const std::string err = flight_options::check(flight); !err.empty()) return p.fail(err);
  auto fail = [&p](const std::string& msg) { return p.fail(msg); };

  // The autopilot fly() would build for the same options.
  auto setup = std::make_unique<fp::FlightSetup>();
  flatrate::Error e = fp::prepare_flight(flight, gains, setup.get());
  auto ap = std::make_unique<flatrate::AutopilotD>();  // ~0.5 MB: on the heap
  if (e.ok()) {
    if (init) {
      e = fp::make_autopilot(*setup, ap.get());
    } else {
      e = ap->configure(setup->geometry, setup->autopilot);
      if (e.ok()) e = setup->has_trajectory ? ap->follow(setup->trajectory, setup->settle)
                                            : ap->hold(setup->scenario.hover_point, 0.0);
    }
  }
  std::unique_ptr<fp::OnboardLink> link;
  if (e.ok()) e = fp::make_lcm_onboard_link(url, prefix, setup->geometry.num_rotors, &link);
  if (!e.ok()) return fail(e.message.c_str());

  Requested requested;  // the trajectories of the waypoints_t messages
  fp::Replanner replanner(*setup, flight.seed, setup->plan_floor);  // scenario `replan`, as fly() does
  Clock::time_point last_imu = Clock::now(), last_report = last_imu;
  bool have_imu = false;
  double t_last = 0.0;
  std::uint64_t rejected_at_imu = 0;  // the validator's rejections when the last IMU sample came
  long ticks = 0, lost_reports = 0, watchdog_ticks = 0;
  flatrate::AutopilotMode mode = flatrate::AutopilotMode::kWaiting;
  for (;;) {
    const fp::SensorDelivery d = link->receive(*ap, 0.005);
    const Clock::time_point now = Clock::now();
    if (d.imu) {
      if (!requested.current) replanner.before_tick(d.t, *ap);  // until waypoints arrive on the bus
      const flatrate::AutopilotOutput<double> o = ap->tick(d.t);
      if (!(e = link->send(o, d)).ok()) return fail(e.message.c_str());
      last_imu = now;
      have_imu = true;
      t_last = ap->imu_time().seconds();  // the autopilot's clock: a refused stamp does not move it
      rejected_at_imu = link->counters().rejected;
      mode = o.mode;
      ++ticks;
    } else {
      const double silence = seconds(now - last_imu);
      // IMU messages that keep coming but are all refused by the validator (NaN, garbage): tick
      // on the wall clock, so that the autopilot's watchdog (imu_timeout) flies its controlled
      // descent and says so, instead of leaving the plant without commands. Never in a clean
      // lockstep flight: nothing is rejected there, and a stalled plant sends nothing.
      if (have_imu && silence > ap->options().imu_timeout.seconds() && link->counters().rejected > rejected_at_imu) {
        fp::SensorDelivery w;
        w.imu = true;
        w.t = t_last + silence;
        w.utime = fp::to_utime(w.t);
        const flatrate::AutopilotOutput<double> o = ap->tick(w.t);
        if (!(e = link->send(o, w)).ok()) return fail(e.message.c_str());
        mode = o.mode;
        ++watchdog_ticks;
      }
      // After the flight's last tick the plant is done, not lost: no report (issue 24 part 6;
      // every normal run used to end with about 90 of them).
      const bool flight_over = t_last >= setup->t_end - 0.002;
      if (have_imu && !flight_over && silence > sensor_timeout && seconds(now - last_report) >= 0.01) {
        if (!(e = link->report_sensors_lost(silence)).ok()) return fail(e.message.c_str());
        last_report = now;
        ++lost_reports;
      }
      // Before the first sample, the plant may still be starting: give it 10 s.
      if (exit_after > 0.0 && silence > (have_imu ? exit_after : std::max(exit_after, 10.0))) break;
    }
    fp::WaypointRequest r;
    if (link->take_waypoints(&r)) {
      e = fly_request(r, t_last, setup->plan_floor, ap.get(), &requested);
      std::fprintf(stderr, "flatrate-autopilot: %zu waypoints at t = %.3f s: %s\n", r.waypoints.size(), t_last,
                   e.ok() ? "flying them" : e.message.c_str());
      // A refusal is a rejected message, with its reason in the status on the bus (issue 27, N11).
      if (!e.ok() && !(e = link->report_refused(std::string("waypoints refused: ") + e.message.c_str())).ok())
        return fail(e.message.c_str());
    }
  }
  const fp::LinkCounters& lc = link->counters();
  std::printf(
      "{\"ticks\": %ld, \"last_time\": %.6f, \"mode\": \"%s\", \"messages_received\": %llu, \"messages_sent\": %llu, "
      "\"rejected_messages\": %llu, \"resent_commands\": %llu, \"sensors_lost_reports\": %ld, \"watchdog_ticks\": %ld, "
      "\"last_rejection\": \"%s\"}\n",
      ticks, t_last, flatrate::autopilot_mode_name(mode), static_cast<unsigned long long>(lc.received),
      static_cast<unsigned long long>(lc.sent), static_cast<unsigned long long>(link->rejected(*ap)),
      static_cast<unsigned long long>(lc.resent), lost_reports, watchdog_ticks, link->last_rejection().c_str());
  return cli::finish(p);
}
