// flatrate — internal to the flight runner: the CSV flight log (columns in docs/flight.md).
// Every write is checked: a full disk or a file-size limit is an error, never a silently
// truncated log.
#pragma once

#include <cstdio>
#include <string>

#include "flatrate/autopilot/autopilot.hpp"
#include "flatrate/plant/multirotor_plant.hpp"
#include "flatrate/status.hpp"
#include "text_buffer.hpp"

namespace flatrate {
namespace plant {

class FlightLog {
 public:
  FlightLog() = default;
  FlightLog(const FlightLog&) = delete;
  FlightLog& operator=(const FlightLog&) = delete;
  ~FlightLog();

  /// Create the file and write the header for `num_rotors` rotors.
  Error open(const std::string& path, int num_rotors);
  bool is_open() const { return file_ != nullptr; }

  /// One row: truth, the autopilot's output (estimate, reference, commands) and the rotor speeds.
  void write(const GroundTruth& truth, bool measured, bool pose_used, const AutopilotOutput<double>& out);

  /// Flush and close; kIoError when any write failed (the path and errno's text in the message).
  Error close();

 private:
  std::FILE* file_ = nullptr;
  std::string path_;
  int num_rotors_ = 0;
  bool failed_ = false;
  TextBuffer text_;  // rows not yet written (a block at a time)
};

}  // namespace plant
}  // namespace flatrate
