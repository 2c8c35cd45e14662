// flatrate — internal to the flight runner: the text of the logs (FlightLog, SensorLogWriter,
// TruthTrace) formatted with std::to_chars into a block buffer written with one fwrite per
// block. The characters are printf's: to_chars formats "as if by printf in the C locale"
// (C++17 [utility.to.chars]) for "%.Ng" (general, precision N) and "%.Nf" (fixed, N); "%a"
// differs from to_chars' hex form only by the "0x" after the sign, which hex() adds (test
// TextBuffer.MatchesPrintf in tests/flight). printf parses its format and takes the stream's
// lock on every call, and its exact decimal conversion is several times slower (issue 27
// part 7: CSV logging off the hot path).
#pragma once

#include <charconv>
#include <cstdio>
#include <cstring>
#include <vector>

namespace flatrate {
namespace plant {

class TextBuffer {
 public:
  /// Bytes gathered before a block is written.
  static constexpr std::size_t kBlock = std::size_t(1) << 16;

  TextBuffer() : buf_(kBlock + kMaxItem) {}

  /// printf("%.*g", precision, x)
  void general(double x, int precision) { end(std::to_chars(at(), limit(), x, std::chars_format::general, precision)); }
  /// printf("%.*f", precision, x) (only for values whose fixed form fits kMaxItem characters)
  void fixed(double x, int precision) { end(std::to_chars(at(), limit(), x, std::chars_format::fixed, precision)); }
  /// printf("%a", x)
  void hex(double x) {
    char tmp[kMaxItem];
    const std::to_chars_result r = std::to_chars(tmp, tmp + sizeof tmp, x, std::chars_format::hex);
    const char* p = tmp;
    if (*p == '-') put(*p++);
    if (*p >= '0' && *p <= '9') text("0x");  // finite (not inf or nan)
    const std::size_t k = static_cast<std::size_t>(r.ptr - p);
    std::memcpy(at(), p, k);
    n_ += k;
  }
  /// printf("%d") / printf("%u")
  void integer(long long v) { end(std::to_chars(at(), limit(), v)); }
  void put(char c) { buf_[n_++] = c; }
  void text(const char* s) {
    const std::size_t k = std::strlen(s);
    std::memcpy(at(), s, k);
    n_ += k;
  }

  /// Write the gathered text to f when a block is full; call it after every line (a line
  /// must be shorter than kMaxItem). False when the write failed.
  bool flush_if_full(std::FILE* f) { return n_ < kBlock || flush(f); }
  /// Write all the gathered text to f. False when the write failed.
  bool flush(std::FILE* f) {
    const std::size_t k = n_;
    n_ = 0;
    return k == 0 || std::fwrite(buf_.data(), 1, k, f) == k;
  }

  /// Room kept beyond a block: more than the longest line a log writes (a flight log row of
  /// 32 rotors: 139 numbers of at most 24 characters, under 3.4 kB).
  static constexpr std::size_t kMaxItem = 8192;

 private:
  char* at() { return buf_.data() + n_; }
  char* limit() { return buf_.data() + buf_.size(); }
  void end(std::to_chars_result r) {
    if (r.ec == std::errc()) n_ = static_cast<std::size_t>(r.ptr - buf_.data());
  }

  std::vector<char> buf_;
  std::size_t n_ = 0;
};

}  // namespace plant
}  // namespace flatrate
