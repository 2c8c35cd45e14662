// flatrate firmware replay — Cortex-M4F start-up: vector table, .data/.bss set-up, FPU enable,
// static constructors, main, and the semihosting exit. The linker scripts (linker/*.ld) provide
// the symbols used here.
#include <cstdint>
#include <cstring>

extern "C" {
extern std::uint32_t __stack_top, __stack_bottom;
extern std::uint32_t __data_load, __data_start, __data_end, __bss_start, __bss_end;
extern void (*__init_array_start[])(void);
extern void (*__init_array_end[])(void);
int main();
void fw_reset_handler();
void fw_fault_handler();
}

namespace fw {
[[noreturn]] void finish(int code);
}

// Stack painting for the high-water mark (platform_m4.cpp reads it).
constexpr std::uint32_t kStackPaint = 0xC0FFEE11u;

// Before .data and .bss exist: no C++ runtime yet, keep to plain loops.
extern "C" __attribute__((used, noreturn)) void fw_reset_handler() {
  // Enable CP10/CP11 (the FPU) with full access: CPACR at 0xE000ED88, bits 20-23.
  volatile std::uint32_t* cpacr = reinterpret_cast<volatile std::uint32_t*>(0xE000ED88u);
  *cpacr = *cpacr | (0xFu << 20);
  __asm volatile("dsb\n isb" ::: "memory");
  std::uint32_t* src = &__data_load;
  for (std::uint32_t* dst = &__data_start; dst < &__data_end;) *dst++ = *src++;
  for (std::uint32_t* dst = &__bss_start; dst < &__bss_end;) *dst++ = 0;
  // Paint the stack below the current frame (256 bytes of margin for this function).
  std::uint32_t sp;
  __asm volatile("mov %0, sp" : "=r"(sp));
  for (std::uint32_t* p = &__stack_bottom; reinterpret_cast<std::uint32_t>(p) < sp - 256; ++p) *p = kStackPaint;
  for (auto* f = __init_array_start; f < __init_array_end; ++f) (*f)();
  fw::finish(main());
}

extern "C" __attribute__((used, noreturn)) void fw_fault_handler() {
  static const char msg[] = "FAULT: hard fault or unexpected exception\n";
  // Semihosting SYS_WRITE0 (0x04), then SYS_EXIT_EXTENDED (0x20) with a failure code.
  register std::uint32_t r0 __asm("r0") = 0x04;
  register const char* r1 __asm("r1") = msg;
  __asm volatile("bkpt 0xab" : : "r"(r0), "r"(r1) : "memory");
  fw::finish(3);
}

// The vector table: initial stack pointer, reset, then the faults (all to one handler).
using Vector = void (*)();
extern "C" __attribute__((section(".vectors"), used)) const Vector fw_vectors[16] = {
    reinterpret_cast<Vector>(&__stack_top),
    fw_reset_handler,
    fw_fault_handler,  // NMI
    fw_fault_handler,  // HardFault
    fw_fault_handler,  // MemManage
    fw_fault_handler,  // BusFault
    fw_fault_handler,  // UsageFault
    nullptr, nullptr, nullptr, nullptr,
    fw_fault_handler,  // SVCall
    fw_fault_handler,  // DebugMonitor
    nullptr,
    fw_fault_handler,  // PendSV
    fw_fault_handler,  // SysTick (its interrupt stays disabled)
};
