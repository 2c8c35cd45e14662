// flatrate — the C ABI over the header-only core (include/flatrate/flatrate.h).
// Every entry point catches everything: a C caller cannot unwind.
#include "flatrate/flatrate.h"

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

}  // namespace c_api
}  // namespace flatrate

using flatrate::Status;
namespace capi = flatrate::c_api;

extern "C" {

FLATRATE_API const char* flatrate_version(void) { return FLATRATE_VERSION_STRING; }

FLATRATE_API const char* flatrate_last_error(void) { return capi::last_error(); }

FLATRATE_API const char* flatrate_status_name(int status) {
  return flatrate::status_name(static_cast<Status>(status));
}

}  // extern "C"
