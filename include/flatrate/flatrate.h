/* flatrate — the C ABI (library flatrate_c, CMake target flatrate::c).
 *
 * Callable from C, Python (ctypes) or any language with a C FFI. Conventions:
 *  - every function returns an int status: 0 ok, 1 a usable but limited result,
 *    negative an error (the values of flatrate::Status);
 *  - after a failing call, flatrate_last_error() returns a message saying what was
 *    wrong (per thread, valid until the next call on that thread);
 *  - objects are opaque handles created by flatrate_X_create and released by
 *    flatrate_X_destroy; arrays are passed as pointer + length;
 *  - nothing here throws, prints or aborts: every C++ exception is caught at the
 *    boundary and reported as FLATRATE_INTERNAL_ERROR.
 */
#ifndef FLATRATE_FLATRATE_H
#define FLATRATE_FLATRATE_H

#if defined(FLATRATE_C_BUILDING)
#define FLATRATE_API __attribute__((visibility("default")))
#else
#define FLATRATE_API
#endif

#ifdef __cplusplus
extern "C" {
#endif

/* Status codes, equal to flatrate::Status. */
#define FLATRATE_OK 0
#define FLATRATE_LIMITED 1
#define FLATRATE_INVALID_ARGUMENT (-1)
#define FLATRATE_INFEASIBLE (-2)
#define FLATRATE_NOT_CONVERGED (-3)
#define FLATRATE_NUMERICAL_ERROR (-4)
#define FLATRATE_IO_ERROR (-5)
#define FLATRATE_PARSE_ERROR (-6)
#define FLATRATE_NOT_AVAILABLE (-7)
#define FLATRATE_INTERNAL_ERROR (-99)

/* Library version as "MAJOR.MINOR.PATCH" (static storage, never null). */
FLATRATE_API const char* flatrate_version(void);

/* Message of the last failing call on this thread ("" if none; never null). */
FLATRATE_API const char* flatrate_last_error(void);

/* Short name of a status code (static storage, never null). */
FLATRATE_API const char* flatrate_status_name(int status);

#ifdef __cplusplus
} /* extern "C" */
#endif

#endif /* FLATRATE_FLATRATE_H */
