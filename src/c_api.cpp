// flatrate — the C ABI over the header-only core (include/flatrate/flatrate.h): error
// reporting and version. Trajectories are in c_api_trajectory.cpp, vehicles and
// controllers in c_api_vehicle.cpp. Every entry point catches everything: a C caller
// cannot unwind.
#include "flatrate/flatrate.h"

#include <cstdarg>
#include <cstdio>
#include <string>

#include "c_api_internal.hpp"
#include "flatrate/status.hpp"

namespace flatrate {
namespace c_api {

namespace {
thread_local std::string g_last_error;
}

void set_last_error(const char* message) { g_last_error = message ? message : ""; }
void clear_last_error() { g_last_error.clear(); }
const char* last_error() { return g_last_error.c_str(); }

int report(Status status, const char* message) {
  if (status == Status::kOk)
    clear_last_error();
  else
    set_last_error(message);
  return static_cast<int>(status);
}

int report(const Error& e) { return report(e.status, e.message.c_str()); }

int fail(Status status, const char* format, ...) {
  char buffer[512];
  va_list args;
  va_start(args, format);
  std::vsnprintf(buffer, sizeof(buffer), format, args);
  va_end(args);
  return report(status, buffer);
}

int null_argument(const char* function, const char* what) {
  return fail(Status::kInvalidArgument, "%s: %s is NULL", function, what);
}

int check_size(const char* function, const char* type, std::uint64_t given, std::uint64_t first,
               std::uint64_t current) {
  if (given >= first && given <= current && given % 8 == 0) return 0;
  if (first == current)
    return fail(Status::kInvalidArgument,
                "%s: %s.struct_size is %llu, this library expects %llu (set it to sizeof, or use the _init "
                "function; header and library versions differ?)",
                function, type, static_cast<unsigned long long>(given), static_cast<unsigned long long>(current));
  return fail(Status::kInvalidArgument,
              "%s: %s.struct_size is %llu, this library accepts %llu..%llu in steps of 8 (set it to sizeof, or "
              "use the _init function; a header newer than the library?)",
              function, type, static_cast<unsigned long long>(given), static_cast<unsigned long long>(first),
              static_cast<unsigned long long>(current));
}

int invalid_handle(const char* function, const char* what, const char* type) {
  return fail(Status::kInvalidArgument,
              "%s: %s is not a live %s handle (destroyed already, or not made by this library)", function, what,
              type);
}

// ABI 0.1: every struct's first size is its size. When a field is appended to a struct,
// its line here changes to the new size and its FLATRATE_C_STRUCT entry keeps the old one.
// Appended after ABI 0.1: the position box (plan options) and the position range (info); the
// outer loop, rate_brake_angle and gains of the controller options (issue 23).
static_assert(sizeof(flatrate_plan_options) == 288, "ABI 0.1 + position box + start state (0.5) + vehicle limits (0.6)");
static_assert(sizeof(flatrate_trajectory_info) == 136, "ABI 0.1 + position box");
static_assert(sizeof(flatrate_sample) == StructInfo<flatrate_sample>::first_size + 8, "ABI 0.1 + yaw_acceleration (0.5)");
static_assert(sizeof(flatrate_vehicle_info) == StructInfo<flatrate_vehicle_info>::first_size, "ABI 0.1");
static_assert(sizeof(flatrate_rotor) == StructInfo<flatrate_rotor>::first_size, "ABI 0.1");
static_assert(sizeof(flatrate_allocation) == StructInfo<flatrate_allocation>::first_size, "ABI 0.1");
static_assert(sizeof(flatrate_controller_options) == 304 + sizeof(flatrate_indi_gains) + 4 * sizeof(double),
              "ABI 0.1 + outer loop, rate_brake_angle, gains + INDI gains, accel_filter_hz (0.7) + rotor_drag (0.8)");
static_assert(sizeof(flatrate_reference) == StructInfo<flatrate_reference>::first_size, "ABI 0.1");
static_assert(sizeof(flatrate_state) == StructInfo<flatrate_state>::first_size, "ABI 0.1");
static_assert(sizeof(flatrate_command) == StructInfo<flatrate_command>::first_size, "ABI 0.1");

}  // namespace c_api
}  // namespace flatrate

using flatrate::Status;
namespace capi = flatrate::c_api;

extern "C" {

FLATRATE_API const char* flatrate_version(void) { return FLATRATE_VERSION_STRING; }

FLATRATE_API int flatrate_abi_version(void) { return FLATRATE_ABI_VERSION; }

FLATRATE_API const char* flatrate_last_error(void) { return capi::last_error(); }

FLATRATE_API const char* flatrate_status_name(int status) {
  return flatrate::status_name(static_cast<Status>(status));
}

}  // extern "C"
