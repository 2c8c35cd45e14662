// Test support: counting heap allocations. Global operator new/delete (all forms) are
// replaced and malloc/calloc/realloc/free/aligned_alloc/posix_memalign wrapped at link time
// (link with -Wl,--wrap=malloc,... as tests/control/CMakeLists.txt does); each counts into
// g_heap_calls while g_counting is set. Include in exactly one translation unit per test
// program. The counters are atomics on purpose: GCC knows malloc and free are builtins that
// never call back into user code and may fold a plain static counter's "after - before" to 0.
#pragma once

#include <atomic>
#include <cstddef>
#include <cstdlib>
#include <new>

static std::atomic<bool> g_counting{false};
static std::atomic<long> g_heap_calls{0};

extern "C" {
void* __real_malloc(std::size_t);
void* __real_calloc(std::size_t, std::size_t);
void* __real_realloc(void*, std::size_t);
void __real_free(void*);
void* __real_aligned_alloc(std::size_t, std::size_t);
int __real_posix_memalign(void**, std::size_t, std::size_t);
void* __wrap_malloc(std::size_t n) {
  if (g_counting) ++g_heap_calls;
  return __real_malloc(n);
}
void* __wrap_calloc(std::size_t n, std::size_t m) {
  if (g_counting) ++g_heap_calls;
  return __real_calloc(n, m);
}
void* __wrap_realloc(void* p, std::size_t n) {
  if (g_counting) ++g_heap_calls;
  return __real_realloc(p, n);
}
void __wrap_free(void* p) {
  if (g_counting && p != nullptr) ++g_heap_calls;
  __real_free(p);
}
void* __wrap_aligned_alloc(std::size_t a, std::size_t n) {
  if (g_counting) ++g_heap_calls;
  return __real_aligned_alloc(a, n);
}
int __wrap_posix_memalign(void** p, std::size_t a, std::size_t n) {
  if (g_counting) ++g_heap_calls;
  return __real_posix_memalign(p, a, n);
}
}  // extern "C"

// Replaced global allocation functions (all forms), counting while g_counting is set.
static void* counted_alloc(std::size_t n) {
  if (g_counting) ++g_heap_calls;
  void* p = __real_malloc(n == 0 ? 1 : n);
  if (p == nullptr) std::abort();
  return p;
}
static void* counted_aligned(std::size_t n, std::size_t a) {
  if (g_counting) ++g_heap_calls;
  void* p = nullptr;
  if (__real_posix_memalign(&p, a < sizeof(void*) ? sizeof(void*) : a, n == 0 ? 1 : n) != 0) std::abort();
  return p;
}
static void counted_free(void* p) {
  if (g_counting && p != nullptr) ++g_heap_calls;
  __real_free(p);
}
void* operator new(std::size_t n) { return counted_alloc(n); }
void* operator new[](std::size_t n) { return counted_alloc(n); }
void* operator new(std::size_t n, const std::nothrow_t&) noexcept { return counted_alloc(n); }
void* operator new[](std::size_t n, const std::nothrow_t&) noexcept { return counted_alloc(n); }
void* operator new(std::size_t n, std::align_val_t a) { return counted_aligned(n, static_cast<std::size_t>(a)); }
void* operator new[](std::size_t n, std::align_val_t a) { return counted_aligned(n, static_cast<std::size_t>(a)); }
void operator delete(void* p) noexcept { counted_free(p); }
void operator delete[](void* p) noexcept { counted_free(p); }
void operator delete(void* p, std::size_t) noexcept { counted_free(p); }
void operator delete[](void* p, std::size_t) noexcept { counted_free(p); }
void operator delete(void* p, std::align_val_t) noexcept { counted_free(p); }
void operator delete[](void* p, std::align_val_t) noexcept { counted_free(p); }
void operator delete(void* p, std::size_t, std::align_val_t) noexcept { counted_free(p); }
void operator delete[](void* p, std::size_t, std::align_val_t) noexcept { counted_free(p); }
