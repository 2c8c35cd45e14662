// Shared by the fuzz targets (tests/fuzz/): a byte reader over the fuzzer's input and the
// property check that turns a violated invariant into a crash the fuzzer records.
#pragma once

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>

namespace flatrate {
namespace fuzz {

/// A violated property: print it and abort (libFuzzer saves the input as a crash).
#define FLATRATE_FUZZ_CHECK(cond)                                                          \
  do {                                                                                     \
    if (!(cond)) {                                                                         \
      std::fprintf(stderr, "%s:%d: property violated: %s\n", __FILE__, __LINE__, #cond);   \
      std::abort();                                                                        \
    }                                                                                      \
  } while (0)

/// Consumes the input front to back; past the end it yields zeros.
class Bytes {
 public:
  Bytes(const std::uint8_t* data, std::size_t size) : p_(data), n_(size) {}
  std::size_t left() const { return n_; }
  std::uint8_t byte() {
    if (n_ == 0) return 0;
    --n_;
    return *p_++;
  }
  template <class T>
  T raw() {  // the next sizeof(T) bytes as a T (any bit pattern: NaN, inf, subnormal)
    T v;
    unsigned char b[sizeof(T)] = {};
    for (std::size_t i = 0; i < sizeof(T); ++i) b[i] = byte();
    std::memcpy(&v, b, sizeof(T));
    return v;
  }
  /// A double that is usually moderate (the planner and controller have physics to do)
  /// but sometimes any bit pattern.
  double number() {
    const std::uint8_t k = byte();
    if (k < 200) return (static_cast<double>(raw<std::int16_t>()) / 256.0);
    return raw<double>();
  }
  void fill(void* out, std::size_t size) {
    unsigned char* o = static_cast<unsigned char*>(out);
    for (std::size_t i = 0; i < size; ++i) o[i] = byte();
  }

 private:
  const std::uint8_t* p_;
  std::size_t n_;
};

}  // namespace fuzz
}  // namespace flatrate
