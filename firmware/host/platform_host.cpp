// flatrate firmware replay — the host's platform (platform.hpp): stdout, no cost counter.
#include <cstdio>
#include <cstdlib>

#include "platform.hpp"

extern "C" void fw_print_host_sizes();

namespace fw {

void out_write(const char* s, int n) { std::fwrite(s, 1, static_cast<std::size_t>(n), stdout); }
void out_flush() { std::fflush(stdout); }
void finish(int code) {
  out_flush();
  std::exit(code);
}
std::uint32_t counter_now() { return 0; }
// The host prints its own sizes once, before the replay (H line; not compared).
namespace {
struct PrintSizes {
  PrintSizes() { fw_print_host_sizes(); }
} print_sizes;
}  // namespace
std::uint32_t counter_elapsed(std::uint32_t a, std::uint32_t b) { return a - b; }
std::uint32_t counter_calibrate(std::uint32_t) { return 0; }
bool counter_available() { return false; }
std::uint32_t stack_high_water() { return 0; }
std::uint32_t heap_high_water() { return 0; }

}  // namespace fw
