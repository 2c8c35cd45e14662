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

int check_size(const char* function, const char* type, std::uint64_t given, std::uint64_t expected) {
  if (given == expected) return 0;
  return fail(Status::kInvalidArgument,
              "%s: %s.struct_size is %llu, this library expects %llu (set it to sizeof, or use the _init "
              "function; header and library versions differ?)",
              function, type, static_cast<unsigned long long>(given), static_cast<unsigned long long>(expected));
}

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
