// flatrate firmware replay — the target's platform (platform.hpp): ARM semihosting for output
// and exit (qemu -semihosting), SysTick as the cost counter, a bounded _sbrk for the heap.
#include <cerrno>
#include <cstdint>

#include "platform.hpp"

extern "C" {
extern std::uint32_t __stack_bottom, __stack_top, __heap_start, __heap_end;
}

namespace fw {
namespace {

// Semihosting call: operation in r0, argument in r1, result in r0 (ARM semihosting spec v2).
std::uint32_t semihost(std::uint32_t op, const void* arg) {
  register std::uint32_t r0 __asm("r0") = op;
  register const void* r1 __asm("r1") = arg;
  __asm volatile("bkpt 0xab" : "+r"(r0) : "r"(r1) : "memory");
  return r0;
}

constexpr std::uint32_t kSysOpen = 0x01, kSysWrite = 0x05, kSysExitExtended = 0x20;
constexpr std::uint32_t kAdpStoppedApplicationExit = 0x20026;

char buffer[2048];
int used = 0;
int console = -1;

void open_console() {
  static const char tt[] = ":tt";
  const std::uint32_t block[3] = {reinterpret_cast<std::uint32_t>(tt), 4 /* "w" */, 3};
  console = static_cast<int>(semihost(kSysOpen, block));
}

// SysTick registers (ARMv7-M, System Control Space).
volatile std::uint32_t* const kSystCsr = reinterpret_cast<volatile std::uint32_t*>(0xE000E010u);
volatile std::uint32_t* const kSystRvr = reinterpret_cast<volatile std::uint32_t*>(0xE000E014u);
volatile std::uint32_t* const kSystCvr = reinterpret_cast<volatile std::uint32_t*>(0xE000E018u);
bool counter_started = false;

void start_counter() {
  *kSystRvr = 0x00FFFFFFu;
  *kSystCvr = 0;
  *kSystCsr = 0x5u;  // ENABLE | CLKSOURCE (processor clock), no interrupt
  counter_started = true;
}

std::uint8_t* heap_top = nullptr;

}  // namespace

void out_flush() {
  if (used == 0) return;
  if (console < 0) open_console();
  const std::uint32_t block[3] = {static_cast<std::uint32_t>(console), reinterpret_cast<std::uint32_t>(buffer),
                                  static_cast<std::uint32_t>(used)};
  semihost(kSysWrite, block);
  used = 0;
}

void out_write(const char* s, int n) {
  for (int i = 0; i < n; ++i) {
    if (used == static_cast<int>(sizeof buffer)) out_flush();
    buffer[used++] = s[i];
  }
}

void finish(int code) {
  out_flush();
  const std::uint32_t block[2] = {kAdpStoppedApplicationExit, static_cast<std::uint32_t>(code)};
  for (;;) semihost(kSysExitExtended, block);
}

std::uint32_t counter_now() {
  if (!counter_started) start_counter();
  return *kSystCvr;
}

std::uint32_t counter_elapsed(std::uint32_t a, std::uint32_t b) { return (a - b) & 0x00FFFFFFu; }

bool counter_available() { return true; }

std::uint32_t counter_calibrate(std::uint32_t iterations) {
  const std::uint32_t a = counter_now();
  std::uint32_t n = iterations;
  __asm volatile(
      "1: subs %0, %0, #1\n"
      "   bne 1b\n"
      : "+r"(n)
      :
      : "cc");
  const std::uint32_t b = counter_now();
  return counter_elapsed(a, b);
}

std::uint32_t stack_high_water() {
  const std::uint32_t* p = &__stack_bottom;
  while (p < &__stack_top && *p == 0xC0FFEE11u) ++p;
  return static_cast<std::uint32_t>(reinterpret_cast<std::uintptr_t>(&__stack_top) -
                                    reinterpret_cast<std::uintptr_t>(p));
}

std::uint32_t heap_high_water() {
  if (heap_top == nullptr) return 0;
  return static_cast<std::uint32_t>(heap_top - reinterpret_cast<std::uint8_t*>(&__heap_start));
}

}  // namespace fw

// newlib's malloc gets its memory here: a fixed region of the linker script (__heap_start ..
// __heap_end). The static checks report malloc as a violation when it is reachable from the
// autopilot's entry points; the region only lets today's code run so that it can be measured.
extern "C" void* _sbrk(std::ptrdiff_t increment) {
  using fw::heap_top;
  if (heap_top == nullptr) heap_top = reinterpret_cast<std::uint8_t*>(&__heap_start);
  if (heap_top + increment > reinterpret_cast<std::uint8_t*>(&__heap_end) ||
      heap_top + increment < reinterpret_cast<std::uint8_t*>(&__heap_start)) {
    errno = ENOMEM;
    return reinterpret_cast<void*>(-1);
  }
  std::uint8_t* old = heap_top;
  heap_top += increment;
  return old;
}
