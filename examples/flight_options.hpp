// flatrate — the command line shared by the LCM bridge's programs (flatrate-sim,
// flatrate-autopilot; docs/lcm.md): the flight's options (as flatrate-fly's), the LCM URL and
// channel prefix, and program-specific flags handed back to the caller.
#pragma once

#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <functional>
#include <string>
#include <vector>

#include "flatrate/plant/flight.hpp"
#include "flatrate/plant/transport.hpp"

namespace bridge_args {

/// strtod of the whole string; false for junk or a non-finite number.
inline bool number(const char* s, double* out) {
  char* end = nullptr;
  errno = 0;
  const double v = std::strtod(s, &end);
  if (errno != 0 || end == s || *end != '\0' || !(v == v) || v > 1e300 || v < -1e300) return false;
  *out = v;
  return true;
}

/// The options both programs take.
struct Common {
  flatrate::plant::FlightConfig flight;
  flatrate::plant::FlightGains gains;
  std::string url = flatrate::plant::kDefaultLcmUrl;
  std::string prefix;
};

/// Parse option argv[*i] (and its value) into *c; "" when it was one of the common options,
/// "?" when it is not (the caller tries its own), else an error message.
inline std::string parse_common(int argc, char** argv, int* i, Common* c) {
  namespace fp = flatrate::plant;
  const std::string a = argv[*i];
  static const char* const kWithValue[] = {"--urdf", "--scenario", "--seed", "--noise", "--wind", "--duration",
                                           "--settle", "--controller", "--waypoints", "--gain", "--url", "--prefix"};
  bool known = false;
  for (const char* k : kWithValue) known = known || a == k;
  if (!known) return "?";
  if (*i + 1 >= argc) return "option " + a + " needs a value";
  const char* v = argv[++*i];
  double x = 0.0;
  if (a == "--urdf") {
    c->flight.urdf_path = v;
  } else if (a == "--scenario") {
    c->flight.scenario = v;
  } else if (a == "--seed") {
    char* end = nullptr;
    errno = 0;
    const unsigned long long s = std::strtoull(v, &end, 10);
    if (errno != 0 || end == v || *end != '\0' || v[0] == '-') return std::string("bad seed '") + v + "'";
    c->flight.seed = s;
  } else if (a == "--noise") {
    if (std::strcmp(v, "paper") != 0 && std::strcmp(v, "none") != 0) return std::string("bad noise '") + v + "' (paper or none)";
    c->flight.noise = std::strcmp(v, "paper") == 0;
  } else if (a == "--wind") {
    if (!number(v, &x) || !(x >= 0.0 && x <= 30.0)) return std::string("bad wind speed '") + v + "' (0..30 m/s)";
    c->flight.wind_speed = x;
  } else if (a == "--duration") {
    if (!number(v, &x) || !(x > 0.0 && x <= 3600.0)) return std::string("bad duration '") + v + "' (0..3600 s)";
    c->flight.duration = x;
  } else if (a == "--settle") {
    if (!number(v, &x) || !(x >= 0.0 && x <= 60.0)) return std::string("bad settle time '") + v + "' (0..60 s)";
    c->flight.settle_time = x;
  } else if (a == "--controller") {
    const flatrate::Error e = fp::parse_controller(v, &c->flight.controller);
    if (!e.ok()) return e.message.c_str();
  } else if (a == "--waypoints") {
    c->flight.waypoints_file = v;
  } else if (a == "--gain") {
    const std::string kv = v;
    const std::size_t eq = kv.find('=');
    if (eq == std::string::npos || !number(kv.c_str() + eq + 1, &x)) return "bad --gain '" + kv + "' (NAME=VALUE)";
    const flatrate::Error e = c->gains.set(kv.substr(0, eq).c_str(), x);
    if (!e.ok()) return e.message.c_str();
  } else if (a == "--url") {
    c->url = v;
  } else if (a == "--prefix") {
    c->prefix = v;
  }
  return "";
}

/// A time option's value [s] in (0, 3600].
inline std::string parse_seconds(const std::string& option, const char* v, double* out) {
  double x = 0.0;
  if (!number(v, &x) || !(x > 0.0 && x <= 3600.0)) return "bad " + option + " '" + v + "' (0..3600 s)";
  *out = x;
  return "";
}

/// Parse the whole command line: the common options, the program's `flags` (no value; `on_flag`
/// gets the name) and its options with a value (`on_option` gets name and value and returns an
/// error message, "" when fine, or "?" for an option it does not know). Returns "" when fine,
/// "help" after printing `usage` for --help, else an error message.
inline std::string parse(int argc, char** argv, const char* usage, Common* c, const std::vector<std::string>& flags,
                         const std::function<void(const std::string&)>& on_flag,
                         const std::function<std::string(const std::string&, const char*)>& on_option) {
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--help" || a == "-h") {
      std::printf("%s\n", usage);
      return "help";
    }
    std::string err = parse_common(argc, argv, &i, c);
    if (err != "?") {
      if (!err.empty()) return err;
      continue;
    }
    bool flag = false;
    for (const std::string& f : flags) flag = flag || a == f;
    if (flag) {
      on_flag(a);
      continue;
    }
    if (i + 1 >= argc) return "unknown option or missing value: " + a + " (" + usage + ")";
    err = on_option(a, argv[++i]);
    if (err == "?") return "unknown option " + a + " (" + usage + ")";
    if (!err.empty()) return err;
  }
  if (c->flight.urdf_path.empty()) return std::string("--urdf is required (") + usage + ")";
  return "";
}

}  // namespace bridge_args
