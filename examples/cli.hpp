// flatrate — the command line of every program in examples/ (issue 24 part 3): one table of
// options (name, value, meaning, default, unit, range) from which --help, the parsing and the
// checks all come, one locale-independent number parser (flatrate::detail, src/parse_number.hpp:
// "0.5" is 0.5 whatever LC_NUMERIC says), --version, and the write check of standard output.
//
//   cli::Parser p("flatrate-identify", "identify k from a sensor log", "LOG.csv");
//   p.real("--initial-scale", "S", "start the estimators from S times the URDF's k", "1", "", 0.01, 100, &scale);
//   if (const int rc = p.parse(argc, argv); rc >= 0) return rc;   // --help, --version or an error
//   ...                                                            // print the result
//   return cli::finish(p);                                         // stdout written, or exit 1
//
// Errors are one line on stderr, "<program>: <what>", exit 2. An unknown option is named as
// unknown; an option that needs a value and has none says so.
#pragma once

#include <cerrno>
#include <charconv>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <functional>
#include <string>
#include <vector>

#include "parse_number.hpp"

#ifndef FLATRATE_VERSION
#define FLATRATE_VERSION "unknown"
#endif

namespace cli {

/// The whole of `s` as a finite number in the C locale (blanks around it allowed).
inline bool number(const char* s, double* out) {
  return flatrate::detail::parse_finite_double(s, out) == flatrate::detail::NumberParse::kOk;
}

/// The whole of `s` as a decimal integer in [lo, hi] (no sign for lo >= 0, never wrapped).
inline bool integer(const char* s, long long lo, long long hi, long long* out) {
  const char* end = s + std::strlen(s);
  long long v = 0;
  const std::from_chars_result r = std::from_chars(s, end, v, 10);
  if (r.ec != std::errc() || r.ptr != end || end == s || v < lo || v > hi) return false;
  *out = v;
  return true;
}

/// The whole of `s` as an unsigned 64-bit decimal integer (a leading '-' refused, not wrapped).
inline bool uint64(const char* s, std::uint64_t* out) {
  const char* end = s + std::strlen(s);
  std::uint64_t v = 0;
  const std::from_chars_result r = std::from_chars(s, end, v, 10);
  if (r.ec != std::errc() || r.ptr != end || end == s) return false;
  *out = v;
  return true;
}

/// "%g" of a number, for ranges and defaults in messages.
inline std::string g(double x) {
  char b[32];
  std::snprintf(b, sizeof b, "%g", x);
  return b;
}

/// One row of the table.
struct Option {
  std::string name;     ///< "--wind"
  std::string value;    ///< "SPEED"; empty for a flag
  std::string meaning;  ///< what it does
  std::string fallback; ///< the default, as --help prints it ("" for none)
  std::string unit;     ///< "m/s", "s", ... ("" for none)
  std::string range;    ///< "[0, 30]" ("" for none)
  std::function<std::string(const char*)> set;  ///< "" when fine, else what is wrong (flags get nullptr)
  /// Set instead of `set` for an option with two values (value names them both: "DT FILE").
  std::function<std::string(const char*, const char*)> set2 = nullptr;
};

class Parser {
 public:
  /// `positional`: the names of the arguments without an option ("LOG.csv", "[FILE|-]"; "" for none).
  Parser(std::string program, std::string summary, std::string positional = "")
      : program_(std::move(program)), summary_(std::move(summary)), positional_(std::move(positional)) {}

  const std::string& program() const { return program_; }

  /// Any option: `set` parses the value (a flag gets nullptr) and returns "" or what is wrong.
  void add(Option o) { options_.push_back(std::move(o)); }

  void flag(const std::string& name, const std::string& meaning, std::function<void()> on) {
    add({name, "", meaning, "", "", "", [on](const char*) {
           on();
           return std::string();
         }});
  }

  void text(const std::string& name, const std::string& value, const std::string& meaning,
            const std::string& fallback, std::string* out) {
    add({name, value, meaning, fallback, "", "", [out](const char* v) {
           *out = v;
           return std::string();
         }});
  }

  /// A number in [lo, hi] (lo_open: (lo, hi]).
  void real(const std::string& name, const std::string& value, const std::string& meaning,
            const std::string& fallback, const std::string& unit, double lo, double hi, double* out,
            bool lo_open = false) {
    const std::string range = (lo_open ? "(" : "[") + g(lo) + ", " + g(hi) + "]";
    add({name, value, meaning, fallback, unit, range, [=](const char* v) -> std::string {
           double x = 0.0;
           if (!number(v, &x)) return name + ": not a finite number: '" + std::string(v) + "'";
           if (!((lo_open ? x > lo : x >= lo) && x <= hi))
             return name + " must be in " + range + (unit.empty() ? "" : " " + unit) + ", got " + v;
           *out = x;
           return std::string();
         }});
  }

  /// An integer in [lo, hi].
  void integer(const std::string& name, const std::string& value, const std::string& meaning,
               const std::string& fallback, long long lo, long long hi, std::function<void(long long)> set) {
    const std::string range = std::to_string(lo) + ".." + std::to_string(hi);
    add({name, value, meaning, fallback, "", range, [=](const char* v) -> std::string {
           long long x = 0;
           if (!cli::integer(v, lo, hi, &x)) return name + " must be an integer in " + range + ", got '" + v + "'";
           set(x);
           return std::string();
         }});
  }

  /// A seed: 0 .. 2^64 - 1.
  void seed(const std::string& name, const std::string& meaning, const std::string& fallback, std::uint64_t* out) {
    add({name, "S", meaning, fallback, "", "0..18446744073709551615", [=](const char* v) -> std::string {
           if (!uint64(v, out)) return name + " must be an integer in 0..18446744073709551615, got '" + v + "'";
           return std::string();
         }});
  }

  /// One of `names`; `set` gets its index.
  void choice(const std::string& name, const std::string& meaning, const std::string& fallback,
              std::vector<std::string> names, std::function<void(int)> set) {
    std::string list;
    for (const std::string& n : names) list += (list.empty() ? "" : "|") + n;
    add({name, list, meaning, fallback, "", "", [=](const char* v) -> std::string {
           for (std::size_t i = 0; i < names.size(); ++i)
             if (names[i] == v) {
               set(static_cast<int>(i));
               return std::string();
             }
           return name + " must be one of " + list + ", got '" + v + "'";
         }});
  }

  /// Parse the command line. Returns -1 to go on, 0 after --help or --version (printed on
  /// stdout), 2 after an error (one line on stderr), 1 when --help could not be written.
  /// Arguments without an option go to *positionals (refused when positionals is null).
  int parse(int argc, char** argv, std::vector<std::string>* positionals = nullptr) const {
    for (int i = 1; i < argc; ++i) {
      const std::string a = argv[i];
      if (a == "--help" || a == "-h") {
        help(stdout);
        return finish_stdout(0);
      }
      if (a == "--version") {
        std::printf("%s %s\n", program_.c_str(), FLATRATE_VERSION);
        return finish_stdout(0);
      }
      if (a.size() > 1 && a[0] == '-' && a != "-") {
        std::string name = a, value;
        bool inline_value = false;
        const std::size_t eq = a.find('=');
        if (a.rfind("--", 0) == 0 && eq != std::string::npos) {  // --name=value
          name = a.substr(0, eq);
          value = a.substr(eq + 1);
          inline_value = true;
        }
        const Option* o = find(name);
        if (o == nullptr) return fail("unknown option " + name + " (--help lists the options)");
        if (o->set2) {
          if (inline_value || i + 2 >= argc) return fail("option " + name + " needs two values (" + o->value + ")");
          i += 2;
          const std::string err = o->set2(argv[i - 1], argv[i]);
          if (!err.empty()) return fail(err);
          continue;
        }
        if (o->value.empty()) {
          if (inline_value) return fail("option " + name + " takes no value");
          o->set(nullptr);
          continue;
        }
        if (!inline_value) {
          if (i + 1 >= argc) return fail("option " + name + " needs a value (" + o->value + ")");
          value = argv[++i];
        }
        const std::string err = o->set(value.c_str());
        if (!err.empty()) return fail(err);
        continue;
      }
      if (positionals == nullptr) return fail("unexpected argument '" + a + "' (--help lists the options)");
      positionals->push_back(a);
    }
    return -1;
  }

  /// One line on stderr, "<program>: msg"; returns 2.
  int fail(const std::string& msg) const {
    std::fprintf(stderr, "%s: %s\n", program_.c_str(), msg.c_str());
    return 2;
  }

  /// The usage line, the summary and one line per option: meaning, unit, range, default.
  void help(FILE* f) const {
    std::fprintf(f, "usage: %s%s%s [OPTIONS]\n%s\n\noptions:\n", program_.c_str(), positional_.empty() ? "" : " ",
                 positional_.c_str(), summary_.c_str());
    for (const Option& o : options_) {
      std::string left = "  " + o.name + (o.value.empty() ? "" : " " + o.value);
      if (left.size() < 30) left.resize(30, ' ');
      std::string right = o.meaning;
      if (!o.range.empty())
        right += ", in " + o.range + (o.unit.empty() ? "" : " " + o.unit);
      else if (!o.unit.empty())
        right += ", in " + o.unit;
      if (!o.fallback.empty()) right += " (default: " + o.fallback + ")";
      std::fprintf(f, "%s %s\n", left.c_str(), right.c_str());
    }
    std::fprintf(f, "  %-28s %s\n  %-28s %s\n", "--help", "this text", "--version", "the program's version");
  }

  /// Flush stdout: `rc` when everything was written, else a message and 1 (a full disk, a
  /// closed pipe: the output is incomplete and the caller must know).
  int finish_stdout(int rc) const {
    if (std::fflush(stdout) != 0 || std::ferror(stdout)) {
      const int err = errno;
      std::fprintf(stderr, "%s: cannot write to standard output: %s\n", program_.c_str(),
                   std::strerror(err ? err : EIO));
      return 1;
    }
    return rc;
  }

 private:
  const Option* find(const std::string& name) const {
    for (const Option& o : options_)
      if (o.name == name) return &o;
    return nullptr;
  }

  std::string program_, summary_, positional_;
  std::vector<Option> options_;
};

/// The end of a program that printed its result: exit 0 when stdout took it all, else 1 with
/// a message.
inline int finish(const Parser& p) { return p.finish_stdout(0); }

}  // namespace cli
