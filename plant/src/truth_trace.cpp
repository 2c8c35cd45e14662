// flatrate — the exact truth trace (truth_trace.hpp).
#include "flatrate/plant/truth_trace.hpp"

#include <cerrno>
#include <cstring>

#include "text_buffer.hpp"

namespace flatrate {
namespace plant {

TruthTrace::TruthTrace() : text_(new TextBuffer()) {}

TruthTrace::~TruthTrace() {
  if (file_ == nullptr) return;
  text_->flush(file_);
  std::fclose(file_);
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
  TextBuffer& b = *text_;
  for (int i = 0; i < 17; ++i) {  // "%a " ... "%a\n"
    b.hex(v[i]);
    b.put(i == 16 ? '\n' : ' ');
  }
  if (!b.flush_if_full(file_)) failed_ = true;
}

Error TruthTrace::close() {
  if (file_ == nullptr) return ok_error();
  if (!text_->flush(file_)) failed_ = true;
  const bool bad = std::fclose(file_) != 0 || failed_;
  file_ = nullptr;
  if (bad) return make_error(Status::kIoError, "truth trace: writing %s failed", path_.c_str());
  return ok_error();
}

}  // namespace plant
}  // namespace flatrate
