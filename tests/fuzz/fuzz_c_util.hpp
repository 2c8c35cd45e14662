// Shared by the C ABI's fuzz targets (fuzz_c_api.cpp, fuzz_autopilot.cpp): the status check
// every call goes through, the one vehicle handle of a run, and fuzzed struct sizes.
#pragma once

#include <cstdint>

#include "flatrate/flatrate.h"
#include "fuzz_util.hpp"

namespace flatrate {
namespace fuzz {

inline bool known_status(int rc) {
  return rc == FLATRATE_OK || rc == FLATRATE_LIMITED || rc == FLATRATE_INVALID_ARGUMENT ||
         rc == FLATRATE_INFEASIBLE || rc == FLATRATE_NOT_CONVERGED || rc == FLATRATE_NUMERICAL_ERROR ||
         rc == FLATRATE_PARSE_ERROR || rc == FLATRATE_IO_ERROR || rc == FLATRATE_NOT_AVAILABLE;
}

/// Every status is a known one, and a non-zero status comes with a message.
inline void check_status(int rc) {
  FLATRATE_FUZZ_CHECK(known_status(rc));
  if (rc != FLATRATE_OK) FLATRATE_FUZZ_CHECK(flatrate_last_error()[0] != '\0');
}

/// One FireFly for the whole run (handles are what callers keep).
inline flatrate_vehicle* vehicle() {
  static flatrate_vehicle* v = [] {
    flatrate_vehicle* p = nullptr;
    FLATRATE_FUZZ_CHECK(flatrate_vehicle_create_firefly(&p) == FLATRATE_OK);
    return p;
  }();
  return v;
}

/// A struct_size: mostly right, sometimes anything.
inline std::uint64_t size_for(Bytes& in, std::uint64_t right) {
  const std::uint8_t k = in.byte();
  if (k < 230) return right;
  if (k < 245) return right - 8 * (k % 4);
  return in.raw<std::uint64_t>();
}

}  // namespace fuzz
}  // namespace flatrate
