// flatrate firmware replay — minimal text output without printf (no heap, no locale, no double,
// no 64-bit division).
#pragma once

#include <cstdint>
#include <cstring>

#include "platform.hpp"

namespace fw {

inline void put(const char* s) { out_write(s, static_cast<int>(std::strlen(s))); }

// v /= 10, returning the remainder, in 32-bit divisions (libgcc's 64-bit one is 0.7 KB of code)
inline unsigned divide_by_10(std::uint64_t* v) {
  const std::uint32_t hi = static_cast<std::uint32_t>(*v >> 32), lo = static_cast<std::uint32_t>(*v);
  const std::uint32_t mid = (hi % 10u) << 16 | lo >> 16;
  const std::uint32_t low = (mid % 10u) << 16 | (lo & 0xffffu);
  *v = static_cast<std::uint64_t>(hi / 10u) << 32 | (mid / 10u) << 16 | low / 10u;
  return low % 10u;
}

inline void put_u64(std::uint64_t v) {
  char b[24];
  int n = 0;
  do {
    b[n++] = static_cast<char>('0' + divide_by_10(&v));
  } while (v != 0u);
  char r[24];
  for (int i = 0; i < n; ++i) r[i] = b[n - 1 - i];
  out_write(r, n);
}

inline void put_i64(std::int64_t v) {
  if (v < 0) {
    put("-");
    put_u64(static_cast<std::uint64_t>(-(v + 1)) + 1u);
  } else {
    put_u64(static_cast<std::uint64_t>(v));
  }
}

inline void put_hex(std::uint32_t v) {
  char b[8];
  for (int i = 0; i < 8; ++i) b[i] = "0123456789abcdef"[(v >> (28 - 4 * i)) & 0xFu];
  out_write(b, 8);
}

/// A float by its bit pattern (exact, and comparable in ulps by the checking script).
inline void put_bits(float f) {
  std::uint32_t u;
  std::memcpy(&u, &f, 4);
  put_hex(u);
}

}  // namespace fw
