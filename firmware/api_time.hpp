// flatrate firmware replay — the Autopilot's time type, in one place. Today's API takes double
// seconds; the integer-time API (flatrate::Time, issue 23) takes microseconds. The replay's clock
// is std::int64_t microseconds either way.
#pragma once

#include <cstdint>

namespace fw {

using ApiTime = double;  // [s]
inline ApiTime api_time(std::int64_t us) { return static_cast<double>(us) * 1e-6; }

}  // namespace fw
