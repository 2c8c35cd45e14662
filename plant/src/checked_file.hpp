// flatrate — internal to the flight runner: closing a log file whose every write was checked
// (FlightLog, SensorLogWriter). A failed write, flush or close is an error naming the file,
// never a silently truncated log.
#pragma once

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <string>

#include "flatrate/status.hpp"

namespace flatrate {
namespace plant {

/// Flush and close *file (set to nullptr); kIoError "writing <what> '<path>' failed (...): the
/// log is incomplete" when `failed` (an earlier write failed) or the stream, the flush or the
/// close reports an error. Nothing to do when *file is nullptr.
inline Error close_checked_file(std::FILE** file, bool failed, const std::string& path, const char* what) {
  if (*file == nullptr) return ok_error();
  const bool write_error = failed || std::ferror(*file) != 0;
  const int flush = std::fflush(*file);
  const int err = errno;
  const int closed = std::fclose(*file);
  *file = nullptr;
  if (write_error || flush != 0 || closed != 0)
    return make_error(Status::kIoError, "writing %s '%s' failed (%s): the log is incomplete", what, path.c_str(),
                      std::strerror(err != 0 ? err : EIO));
  return ok_error();
}

}  // namespace plant
}  // namespace flatrate
