// flatrate — status codes and heap-free messages shared by the whole library.
//
// The core never throws and never prints (DESIGN.md section 3). Every fallible
// function returns a Status, or a result struct that carries one, together with a
// Message that says what was wrong and where.
#pragma once

#include <cmath>
#include <cstdarg>
#include <cstddef>
#include <cstdint>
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

/// Keeps a function out of line: one body shared by its callers (code size), or frames that
/// must not add up in one caller (stack).
#if defined(__GNUC__)
#define FLATRATE_NOINLINE __attribute__((noinline))
#else
#define FLATRATE_NOINLINE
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

namespace detail {

/// printf-style formatting into out[0, capacity) (always terminated; truncated like
/// vsnprintf) without the C library's printf family: what Message::set and make_error use
/// where FLATRATE_NO_PRINTF is defined (the firmware build, docs/embedded.md: newlib's printf
/// is about 3 KB of code with malloc behind it, and its integer-only nano variant prints no
/// %g at all). Conversions: d i u x c s % with the length modifiers hh h l ll z j t and a
/// precision (a number or '*'); flags and a width are read and ignored (no message uses
/// them). e f g of a double argument are computed in float, the arithmetic of a
/// single-precision FPU: printf's form, up to 6 significant digits within one unit of the
/// last (the decimal scaling rounds), a 7th within a few, magnitudes beyond float's range as
/// inf or 0. Integers and texts are exactly printf's (tests/core/status_test.cpp compares).
class Formatter {
 public:
  Formatter(char* out, int capacity) : out_(out), capacity_(capacity) {
    if (capacity_ > 0) out_[0] = '\0';
  }

  FLATRATE_COLD void run(const char* f, va_list args) {
    while (*f != '\0') {
      if (*f != '%') {
        put(*f++);
        continue;
      }
      ++f;
      // flags and a width are read and not applied (flatrate's messages use none)
      while (*f == '-' || *f == '0' || *f == '#' || *f == '+' || *f == ' ' || (*f >= '1' && *f <= '9') || *f == '*')
        if (*f++ == '*') (void)va_arg(args, int);
      int precision = -1;
      if (*f == '.') {
        ++f;
        precision = 0;
        if (*f == '*') {
          precision = va_arg(args, int);
          ++f;
        } else {
          while (*f >= '0' && *f <= '9') precision = precision * 10 + (*f++ - '0');
        }
      }
      int length = 0;  // 0 int, 1 long, 2 long long, 3 size_t / ptrdiff_t / intmax_t
      while (*f == 'h' || *f == 'l' || *f == 'z' || *f == 'j' || *f == 't') {
        if (*f == 'l') length = length == 1 ? 2 : 1;
        else if (*f != 'h') length = 3;
        ++f;
      }
      const char c = *f;
      if (c == '\0') break;
      ++f;
      char body[64];  // one converted number (digits, sign, point, exponent)
      int n = 0;
      switch (c) {
        case '%': put('%'); continue;
        case 'c': put(static_cast<char>(va_arg(args, int))); continue;
        case 's': {
          const char* s = va_arg(args, const char*);
          if (s == nullptr) s = "(null)";
          for (int i = 0; s[i] != '\0' && (precision < 0 || i < precision); ++i) put(s[i]);
          continue;
        }
        case 'd': case 'i': {
          long long v = length == 2 ? va_arg(args, long long)
                        : length == 1 ? va_arg(args, long)
                        : length == 3 ? static_cast<long long>(va_arg(args, std::ptrdiff_t))
                                      : va_arg(args, int);
          if (v < 0) body[n++] = '-';
          n = integer(body, n, v < 0 ? 0ull - static_cast<unsigned long long>(v) : static_cast<unsigned long long>(v), 10u,
                      precision);
          break;
        }
        case 'u': case 'x': {
          const unsigned long long u = length == 2 ? va_arg(args, unsigned long long)
                                       : length == 1 ? va_arg(args, unsigned long)
                                       : length == 3 ? static_cast<unsigned long long>(va_arg(args, std::size_t))
                                                     : va_arg(args, unsigned);
          n = integer(body, n, u, c == 'u' ? 10u : 16u, precision);
          break;
        }
        case 'e': case 'f': case 'g':
          n = real(body, static_cast<float>(va_arg(args, double)), c, precision < 0 ? 6 : precision);
          break;
        default:  // another conversion: shown as written, its argument not read
          put('%');
          put(c);
          continue;
      }
      for (int i = 0; i < n; ++i) put(body[i]);
    }
  }

 private:
  void put(char ch) {
    if (n_ < capacity_ - 1) {
      out_[n_++] = ch;
      out_[n_] = '\0';
    }
  }
  // the digits of u (at least `precision` of them; none for 0 with precision 0) at body[n]
  FLATRATE_COLD static int integer(char* body, int n, unsigned long long u, unsigned base, int precision) {
    const char* digits = "0123456789abcdef";
    char reversed[24];
    int k = 0;
    while (u > 0xffffffffull) reversed[k++] = digits[divide(&u, base)];
    for (unsigned v = static_cast<unsigned>(u); v != 0u; v /= base) reversed[k++] = digits[v % base];
    if (precision < 0) precision = 1;
    for (; k < precision && k < 20; ++k) reversed[k] = '0';
    while (k > 0) body[n++] = reversed[--k];
    return n;
  }
  // *u /= base, returning the remainder, in 32-bit divisions (base <= 16): a 32-bit MCU has
  // no 64-bit divide, and libgcc's (__aeabi_uldivmod) is 0.7 KB of code
  static unsigned divide(unsigned long long* u, unsigned base) {
    const unsigned hi = static_cast<unsigned>(*u >> 32), lo = static_cast<unsigned>(*u);
    const unsigned mid = (hi % base) << 16 | lo >> 16;
    const unsigned low = (mid % base) << 16 | (lo & 0xffffu);
    *u = static_cast<unsigned long long>(hi / base) << 32 | (mid / base) << 16 | low / base;
    return low % base;
  }
  // v's decimal digits: `significant` (1..9) of them as an integer, and the exponent of the
  // first, v = d.ddd x 10^exp10 (v > 0 finite). The scaling multiplies by at most six powers
  // of ten (relative error a few 1e-7).
  FLATRATE_COLD static void decimal(float v, int significant, unsigned* out, int* exp10) {
    static constexpr float kUp[6] = {1e1f, 1e2f, 1e4f, 1e8f, 1e16f, 1e32f};
    static constexpr unsigned kPow[10] = {1u, 10u, 100u, 1000u, 10000u, 100000u, 1000000u, 10000000u, 100000000u,
                                          1000000000u};
    int e = 0;
    float m = v;
    if (m >= 10.0f) {
      for (int k = 5; k >= 0; --k)
        if (m >= kUp[k]) {
          m /= kUp[k];
          e += 1 << k;
        }
    } else if (m < 1.0f) {
      for (int k = 5; k >= 0; --k)
        if (m * kUp[k] < 10.0f) {
          m *= kUp[k];
          e -= 1 << k;
        }
    }
    if (m >= 10.0f) {
      m /= 10.0f;
      ++e;
    }
    if (m < 1.0f) {
      m *= 10.0f;
      --e;
    }
    const float scaled = m * static_cast<float>(kPow[significant - 1]);
    unsigned d = static_cast<unsigned>(scaled);
    const float rest = scaled - static_cast<float>(d);
    if (rest > 0.5f || (rest == 0.5f && (d & 1u) != 0u)) ++d;  // a tie to even, as printf's
    if (d >= kPow[significant]) {  // rounded up to the next power of ten
      d = kPow[significant - 1];
      ++e;
    }
    *out = d;
    *exp10 = e;
  }
  // %e %f %g of v into body (at most 52 characters: precisions are capped at 8 decimals and
  // 9 significant digits, and a float's integer part has at most 39 digits)
  FLATRATE_COLD static int real(char* body, float v, char kind, int precision) {
    int n = 0;
    if (std::signbit(v)) {
      body[n++] = '-';
      v = -v;
    }
    if (!(v == v) || v > 3.4028235e38f) {
      const char* t = !(v == v) ? "nan" : "inf";
      for (int i = 0; i < 3; ++i) body[n++] = t[i];
      return n;
    }
    if (precision > 8) precision = 8;
    // v = 0.d (significant digits) x 10^(e + 1): the first digit is that of 10^e
    int significant = 1, e = 0, decimals = precision;
    unsigned d = 0u;
    bool exponential = kind == 'e';
    if (kind == 'g') {
      significant = precision == 0 ? 1 : (precision > 9 ? 9 : precision);
      if (v != 0.0f) decimal(v, significant, &d, &e);
      exponential = e < -4 || e >= significant;
      decimals = exponential ? significant - 1 : significant - 1 - e;
    } else if (kind == 'e') {
      significant = precision + 1 > 9 ? 9 : precision + 1;
      if (v != 0.0f) decimal(v, significant, &d, &e);
    } else if (v != 0.0f) {  // f: the digits down to 10^-precision
      decimal(v, 9, &d, &e);
      significant = e + 1 + precision;
      if (significant < 1) {  // below the last decimal shown: 0, or 1 of it when rounded up
        float scaled = v;
        for (int i = 0; i < precision; ++i) scaled *= 10.0f;
        d = scaled >= 0.5f ? 1u : 0u;
        e = -precision;
        significant = 1;
      } else {
        if (significant > 9) significant = 9;
        decimal(v, significant, &d, &e);  // a rounding up moves e: the digits below are 0
      }
    }
    char s[9];
    for (int i = significant - 1; i >= 0; --i, d /= 10u) s[i] = static_cast<char>('0' + d % 10u);
    const int top = exponential ? 0 : e;  // the position of s[0]
    auto digit = [&](int p) -> char {
      const int i = top - p;
      return i >= 0 && i < significant ? s[i] : '0';
    };
    int last = -decimals;  // the lowest position shown
    if (kind == 'g')
      while (last < 0 && digit(last) == '0') ++last;
    const int first = exponential || e < 0 ? 0 : e;
    for (int p = first; p >= last; --p) {
      if (p == -1) body[n++] = '.';
      body[n++] = digit(p);
    }
    if (exponential) {
      body[n++] = 'e';
      body[n++] = e < 0 ? '-' : '+';
      const int x = e < 0 ? -e : e;
      if (x >= 100) body[n++] = static_cast<char>('0' + x / 100);
      body[n++] = static_cast<char>('0' + x / 10 % 10);
      body[n++] = static_cast<char>('0' + x % 10);
    }
    return n;
  }

  char* out_;
  int capacity_;
  int n_ = 0;
};

/// vsnprintf into out (capacity > 0), or detail::Formatter with FLATRATE_NO_PRINTF.
FLATRATE_COLD inline void format_into(char* out, int capacity, const char* format, va_list args) {
#if defined(FLATRATE_NO_PRINTF)
  Formatter(out, capacity).run(format, args);
#else
  std::vsnprintf(out, static_cast<std::size_t>(capacity), format, args);
#endif
}

}  // namespace detail

/// A fixed-capacity, heap-free text buffer for error messages. Formatting only
/// happens on the error path; the success path leaves it empty.
class Message {
 public:
  static constexpr int kCapacity = 256;

  Message() { text_[0] = '\0'; }

  /// printf-style formatting; the text is truncated to kCapacity - 1 characters. With
  /// FLATRATE_NO_PRINTF by detail::vformat (below) instead of the C library's vsnprintf.
#if defined(__GNUC__)
  __attribute__((format(printf, 2, 3)))
#endif
  void
  set(const char* format, ...) {
    va_list args;
    va_start(args, format);
    detail::format_into(text_, kCapacity, format, args);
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
  FLATRATE_NOINLINE Message& append_digits(unsigned u, unsigned base, int min_digits) {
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

/// A floating-point value as a make_error / Message::set argument for %g: the double of the
/// same value. A float is widened exactly with integer operations on its bits: the implicit
/// promotion of a float passed to `...` is libgcc's __aeabi_f2d on a Cortex-M4F, whose object
/// brings the whole software double addition with it (about 1 KB of code in a float firmware
/// that does no double arithmetic; docs/embedded.md). tests/core/status_test.cpp compares it
/// with the cast.
inline double message_arg(double v) { return v; }
inline double message_arg(float v) {
  std::uint32_t f;
  std::memcpy(&f, &v, sizeof f);
  const std::uint64_t sign = static_cast<std::uint64_t>(f >> 31) << 63;
  const std::uint32_t e = (f >> 23) & 0xffu;
  std::uint64_t m = f & 0x7fffffu;
  std::uint64_t bits;
  if (e == 0xffu) {  // infinity, NaN (its payload kept in the top bits)
    bits = sign | (0x7ffull << 52) | (m << 29);
  } else if (e != 0u) {  // normal: rebias the exponent (127 -> 1023)
    bits = sign | (static_cast<std::uint64_t>(e + 896u) << 52) | (m << 29);
  } else if (m == 0u) {  // +-0
    bits = sign;
  } else {  // subnormal float m 2^-149: normal in double, its leading bit at position p
    int p = 22;
    while (((m >> p) & 1u) == 0u) --p;
    bits = sign | (static_cast<std::uint64_t>(p - 149 + 1023) << 52) | ((m << (52 - p)) & ((1ull << 52) - 1u));
  }
  double d;
  std::memcpy(&d, &bits, sizeof d);
  return d;
}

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
  detail::format_into(buffer, static_cast<int>(sizeof(buffer)), format, args);
  va_end(args);
  e.message.assign(buffer);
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
