// flatrate firmware replay — minimal text output without printf (no heap, no locale, no double).
#pragma once

#include <cstdint>
#include <cstring>

#include "platform.hpp"

namespace fw {

inline void put(const char* s) { out_write(s, static_cast<int>(std::strlen(s))); }

inline void put_u64(std::uint64_t v) {
  char b[24];
  int n = 0;
  do {
    b[n++] = static_cast<char>('0' + v % 10u);
    v /= 10u;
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
