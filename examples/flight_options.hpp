// flatrate — the flight's options, shared by flatrate-fly, flatrate-sim and flatrate-autopilot
// (rows of cli.hpp's table): each program adds the parts it uses, so that an option a program
// would ignore (flatrate-sim --controller, flatrate-autopilot --wind) is refused as unknown.
// The ranges are the flight runner's (plant/src/flight.cpp, scenario_for), the same everywhere.
#pragma once

#include <string>

#include "cli.hpp"
#include "flatrate/k_file.hpp"
#include "flatrate/plant/flight.hpp"
#include "flatrate/plant/scenario.hpp"

namespace flight_options {

enum Parts : unsigned {
  kPlant = 1,    ///< what the world needs: --wind, --model-error, --integrator, --accuracy
  kControl = 2,  ///< what the autopilot needs: --controller, --gain
};

/// The options of a flight: scenario, vehicle, seed, noise, times, waypoints, and `parts`.
inline void add(cli::Parser* p, flatrate::plant::FlightConfig* c, flatrate::plant::FlightGains* gains,
                unsigned parts) {
  namespace fp = flatrate::plant;
  std::string scenarios;
  for (const std::string& s : fp::scenario_names()) scenarios += (scenarios.empty() ? "" : ", ") + s;
  p->text("--urdf", "FILE", "the vehicle (required; the console script also takes a bundled model's name)", "",
          &c->urdf_path);
  p->text("--scenario", "NAME", "the experiment: " + scenarios, "diagonal with --waypoints", &c->scenario);
  p->seed("--seed", "sensor noise, gusts and random model errors", "1", &c->seed);
  p->choice("--noise", "the paper's sensor noise, or exact sensors", "paper", {"paper", "none"},
            [c](int i) { c->noise = i == 0; });
  p->real("--duration", "S", "the measured part", "the scenario's", "s", 0.01, 3600.0, &c->duration);
  p->real("--settle", "S", "hover before the measured part (the EKF converges)", "5 with noise, 1 without", "s",
          0.0, 60.0, &c->settle_time);
  p->text("--waypoints", "FILE", "fly these waypoints (x,y,z per line) instead of the scenario's", "", &c->waypoints_file);
  if (parts & kPlant) {
    p->real("--wind", "SPEED", "steady wind along +x with Dryden gusts", "the scenario's", "m/s", 0.0, 30.0,
            &c->wind_speed);
    p->real("--vibration", "RMS", "rotor vibration on the IMU: accelerometer RMS per axis (docs/flight.md)", "0", "m/s^2",
            0.0, 100.0, &c->vibration);
    p->add({"--fault", "ROTOR@TIME",
            "rotor ROTOR (0-based, below the vehicle's count) stops TIME s into the measured part, TIME in [0, the "
            "measured time); any scenario (issue 27 part 6)", "none", "", "", [c](const char* v) -> std::string {
              const std::string s = v;
              const std::size_t at = s.find('@');
              long long rotor = 0;
              double t = 0.0;
              if (at == std::string::npos || !cli::integer(s.substr(0, at).c_str(), 0, 1023, &rotor) ||
                  !cli::number(s.c_str() + at + 1, &t) || t < 0.0)
                return "--fault must be ROTOR@TIME (a rotor 0.., a finite time >= 0 [s]), got '" + s + "'";
              c->fault_rotor = static_cast<int>(rotor);  // the runner checks both against the flight
              c->fault_time = t;
              return std::string();
            }});
    p->add({"--model-error", "SPEC",
            "the plant's vehicle differs from the URDF: mass=0.2,kn=-0.15,km=,inertia=,tau=,com_x=,tilt= or random:F",
            "none", "", "each in [-0.5, 0.5]", [c](const char* v) -> std::string {
              fp::ModelError me;  // checked against the seed given so far; main checks again at the end
              const flatrate::Error e = fp::parse_model_error(v, c->seed, &me);
              if (!e.ok()) return std::string(e.message.c_str());
              c->model_error = v;
              return std::string();
            }});
    p->real("--rotor-drag", "C", "the plant's rotor drag coefficient c_d (F = -c_d n v_perp; 0: none; for diagnosis)",
            "8.06428e-5", "N/(rad/s)/(m/s)", 0.0, 0.01, &c->rotor_drag);
    p->real("--imu-filter", "HZ", "the IMU's own low-pass (anti-aliasing, e.g. 98 as an MPU-6000's DLPF; 0: none)", "0",
            "Hz", 0.0, 499.0, &c->imu_filter_hz);
    p->real("--imu-delay", "S", "the IMU samples' transport delay, whole samples (0: none)", "0", "s", 0.0, 0.05,
            &c->imu_delay);
    p->real("--rotor-speed-delay", "S", "the rotor-speed readings' delay, whole samples (ESC telemetry; 0: none)", "0",
            "s", 0.0, 0.1, &c->rotor_speed_delay);
    std::string integrators;
    for (int i = 0; i <= static_cast<int>(fp::kLastIntegrator); ++i)
      integrators += std::string(integrators.empty() ? "" : "|") + fp::integrator_name(static_cast<fp::IntegratorType>(i));
    p->add({"--integrator", "NAME", "how the plant advances (docs/plant.md; case-insensitive): " + integrators,
            fp::integrator_name(fp::kFlightIntegrator), "", "", [c](const char* v) -> std::string {
              if (!fp::parse_integrator(v, &c->integrator)) return std::string("unknown integrator '") + v + "'";
              return std::string();
            }});
    p->real("--accuracy", "A", "error-controlled integration with this relative accuracy (0: fixed 1 ms steps)", "0",
            "", 0.0, 0.1, &c->integrator_accuracy);
  }
  if (parts & kControl) {
    p->add({"--controller", "inversion|se3|cascade|indi", "the outer loop", "inversion", "", "",
            [c](const char* v) -> std::string {
              const flatrate::Error e = fp::parse_controller(v, &c->controller);
              return e.ok() ? std::string() : std::string(e.message.c_str());
            }});
    p->choice("--ekf-adaptation", "the EKF adapts its IMU noise model to the innovations (docs/estimation.md)", "on",
              {"on", "off"}, [c](int i) { c->ekf_adaptation = i == 0; });
    p->real("--accel-filter", "HZ", "the inversion loop's low-pass on the measured acceleration (0: off; docs/control.md)",
            "0", "Hz", 0.0, 1000.0, &c->accel_filter_hz);
    p->add({"--drag-compensation", "DX,DY,DZ|FILE.json",
            "the rotor drag d [1/s] every outer loop feeds forward (docs/control.md; flatrate-identify's \"drag\")",
            "none", "", "", [c](const char* v) -> std::string {
              const flatrate::Error e = flatrate::parse_drag(v, &c->rotor_drag_feedforward);
              return e.ok() ? std::string() : std::string(e.message.c_str());
            }});
    p->choice("--indi-rotors", "INDI's rotors' side: its motor model of the commands, or corrected by the rotor-speed readings",
              "model", {"model", "measured"}, [c](int i) { c->indi_measured_rotors = i == 1; });
    p->add({"--gain", "NAME=VALUE", "override one gain of FlightGains (docs/flight.md); repeatable", "", "", "",
            [gains](const char* v) -> std::string {
              const std::string kv = v;
              const std::size_t eq = kv.find('=');
              double x = 0.0;
              if (eq == std::string::npos || !cli::number(kv.c_str() + eq + 1, &x))
                return "bad --gain '" + kv + "' (NAME=VALUE)";
              const flatrate::Error e = gains->set(kv.substr(0, eq).c_str(), x);
              return e.ok() ? std::string() : std::string(e.message.c_str());
            }});
  }
}

/// The bridge's LCM options (flatrate-sim, flatrate-autopilot, flatrate-fly --transport lcm).
inline void add_lcm(cli::Parser* p, std::string* url, std::string* prefix, const std::string& url_default) {
  p->text("--url", "URL", "the LCM URL", url_default, url);
  p->text("--prefix", "P", "prefix of the channel names", "none", prefix);
}

/// After parsing: the checks that need every option (--urdf given; the model error against the
/// final --seed). "" when fine.
inline std::string check(const flatrate::plant::FlightConfig& c) {
  if (c.urdf_path.empty()) return "--urdf is required";
  if (!c.model_error.empty()) {
    flatrate::plant::ModelError me;
    const flatrate::Error e = flatrate::plant::parse_model_error(c.model_error, c.seed, &me);
    if (!e.ok()) return std::string(e.message.c_str());
  }
  return "";
}

}  // namespace flight_options
