// flatrate — the exact truth trace (truth_trace.hpp).
#include "flatrate/plant/truth_trace.hpp"

#include <cerrno>
#include <cstring>

namespace flatrate {
namespace plant {

TruthTrace::~TruthTrace() {
  if (file_ != nullptr) std::fclose(file_);
}

Error TruthTrace::open(const std::string& path) {
  file_ = std::fopen(path.c_str(), "w");
  if (file_ == nullptr) return make_error(Status::kIoError, "truth trace: cannot create %s: %s", path.c_str(), std::strerror(errno));
  path_ = path;
  failed_ = std::fprintf(file_, "# t px py pz vx vy vz qw qx qy qz wx wy wz ax ay az (hex floats)\n") < 0;
  return ok_error();
}

void TruthTrace::write(const GroundTruth& g) {
  if (file_ == nullptr) return;
  const double v[17] = {g.t,       g.p_W.x(),  g.p_W.y(),  g.p_W.z(),  g.v_W.x(), g.v_W.y(),
                        g.v_W.z(), g.q_WB.w(), g.q_WB.x(), g.q_WB.y(), g.q_WB.z(), g.w_B.x(),
                        g.w_B.y(), g.w_B.z(),  g.a_W.x(),  g.a_W.y(),  g.a_W.z()};
  for (int i = 0; i < 17; ++i)
    if (std::fprintf(file_, i == 16 ? "%a\n" : "%a ", v[i]) < 0) failed_ = true;
}

Error TruthTrace::close() {
  if (file_ == nullptr) return ok_error();
  const bool bad = std::fclose(file_) != 0 || failed_;
  file_ = nullptr;
  if (bad) return make_error(Status::kIoError, "truth trace: writing %s failed", path_.c_str());
  return ok_error();
}

}  // namespace plant
}  // namespace flatrate
