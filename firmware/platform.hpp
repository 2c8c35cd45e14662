// flatrate firmware replay — what the replay needs from the machine it runs on (issue 23 part 7).
// Two implementations: target/platform_m4.cpp (Cortex-M4F, qemu mps2-an386: semihosting and
// SysTick) and host/platform_host.cpp (stdout, no counter). Nothing here allocates.
#pragma once

#include <cstdint>

namespace fw {

/// Append text to the output (buffered; flushed by flush() and when full).
void out_write(const char* s, int n);
void out_flush();
/// End the program with an exit status (0 success).
[[noreturn]] void finish(int code);

/// A free-running counter for cost measurements. On the target it counts SysTick ticks,
/// which under qemu -icount shift=0 are a fixed number of instructions (counter_calibrate());
/// on the host it is 0 (costs are measured with callgrind there).
std::uint32_t counter_now();
/// Counter ticks elapsed from a to b (handles the target's 24-bit down-counter).
std::uint32_t counter_elapsed(std::uint32_t a, std::uint32_t b);
/// Run a loop of `iterations` x 2 instructions between two counter reads and return the ticks;
/// 0 on the host. Calibrates instructions per tick.
std::uint32_t counter_calibrate(std::uint32_t iterations);
/// True when counter_now() measures something (the target).
bool counter_available();

/// Stack bytes used so far (painted-stack high-water mark; 0 when unknown) and heap bytes
/// handed out by _sbrk (0 on the host: not tracked there).
std::uint32_t stack_high_water();
std::uint32_t heap_high_water();

}  // namespace fw
