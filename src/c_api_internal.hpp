// Internal helpers shared by the C ABI's translation units (src/ and plant/). Not installed.
//
// Two mechanisms every entry point uses (docs/c_api.md, "Handles" and "Struct sizes"):
//
//  * Handles. A handle type derives from Handle<T>, is handed to the caller with
//    publish() and released with destroy_handle(); every entry point that takes one checks
//    it with FLATRATE_C_REQUIRE_HANDLE before touching it. The library keeps a registry of
//    the live handles of each type, so a stale (destroyed) or forged pointer is reported
//    as FLATRATE_INVALID_ARGUMENT without ever being dereferenced, and a handle of one
//    type passed as another is rejected too; the check value inside the object (the
//    type's tag mixed with the object's address, wiped on destruction) catches an object
//    overwritten by a stray write. Not detectable: a destroyed handle whose address the
//    allocator has reused for a new handle of the same type.
//
//  * Struct sizes. Each C struct has its first published size recorded with
//    FLATRATE_C_STRUCT(type, first_size). A caller's struct_size is accepted when it lies
//    between that and sizeof(type) (a caller built against an earlier header whose
//    struct lacked fields appended later); input structs are read with read_struct()
//    (missing fields keep their defaults), output structs written with write_struct()
//    (bytes beyond the caller's struct_size are not written).
#pragma once

#include <cstdint>
#include <cstring>
#include <exception>
#include <memory>
#include <mutex>
#include <shared_mutex>
#include <type_traits>
#include <unordered_set>

#include "flatrate/flatrate.h"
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

/// Check a caller-set struct_size: accepted when first <= given <= current and a multiple
/// of 8 (every struct starts with a uint64_t). Returns 0, or reports INVALID_ARGUMENT
/// naming the struct and the accepted range.
int check_size(const char* function, const char* type, std::uint64_t given, std::uint64_t first,
               std::uint64_t current);

/// INVALID_ARGUMENT "<function>: <what> is not a live <type> handle (destroyed already, or
/// not made by this library)".
int invalid_handle(const char* function, const char* what, const char* type);

// --- struct sizes ---------------------------------------------------------------------------

/// Name and first published size of a C ABI struct (specialized by FLATRATE_C_STRUCT).
template <class T>
struct StructInfo;

/// Record a struct's name and its first published size [bytes]. When a field is appended
/// in a later version, `first_size` stays: it is what callers of the first version pass.
#define FLATRATE_C_STRUCT(T, first)                                                        \
  template <>                                                                              \
  struct StructInfo<T> {                                                                   \
    static constexpr const char* name = #T;                                                \
    static constexpr std::uint64_t first_size = (first);                                   \
    static_assert((first) >= sizeof(std::uint64_t) && (first) <= sizeof(T), #T ": first size"); \
  }

/// 0 when p->struct_size is one this library accepts for T, else the reported error.
template <class T>
int check_struct(const char* function, const T* p) {
  return check_size(function, StructInfo<T>::name, p->struct_size, StructInfo<T>::first_size, sizeof(T));
}

/// A caller's input struct (already checked) completed to the current layout: the
/// caller's struct_size bytes over `defaults`, so fields the caller's version did not have
/// keep their defaults. The result's struct_size is sizeof(T).
template <class T>
T read_struct(const T& given, T defaults) {
  static_assert(std::is_trivially_copyable<T>::value, "C ABI structs are plain data");
  std::memcpy(static_cast<void*>(&defaults), static_cast<const void*>(&given),
              static_cast<std::size_t>(given.struct_size));
  defaults.struct_size = sizeof(T);
  return defaults;
}

/// Write `value` into a caller's output struct (already checked): only its struct_size
/// bytes, which keep the caller's struct_size.
template <class T>
void write_struct(T* out, T value) {
  static_assert(std::is_trivially_copyable<T>::value, "C ABI structs are plain data");
  value.struct_size = out->struct_size;
  std::memcpy(static_cast<void*>(out), static_cast<const void*>(&value), static_cast<std::size_t>(out->struct_size));
}

// ABI 0.1: the first published sizes of flatrate.h's structs, which today are their
// sizes (the static_asserts in c_api.cpp pin them; when a field is appended, sizeof
// grows and these numbers stay).
FLATRATE_C_STRUCT(flatrate_plan_options, 80);
FLATRATE_C_STRUCT(flatrate_trajectory_info, 88);
FLATRATE_C_STRUCT(flatrate_sample, 152);
FLATRATE_C_STRUCT(flatrate_vehicle_info, 136);
FLATRATE_C_STRUCT(flatrate_rotor, 112);
FLATRATE_C_STRUCT(flatrate_allocation, 56);
FLATRATE_C_STRUCT(flatrate_controller_options, 104);
FLATRATE_C_STRUCT(flatrate_reference, 152);
FLATRATE_C_STRUCT(flatrate_state, 136);
FLATRATE_C_STRUCT(flatrate_command, 256);
// flatrate_gains grew in the middle of flatrate_autopilot_options (accel_k_i, se3_k_i, issue
// 11): the earlier 272- and 304-byte layouts cannot be read field by field, so they are
// refused (a clear struct_size error) instead of misread; the first size starts over.
FLATRATE_C_STRUCT(flatrate_autopilot_options, 320);
FLATRATE_C_STRUCT(flatrate_autopilot_output, 552);

// --- handles --------------------------------------------------------------------------------

/// Base of every C ABI handle type T (`struct flatrate_x : c_api::Handle<flatrate_x>`):
/// holds the check value. Objects are registered by publish(), not by construction.
template <class T>
class Handle {
 public:
  Handle() noexcept : check_(expected_check()) {}
  Handle(const Handle&) noexcept : check_(expected_check()) {}
  Handle& operator=(const Handle&) noexcept { return *this; }
  ~Handle() { check_ = 0; }

  /// True while the object is intact: its check value matches its type and address.
  bool check_ok() const noexcept { return check_ == expected_check(); }

 private:
  // The type's tag (the address of a per-type static) mixed with the object's address.
  std::uint64_t expected_check() const noexcept {
    static const char tag = 0;
    const auto a = static_cast<std::uint64_t>(reinterpret_cast<std::uintptr_t>(this));
    const auto t = static_cast<std::uint64_t>(reinterpret_cast<std::uintptr_t>(&tag));
    return (a ^ (t * 0x9E3779B97F4A7C15ull)) ^ 0xF1A7F1A7C0DEC0DEull;
  }
  std::uint64_t check_;
};

/// The live handles of type T in this library. Lookups share a lock (a trajectory may be
/// sampled from several threads at once); publish and withdraw take it exclusively.
template <class T>
class HandleRegistry {
 public:
  static HandleRegistry& instance() {
    static HandleRegistry registry;  // never destroyed before handles: function-local static
    return registry;
  }
  void insert(const T* p) {
    std::unique_lock<std::shared_mutex> lock(mutex_);
    live_.insert(p);
  }
  /// True when p is a live handle of type T (p is not dereferenced unless it is live).
  bool live(const T* p) const {
    std::shared_lock<std::shared_mutex> lock(mutex_);
    return live_.count(p) != 0 && static_cast<const Handle<T>*>(p)->check_ok();
  }
  /// Remove p; false when it was not live.
  bool erase(const T* p) {
    std::unique_lock<std::shared_mutex> lock(mutex_);
    return live_.erase(p) != 0;
  }

 private:
  mutable std::shared_mutex mutex_;
  std::unordered_set<const T*> live_;
};

/// Hand a new object to the caller: register it and release ownership.
template <class T>
T* publish(std::unique_ptr<T> object) {
  static_assert(std::is_base_of<Handle<T>, T>::value, "a handle type derives from c_api::Handle<T>");
  HandleRegistry<T>::instance().insert(object.get());
  return object.release();
}

/// True when p is a live handle of type T.
template <class T>
bool is_live(const T* p) {
  return HandleRegistry<T>::instance().live(p);
}

/// flatrate_x_destroy: NULL is OK; a live handle is unregistered and deleted; anything
/// else (destroyed twice, forged) is INVALID_ARGUMENT and is not touched.
template <class T>
int destroy_handle(const char* function, const char* type, T* p) {
  if (p == nullptr) return report(Status::kOk, "");
  if (!HandleRegistry<T>::instance().erase(p)) return invalid_handle(function, "the handle", type);
  delete p;
  return report(Status::kOk, "");
}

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

/// NULL check, then the struct_size check of a struct pointer.
#define FLATRATE_C_REQUIRE_STRUCT(fn, p)                                   \
  do {                                                                     \
    if ((p) == nullptr) return ::flatrate::c_api::null_argument(fn, #p);   \
    const int rc_ = ::flatrate::c_api::check_struct(fn, p);                \
    if (rc_ != 0) return rc_;                                              \
  } while (0)

/// NULL check, then the live-handle check (never dereferences a stale or forged pointer).
#define FLATRATE_C_REQUIRE_HANDLE(fn, p)                                                            \
  do {                                                                                              \
    if ((p) == nullptr) return ::flatrate::c_api::null_argument(fn, #p);                            \
    if (!::flatrate::c_api::is_live(p))                                                             \
      return ::flatrate::c_api::invalid_handle(fn, #p,                                              \
                                               ::flatrate::c_api::handle_type_name(p));             \
  } while (0)

namespace flatrate {
namespace c_api {
/// The C type name of a handle, for messages (overloaded per handle type).
inline const char* handle_type_name(const flatrate_trajectory*) { return "flatrate_trajectory"; }
inline const char* handle_type_name(const flatrate_vehicle*) { return "flatrate_vehicle"; }
inline const char* handle_type_name(const flatrate_controller*) { return "flatrate_controller"; }
inline const char* handle_type_name(const flatrate_autopilot*) { return "flatrate_autopilot"; }
}  // namespace c_api
}  // namespace flatrate
