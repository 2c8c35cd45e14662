// Fuzz target: the waypoint CSV reader (include/flatrate/waypoints.hpp). Properties: no
// crash, no sanitizer report; a success has 2+ columns of 3 or 4 finite rows; a failure
// has a parse or invalid-argument status and a message naming the source; asking for
// dims 3 agrees with auto-detection.
#include <cstdint>
#include <string>

#include "flatrate/waypoints.hpp"
#include "fuzz_util.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using flatrate::Status;
  const std::string text(reinterpret_cast<const char*>(data), size);
  Eigen::MatrixXd w;
  const flatrate::Error e = flatrate::parse_waypoints_csv(text, "fuzz.csv", &w);
  if (e.ok()) {
    FLATRATE_FUZZ_CHECK(w.cols() >= 2 && (w.rows() == 3 || w.rows() == 4));
    FLATRATE_FUZZ_CHECK(w.allFinite());
  } else {
    FLATRATE_FUZZ_CHECK(e.status == Status::kParseError || e.status == Status::kInvalidArgument);
    FLATRATE_FUZZ_CHECK(std::string(e.message.c_str()).rfind("fuzz.csv", 0) == 0);
  }
  Eigen::MatrixXd w3;
  const flatrate::Error e3 = flatrate::parse_waypoints_csv(text, "fuzz.csv", &w3, 3);
  if (e.ok() && w.rows() == 3) FLATRATE_FUZZ_CHECK(e3.ok() && w3 == w);
  if (e3.ok()) FLATRATE_FUZZ_CHECK(e.ok() && w.rows() == 3);
  return 0;
}
