// flatrate-vehicle FILE.urdf [--fail i,j,...]   (--help: every option; examples/cli.hpp)
//
// Inspect a vehicle as a user would before flying it: load the URDF (docs/urdf.md), print
// one JSON object with its mass, inertia, rotors, lumped parameters k (eq 18), the
// allocation matrix A (eq 15, the eq 16 factors removed), the hover rotor speeds and the
// rank of the [moments; thrust] map. With --fail, rotors (numbered from 1) are removed and
// the hover allocation is repeated: hover speeds, dropped axes, achieved u_i.
// Errors: exit code 2 and a one-line message on stderr. When the failure leaves hover
// infeasible (no thrust left, e.g. --fail with every rotor, or too little to hover, e.g. the
// FireFly's --fail 1,2: 7.85 of 9.81 m/s^2), the JSON is still printed
// (its failure.status says "infeasible") and the exit code is 1, with one line on stderr.
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "flatrate/allocation/allocation_matrix.hpp"
#include "flatrate/allocation/allocator.hpp"
#include "flatrate/urdf.hpp"
#include "cli.hpp"

namespace {

constexpr double kGravity = 9.81;  // DESIGN.md section 3 [m/s^2]

int fail(const std::string& message) {
  std::fprintf(stderr, "flatrate-vehicle: %s\n", message.c_str());
  return 2;
}

// A JSON string literal (quotes, backslashes and control characters escaped).
void print_string(const char* text) {
  std::putchar('"');
  for (const char* c = text; *c != '\0'; ++c) {
    const unsigned char ch = static_cast<unsigned char>(*c);
    if (ch == '"' || ch == '\\')
      std::printf("\\%c", ch);
    else if (ch < 0x20)
      std::printf("\\u%04x", ch);
    else
      std::putchar(ch);
  }
  std::putchar('"');
}

void print_number(double v) {
  if (std::isfinite(v))
    std::printf("%.10g", v);
  else
    std::printf("null");
}

template <class Vec>
void print_vector(const Vec& v, int n) {
  std::printf("[");
  for (int i = 0; i < n; ++i) {
    if (i) std::printf(", ");
    print_number(static_cast<double>(v(i)));
  }
  std::printf("]");
}

void print_axes(std::uint32_t bits) {
  const char* names[4] = {"roll", "pitch", "yaw", "thrust"};
  std::printf("[");
  bool first = true;
  for (int a = 0; a < 4; ++a)
    if ((bits >> a) & 1u) {
      std::printf("%s\"%s\"", first ? "" : ", ", names[a]);
      first = false;
    }
  std::printf("]");
}

// Parse "1,3,5" into a bit mask of rotors (bit i = rotor i+1). Returns false with a message.
bool parse_fail_list(const char* text, int num_rotors, std::uint32_t* mask, std::string* error) {
  *mask = 0;
  std::string s = text;
  if (s.empty()) {
    *error = "--fail needs a list of rotor numbers, e.g. --fail 1,4";
    return false;
  }
  std::size_t pos = 0;
  while (pos <= s.size()) {
    const std::size_t comma = s.find(',', pos);
    const std::string item = s.substr(pos, comma == std::string::npos ? std::string::npos : comma - pos);
    long long v = 0;
    if (!cli::integer(item.c_str(), 0, 1000, &v)) {
      *error = "--fail: '" + item + "' is not a rotor number";
      return false;
    }
    if (v < 1 || v > num_rotors) {
      *error = "--fail: rotor " + item + " does not exist (the vehicle has rotors 1.." + std::to_string(num_rotors) + ")";
      return false;
    }
    *mask |= 1u << (v - 1);
    if (comma == std::string::npos) break;
    pos = comma + 1;
  }
  return true;
}

}  // namespace

int main(int argc, char** argv) {
  std::string path_text, fail_text;
  bool have_fail = false;
  cli::Parser p("flatrate-vehicle",
                "Inspect a vehicle before flying it: print its mass, inertia, rotors, k (eq 18), allocation matrix "
                "(eq 15), hover speeds and rank as one JSON object. Exit 2: bad input; 1: hover is infeasible with "
                "the failed rotors (the JSON is printed).",
                "FILE.urdf");
  p.add({"--fail", "i,j,...", "rotors (numbered from 1) removed; the hover allocation is repeated without them", "none",
         "", "", [&](const char* v) -> std::string {
           fail_text = v;
           have_fail = true;
           return "";
         }});
  std::vector<std::string> files;
  if (const int rc = p.parse(argc, argv, &files); rc >= 0) return rc;
  if (files.empty()) return fail("no URDF file given (FILE.urdf; --help lists the options)");
  if (files.size() > 1) return fail("more than one URDF file given");
  path_text = files.front();
  const char* path = path_text.c_str();
  const char* fail_list = have_fail ? fail_text.c_str() : nullptr;

  flatrate::RotorGeometryD g;
  const flatrate::Error loaded = flatrate::load_urdf_geometry(path, &g);
  if (!loaded.ok()) return fail(loaded.message.c_str());

  std::uint32_t mask = 0;
  if (fail_list != nullptr) {
    std::string error;
    if (!parse_fail_list(fail_list, g.num_rotors, &mask, &error)) return fail(error);
  }

  flatrate::Allocator<double> allocator;
  const flatrate::Error configured = allocator.set_geometry(g);
  if (!configured.ok()) return fail(configured.message.c_str());
  const Eigen::Vector4d hover(0.0, 0.0, 0.0, kGravity);  // u_i at hover: no rotation, T = g
  const auto nominal = allocator.allocate(hover);

  const Eigen::Vector4d k = flatrate::lumped_parameters(g);
  const auto A = flatrate::allocation_matrix(g);
  const int n = g.num_rotors;

  std::printf("{\n  \"file\": ");
  print_string(path);
  std::printf(",\n  \"mass\": ");
  print_number(g.mass);
  std::printf(",\n  \"inertia\": [");
  for (int r = 0; r < 3; ++r) {
    if (r) std::printf(", ");
    print_vector(g.inertia.row(r), 3);
  }
  std::printf("],\n  \"com_in_root\": ");
  print_vector(g.p_com_root, 3);
  std::printf(",\n  \"rotors\": [\n");
  for (int i = 0; i < n; ++i) {
    const flatrate::RotorD& r = g.rotor(i);
    std::printf("    {\"number\": %d, \"position\": ", i + 1);
    print_vector(r.p_B, 3);
    std::printf(", \"axis\": ");
    print_vector(r.axis_B, 3);
    std::printf(", \"spin\": %d, \"k_n\": ", r.spin);
    print_number(r.k_n);
    std::printf(", \"k_m\": ");
    print_number(r.k_m);
    std::printf(", \"n_min\": ");
    print_number(r.n_min);
    std::printf(", \"n_max\": ");
    print_number(r.n_max);
    std::printf("}%s\n", i + 1 < n ? "," : "");
  }
  std::printf("  ],\n  \"k\": ");
  print_vector(k, 4);
  std::printf(",\n  \"allocation_matrix\": [");
  for (int r = 0; r < 4; ++r) {
    if (r) std::printf(", ");
    print_vector(A.row(r), n);
  }
  std::printf("],\n  \"hover_speeds\": ");
  print_vector(nominal.n, n);
  std::printf(",\n  \"rank\": %d", flatrate::control_rank(g));
  std::string infeasible;  // why hover is impossible after the failure ("" if it is not)
  if (fail_list != nullptr) {
    const flatrate::Error failed = allocator.set_failure_mask(mask);
    const auto res = allocator.allocate(hover);
    if (!flatrate::usable(failed.status) || !flatrate::usable(res.status))
      infeasible = std::string(flatrate::status_name(flatrate::usable(failed.status) ? res.status : failed.status)) +
                   " (" + (failed.ok() ? "the allocation failed" : failed.message.c_str()) + ")";
    std::printf(",\n  \"failure\": {\n    \"failed\": [");
    bool first = true;
    for (int i = 0; i < n; ++i)
      if ((mask >> i) & 1u) {
        std::printf("%s%d", first ? "" : ", ", i + 1);
        first = false;
      }
    std::printf("],\n    \"hover_speeds\": ");
    print_vector(res.n, n);
    std::printf(",\n    \"dropped_axes\": ");
    print_axes(res.dropped);
    std::printf(",\n    \"saturated_axes\": ");
    print_axes(res.saturated);
    std::printf(",\n    \"achieved\": ");
    print_vector(res.achieved, 4);
    std::printf(",\n    \"status\": \"%s\"", flatrate::status_name(res.status));
    if (!failed.ok()) {
      std::printf(",\n    \"message\": ");
      print_string(failed.message.c_str());
    }
    std::printf("\n  }");
  }
  std::printf("\n}\n");
  if (p.finish_stdout(0) != 0) return 1;
  if (!infeasible.empty()) {
    std::fprintf(stderr, "flatrate-vehicle: hover is %s with rotors %s failed\n", infeasible.c_str(), fail_list);
    return 1;
  }
  return 0;
}
