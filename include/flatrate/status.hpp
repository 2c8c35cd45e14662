// flatrate — status codes and heap-free messages shared by the whole library.
//
// The core never throws and never prints (DESIGN.md section 3). Every fallible
// function returns a Status, or a result struct that carries one, together with a
// Message that says what was wrong and where.
#pragma once

#include <cstdarg>
#include <cstdio>
#include <cstring>
#include <limits>

#include "flatrate/finite.hpp"  // IEEE 754 semantics required (refuses -ffinite-math-only)

/// Marks a configuration-time function (configure, build, validate): GCC and clang optimize it
/// for size and place it apart from the hot code (.text.unlikely). Never on a per-tick path.
#if defined(__GNUC__)
#define FLATRATE_COLD __attribute__((cold))
#else
#define FLATRATE_COLD
#endif

namespace flatrate {

/// Outcome of a library call. Zero is success; negative values are errors (the C
/// ABI returns these integers unchanged); positive values are warnings: the call
/// produced a usable, bounded result but something was limited (for example a
/// saturated actuator).
enum class Status : int {
  kOk = 0,                ///< success
  kLimited = 1,           ///< usable result, but an input or output was limited
  kInvalidArgument = -1,  ///< bad input from the caller (NaN, negative limit, ...)
  kInfeasible = -2,       ///< the problem has no solution as posed
  kNotConverged = -3,     ///< an iteration stopped before meeting its tolerance
  kNumericalError = -4,   ///< ill-conditioned or singular where it must not be
  kIoError = -5,          ///< a file could not be read or written
  kParseError = -6,       ///< a file was read but its content is malformed
  kNotAvailable = -7,     ///< the feature is not compiled in or not applicable
  kInternalError = -99,   ///< a broken invariant or an unexpected exception
};

/// True for kOk and for warnings (kLimited): the result may be used.
constexpr bool usable(Status s) { return static_cast<int>(s) >= 0; }

/// Short, static name of a status (never null).
inline const char* status_name(Status s) {
  switch (s) {
    case Status::kOk: return "ok";
    case Status::kLimited: return "limited";
    case Status::kInvalidArgument: return "invalid argument";
    case Status::kInfeasible: return "infeasible";
    case Status::kNotConverged: return "not converged";
    case Status::kNumericalError: return "numerical error";
    case Status::kIoError: return "i/o error";
    case Status::kParseError: return "parse error";
    case Status::kNotAvailable: return "not available";
    case Status::kInternalError: return "internal error";
  }
  return "unknown status";
}

/// A fixed-capacity, heap-free text buffer for error messages. Formatting only
/// happens on the error path; the success path leaves it empty.
class Message {
 public:
  static constexpr int kCapacity = 256;

  Message() { text_[0] = '\0'; }

  /// printf-style formatting; the text is truncated to kCapacity - 1 characters.
#if defined(__GNUC__)
  __attribute__((format(printf, 2, 3)))
#endif
  void
  set(const char* format, ...) {
    va_list args;
    va_start(args, format);
    std::vsnprintf(text_, kCapacity, format, args);
    va_end(args);
  }

  /// Copy a plain text (no formatting: no vsnprintf, so safe in a flight controller's hot
  /// path, where newlib's printf family may reach malloc); truncated to kCapacity - 1.
  void assign(const char* text) {
    int i = 0;
    if (text != nullptr)
      for (; i < kCapacity - 1 && text[i] != '\0'; ++i) text_[i] = text[i];
    text_[i] = '\0';
  }

  /// Append a plain text, an integer, a hexadecimal or a fixed-point number, without the
  /// printf family (heap-free with newlib too: its printf's float conversion allocates), for
  /// messages built where a flight controller runs (a rotor failure found in flight). The
  /// text is truncated to kCapacity - 1 characters.
  Message& append(const char* text) {
    int n = length();
    if (text != nullptr)
      for (; n < kCapacity - 1 && *text != '\0'; ++text) text_[n++] = *text;
    text_[n] = '\0';
    return *this;
  }
  Message& append_int(int value) {
    if (value < 0) append("-");
    // in unsigned arithmetic: -INT_MIN overflows int
    return append_digits(value < 0 ? 0u - static_cast<unsigned>(value) : static_cast<unsigned>(value), 10u, 1);
  }
  Message& append_hex(unsigned value) {  // "0x" and lower-case digits, as printf's "0x%x"
    return append("0x").append_digits(value, 16u, 1);
  }
  /// `decimals` (0..6) digits after the point, rounded half away from zero, as printf's %.Nf
  /// for |value| < 1e9; "nan", "inf", "-inf", or "1e9+" / "-1e9+" beyond. In the value's own
  /// type, 32-bit integers only (no double or 64-bit helper on a single-precision FPU).
  template <class T>
  Message& append_fixed(T value, int decimals) {
    if (!(value == value)) return append("nan");
    const bool negative = value < T(0);
    T a = negative ? -value : value;
    if (a > T(1e9)) {
      const bool inf = !(a <= std::numeric_limits<T>::max());
      return append(negative ? (inf ? "-inf" : "-1e9+") : (inf ? "inf" : "1e9+"));
    }
    if (decimals < 0) decimals = 0;
    if (decimals > 6) decimals = 6;
    unsigned scale = 1u;
    for (int i = 0; i < decimals; ++i) scale *= 10u;
    unsigned whole = static_cast<unsigned>(a);
    unsigned fraction = static_cast<unsigned>((a - T(whole)) * T(scale) + T(0.5));
    if (fraction >= scale) {  // rounded up into the next integer
      fraction -= scale;
      ++whole;
    }
    if (negative && (whole != 0u || fraction != 0u)) append("-");
    append_digits(whole, 10u, 1);
    if (decimals == 0) return *this;
    return append(".").append_digits(fraction, 10u, decimals);
  }
  int length() const {
    int n = 0;
    while (n < kCapacity - 1 && text_[n] != '\0') ++n;
    return n;
  }

  void clear() { text_[0] = '\0'; }
  bool empty() const { return text_[0] == '\0'; }
  const char* c_str() const { return text_; }

 private:
  // u in base 2..16, at least min_digits digits (zero-padded; at most 32)
  Message& append_digits(unsigned u, unsigned base, int min_digits) {
    char reversed[33];
    int k = 0;
    do {
      reversed[k++] = "0123456789abcdef"[u % base];
      u /= base;
    } while ((u != 0u || k < min_digits) && k < 32);
    char forward[33];
    for (int i = 0; i < k; ++i) forward[i] = reversed[k - 1 - i];
    forward[k] = '\0';
    return append(forward);
  }
  char text_[kCapacity];
};

/// A status with its message: what fallible functions return when they have no
/// other result to carry.
struct Error {
  Status status = Status::kOk;
  Message message;

  bool ok() const { return status == Status::kOk; }
  explicit operator bool() const { return usable(status); }
};

/// Build an Error in one expression: `return make_error(Status::kInvalidArgument,
/// "waypoint %d is not finite", i);`
#if defined(__GNUC__)
__attribute__((format(printf, 2, 3), cold))
#endif
inline Error
make_error(Status status, const char* format, ...) {
  Error e;
  e.status = status;
  char buffer[Message::kCapacity];
  va_list args;
  va_start(args, format);
  std::vsnprintf(buffer, sizeof(buffer), format, args);
  va_end(args);
  e.message.set("%s", buffer);
  return e;
}

inline Error ok_error() { return Error{}; }

/// An Error with a fixed text, without formatting: what the onboard hot paths (Autopilot
/// on_imu / on_pose / tick, PoseEkf) return, so that no printf-family function is reachable
/// from them (docs/embedded.md).
inline Error error_text(Status status, const char* text) {
  Error e;
  e.status = status;
  e.message.assign(text);
  return e;
}

}  // namespace flatrate
