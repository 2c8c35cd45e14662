// The two reusable mechanisms of src/c_api_internal.hpp, on types of this test, as a new
// handle type or a struct with a field appended in a later ABI version would use them:
// struct sizes between the first published size and the current one, and live-handle
// checks. The library's own structs and handles are covered by c_api_bad_input_test.c.
#include "c_api_internal.hpp"

#include <gtest/gtest.h>

#include <cstring>
#include <memory>
#include <string>
#include <thread>
#include <vector>

// Version 1 of a C struct, and version 2 with one field appended (what a later ABI does).
struct demo_options_v1 {
  uint64_t struct_size;
  double gain;
  int32_t mode;
  int32_t reserved;
};
struct demo_options {  // the current layout = v1 + `limit`
  uint64_t struct_size;
  double gain;
  int32_t mode;
  int32_t reserved;
  double limit;  // appended in "version 2"; default 7
};
struct demo_handle;  // as flatrate.h declares an opaque handle

namespace flatrate {
namespace c_api {
FLATRATE_C_STRUCT(demo_options, sizeof(demo_options_v1));
}  // namespace c_api
}  // namespace flatrate

struct demo_handle : flatrate::c_api::Handle<demo_handle> {
  int value = 42;
};
struct other_handle : flatrate::c_api::Handle<other_handle> {
  double x = 1;
};

namespace capi = flatrate::c_api;

namespace {

demo_options defaults() {
  demo_options d{};
  d.struct_size = sizeof d;
  d.gain = 1;
  d.mode = 2;
  d.limit = 7;
  return d;
}

TEST(CApiStructSize, AcceptsEverySizeFromTheFirstToTheCurrent) {
  demo_options o = defaults();
  EXPECT_EQ(capi::check_struct("f", &o), 0);
  o.struct_size = sizeof(demo_options_v1);
  EXPECT_EQ(capi::check_struct("f", &o), 0);
  for (uint64_t bad : {uint64_t{0}, uint64_t{8}, uint64_t{sizeof(demo_options_v1) - 8}, uint64_t{sizeof(demo_options) + 8},
                       uint64_t{sizeof(demo_options_v1) + 1}, uint64_t{~0ull}}) {
    o.struct_size = bad;
    EXPECT_EQ(capi::check_struct("demo_fn", &o), static_cast<int>(flatrate::Status::kInvalidArgument)) << bad;
    const std::string m = capi::last_error();
    EXPECT_NE(m.find("demo_fn: demo_options.struct_size is " + std::to_string(bad)), std::string::npos) << m;
    EXPECT_NE(m.find("accepts 24..32"), std::string::npos) << m;
  }
}

TEST(CApiStructSize, AShorterInputStructTakesDefaultsForTheFieldsItLacks) {
  // A caller built against version 1: its struct ends before `limit`, and the bytes after
  // it in memory belong to someone else (here: a canary that must not be read as limit).
  struct {
    demo_options_v1 v1;
    double canary;
  } caller{};
  caller.v1.struct_size = sizeof(demo_options_v1);
  caller.v1.gain = 3.5;
  caller.v1.mode = 9;
  caller.canary = -1234;
  const demo_options* as_current = reinterpret_cast<const demo_options*>(&caller.v1);
  ASSERT_EQ(capi::check_struct("f", as_current), 0);
  const demo_options o = capi::read_struct(*as_current, defaults());
  EXPECT_EQ(o.gain, 3.5);
  EXPECT_EQ(o.mode, 9);
  EXPECT_EQ(o.limit, 7);  // the default, not the canary
  EXPECT_EQ(o.struct_size, sizeof(demo_options));
  // A current caller's value is read.
  demo_options full = defaults();
  full.limit = 0.25;
  EXPECT_EQ(capi::read_struct(full, defaults()).limit, 0.25);
}

TEST(CApiStructSize, AShorterOutputStructIsNotWrittenBeyondItsSize) {
  struct {
    demo_options_v1 v1;
    double canary;
  } caller{};
  caller.v1.struct_size = sizeof(demo_options_v1);
  caller.canary = -1234;
  demo_options result = defaults();
  result.gain = 11;
  result.limit = 99;
  capi::write_struct(reinterpret_cast<demo_options*>(&caller.v1), result);
  EXPECT_EQ(caller.v1.gain, 11);
  EXPECT_EQ(caller.v1.mode, 2);
  EXPECT_EQ(caller.v1.struct_size, sizeof(demo_options_v1));  // the caller's size is kept
  EXPECT_EQ(caller.canary, -1234);                            // limit was not written
  demo_options full{};
  full.struct_size = sizeof full;
  capi::write_struct(&full, result);
  EXPECT_EQ(full.limit, 99);
}

TEST(CApiHandles, LiveStaleForgedAndMistyped) {
  demo_handle* h = capi::publish(std::make_unique<demo_handle>());
  EXPECT_TRUE(capi::is_live(h));
  EXPECT_EQ(h->value, 42);
  // Forged: an address that was never published, and memory that looks like anything.
  std::vector<unsigned char> junk(sizeof(demo_handle), 0xab);
  EXPECT_FALSE(capi::is_live(reinterpret_cast<const demo_handle*>(junk.data())));
  EXPECT_FALSE(capi::is_live(reinterpret_cast<const demo_handle*>(std::uintptr_t{0x10})));
  // Mistyped: a live handle of another type is not a live demo_handle.
  other_handle* o = capi::publish(std::make_unique<other_handle>());
  EXPECT_FALSE(capi::is_live(reinterpret_cast<const demo_handle*>(o)));
  EXPECT_EQ(capi::destroy_handle("demo_destroy", "demo_handle", reinterpret_cast<demo_handle*>(o)),
            static_cast<int>(flatrate::Status::kInvalidArgument));
  EXPECT_TRUE(capi::is_live(o));
  // Stale: destroyed once is fine, twice is an error that touches nothing.
  EXPECT_EQ(capi::destroy_handle("demo_destroy", "demo_handle", h), 0);
  EXPECT_FALSE(capi::is_live(h));
  EXPECT_EQ(capi::destroy_handle("demo_destroy", "demo_handle", h), static_cast<int>(flatrate::Status::kInvalidArgument));
  EXPECT_NE(std::string(capi::last_error()).find("demo_destroy: the handle is not a live demo_handle handle"),
            std::string::npos)
      << capi::last_error();
  EXPECT_EQ(capi::destroy_handle<demo_handle>("demo_destroy", "demo_handle", nullptr), 0);
  EXPECT_EQ(capi::destroy_handle("other_destroy", "other_handle", o), 0);
}

TEST(CApiHandles, ACorruptedObjectFailsItsCheckValue) {
  demo_handle* h = capi::publish(std::make_unique<demo_handle>());
  ASSERT_TRUE(capi::is_live(h));
  // A stray write over the start of the object (where Handle<T> keeps the check value).
  unsigned char saved[sizeof(std::uint64_t)];
  std::memcpy(saved, static_cast<void*>(h), sizeof saved);
  std::memset(static_cast<void*>(h), 0, sizeof saved);
  EXPECT_FALSE(capi::is_live(h));
  std::memcpy(static_cast<void*>(h), saved, sizeof saved);
  EXPECT_TRUE(capi::is_live(h));
  EXPECT_EQ(capi::destroy_handle("demo_destroy", "demo_handle", h), 0);
}

TEST(CApiHandles, ConcurrentLookupsAndPublishes) {
  // Lookups from several threads while others publish and destroy handles of the type.
  demo_handle* keep = capi::publish(std::make_unique<demo_handle>());
  std::vector<std::thread> threads;
  int bad[4] = {0, 0, 0, 0};
  for (int t = 0; t < 4; ++t)
    threads.emplace_back([t, keep, &bad] {
      for (int i = 0; i < 2000; ++i) {
        if (t % 2 == 0) {
          if (!capi::is_live(keep)) ++bad[t];
        } else {
          demo_handle* h = capi::publish(std::make_unique<demo_handle>());
          if (!capi::is_live(h) || capi::destroy_handle("d", "demo_handle", h) != 0) ++bad[t];
        }
      }
    });
  for (std::thread& th : threads) th.join();
  for (int b : bad) EXPECT_EQ(b, 0);
  EXPECT_EQ(capi::destroy_handle("d", "demo_handle", keep), 0);
}

}  // namespace
