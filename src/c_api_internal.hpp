// Internal helpers shared by the C ABI's translation units (src/ and plant/). Not installed.
#pragma once

#include <cstdint>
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

/// printf-style report of an error (or a warning).
#if defined(__GNUC__)
__attribute__((format(printf, 2, 3)))
#endif
int fail(Status status, const char* format, ...);

/// INVALID_ARGUMENT "<function>: <what> is NULL".
int null_argument(const char* function, const char* what);

/// Check a caller-set struct_size against the struct the library was built with.
/// Returns 0, or reports INVALID_ARGUMENT naming the struct and both sizes.
int check_size(const char* function, const char* type, std::uint64_t given, std::uint64_t expected);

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

// Early returns for the entry points (each expands to a statement inside guarded()).
#define FLATRATE_C_REQUIRE_PTR(fn, p)                                      \
  do {                                                                     \
    if ((p) == nullptr) return ::flatrate::c_api::null_argument(fn, #p);   \
  } while (0)

#define FLATRATE_C_REQUIRE_SIZE(fn, type, p)                                                     \
  do {                                                                                           \
    const int rc_ = ::flatrate::c_api::check_size(fn, #type, (p)->struct_size, sizeof(type));    \
    if (rc_ != 0) return rc_;                                                                    \
  } while (0)
