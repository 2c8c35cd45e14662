// flatrate firmware replay — Cortex-M4F: the C library's string functions the program calls,
// as plain byte loops. newlib-nano's are the speed-tuned assembly ones (strcmp-armv7.S: 732 B,
// strlen-armv7.S: 220 B); here they run only at configuration time (the gain and outer-loop
// names of ControlChainOptions::validate) and in the replay's printing, where size counts and
// speed does not. This file is compiled with -fno-builtin and
// -fno-tree-loop-distribute-patterns (CMakeLists.txt), so the loops stay loops and never call
// themselves. The host build uses its C library's.
#include <cstddef>

extern "C" {

int strcmp(const char* a, const char* b) {
  const unsigned char* x = reinterpret_cast<const unsigned char*>(a);
  const unsigned char* y = reinterpret_cast<const unsigned char*>(b);
  while (*x != 0 && *x == *y) {
    ++x;
    ++y;
  }
  return static_cast<int>(*x) - static_cast<int>(*y);
}

std::size_t strlen(const char* s) {
  const char* p = s;
  while (*p != 0) ++p;
  return static_cast<std::size_t>(p - s);
}

}  // extern "C"
