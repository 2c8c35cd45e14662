// Internal helpers shared by the C ABI's translation units (src/ and plant/). Not installed.
#pragma once

#include <exception>

#include "flatrate/status.hpp"

namespace flatrate {
namespace c_api {

void set_last_error(const char* message);
void clear_last_error();
const char* last_error();

/// Record the outcome of a call and return its integer status.
int report(Status status, const char* message);
int report(const Error& e);

/// Run `body` (returning int) and turn any C++ exception into FLATRATE_INTERNAL_ERROR.
template <class Body>
int guarded(Body&& body) noexcept {
  try {
    return body();
  } catch (const std::exception& e) {
    return report(Status::kInternalError, e.what());
  } catch (...) {
    return report(Status::kInternalError, "unknown C++ exception");
  }
}

}  // namespace c_api
}  // namespace flatrate
