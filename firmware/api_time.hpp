// flatrate firmware replay — the Autopilot's time type, in one place. The replay's clock is
// std::int64_t microseconds. The API took double seconds until issue 23's integer time
// (flatrate::Time, include/flatrate/time.hpp); CMake looks at autopilot.hpp and defines
// FW_INTEGER_TIME=1 when on_imu takes a Time, so the replay follows whichever the core has.
#pragma once

#include <cstdint>

#if FW_INTEGER_TIME
#include <flatrate/time.hpp>
#endif

namespace fw {

#if FW_INTEGER_TIME
using ApiTime = flatrate::Time;  // [us]
inline ApiTime api_time(std::int64_t us) { return flatrate::micros(us); }
#else
using ApiTime = double;  // [s]
inline ApiTime api_time(std::int64_t us) { return static_cast<double>(us) * 1e-6; }
#endif

}  // namespace fw
