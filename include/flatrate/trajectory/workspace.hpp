// flatrate — storage that the fixed-time solves keep between calls (issue 25, part 3; STYLE.md:
// a model and its workspace are separate, as Pinocchio's Model and Data).
#pragma once

#include <cstddef>
#include <new>
#include <type_traits>
#include <vector>

namespace flatrate {
namespace trajectory {

/// Reusable storage of the reduced solve's fast path (reduced.hpp): its per-vertex blocks,
/// 320 bytes per vertex at N = 7 (shared order S = 3). The storage only grows: after the first
/// solve of a given size, a solve with this workspace into the same SolveResult allocates
/// nothing and touches no fresh page (bench/README.md, issue 25 part 3). The precise fallback
/// and the general banded KKT (solve_kkt) keep their own storage and still allocate.
/// One workspace per thread: a solve writes into it.
class SolveWorkspace {
 public:
  /// Storage for n objects of type V, valid until the next call. V must be trivially
  /// destructible, with an alignment of at most 16 bytes; its default constructor runs on
  /// every element (the fast path's ReducedVertex has an empty one).
  /// Slot 1 is a second, independent buffer (the double-double refinement's unknowns).
  template <class V, int Slot = 0>
  V* storage(std::size_t n) {
    static_assert(Slot == 0 || Slot == 1, "SolveWorkspace: slots 0 and 1");
    std::vector<Chunk>& buf = bufs_[Slot];
    static_assert(alignof(V) <= alignof(Chunk), "SolveWorkspace: alignment above 16 bytes");
    static_assert(std::is_trivially_destructible<V>::value, "SolveWorkspace: V is never destroyed");
    const std::size_t chunks = (n * sizeof(V) + sizeof(Chunk) - 1) / sizeof(Chunk);
    if (buf.size() < chunks) buf.resize(chunks);
    V* p = reinterpret_cast<V*>(buf.data());
    for (std::size_t i = 0; i < n; ++i) ::new (static_cast<void*>(p + i)) V;
    return p;
  }
  /// Bytes held.
  std::size_t capacity_bytes() const { return (bufs_[0].size() + bufs_[1].size()) * sizeof(Chunk); }
  /// Gives the storage back.
  void release() {
    std::vector<Chunk>().swap(bufs_[0]);
    std::vector<Chunk>().swap(bufs_[1]);
  }

 private:
  struct alignas(16) Chunk {
    unsigned char bytes[16];
  };
  std::vector<Chunk> bufs_[2];
};

}  // namespace trajectory
}  // namespace flatrate
