// flatrate — a trace of the ground truth, one row per tick, every number exact (C99 hex
// floats, "%a"): two runs are the same flight iff their traces are equal byte for byte.
// flatrate-fly and flatrate-sim write it (--truth FILE); the lockstep tests compare them.
// Columns: t, p_W (3), v_W (3), q_WB (w, x, y, z), w_B (3), a_W (3).
#pragma once

#include <cstdio>
#include <memory>
#include <string>

#include "flatrate/plant/multirotor_plant.hpp"
#include "flatrate/status.hpp"

namespace flatrate {
namespace plant {

class TextBuffer;  // plant/src/text_buffer.hpp

/// Writes the truth trace; every write checked (close() reports a failure).
class TruthTrace {
 public:
  TruthTrace();
  TruthTrace(const TruthTrace&) = delete;
  TruthTrace& operator=(const TruthTrace&) = delete;
  ~TruthTrace();
  /// Create the file; kIoError (path and reason) when it cannot be.
  Error open(const std::string& path);
  /// One row (nothing when not open).
  void write(const GroundTruth& truth);
  /// Flush and close; kIoError when any write failed. Fine when never opened.
  Error close();

 private:
  std::FILE* file_ = nullptr;
  std::string path_;
  bool failed_ = false;
  std::unique_ptr<TextBuffer> text_;  // rows not yet written (a block at a time)
};

}  // namespace plant
}  // namespace flatrate
