// flatrate firmware replay — the fixed-size sampler (sampler.hpp) against the library's own
// Trajectory::sample (trajectory.hpp) on the recorded plans, in float, on the host. The two
// evaluate the same polynomials in different ways (precomputed derivative coefficients here,
// Polynomial::evaluate there), so they agree to round-off: within 1e-5 relative to the largest
// value of each derivative over the plan, at 4 001 times per plan including both ends and the
// knots. Exit 1 otherwise. Run by scripts/firmware-check.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <vector>

#include <flatrate/trajectory/trajectory.hpp>

#include "data/firefly.hpp"
#include "data/quad.hpp"
#include "sampler.hpp"

namespace {

template <int M>
int check(const char* name, const float (&times)[M], const float (&c)[M][3][12]) {
  fw::ReplayTrajectory fixed;
  fixed.set(M, times, c);
  flatrate::trajectory::Trajectory<11, float> lib(3, std::vector<float>(times, times + M));
  for (int m = 0; m < M; ++m)
    for (int d = 0; d < 3; ++d)
      for (int i = 0; i <= 11; ++i) lib.normalized(m, d).coefficients()(i) = c[m][d][i];
  const float T = fixed.duration();
  const int n = 4000;
  std::vector<flatrate::trajectory::Sample<float>> a, b;
  std::vector<float> ts;
  for (int k = 0; k <= n; ++k) ts.push_back(T * static_cast<float>(k) / n);
  for (int m = 1; m < M; ++m) ts.push_back(lib.segment_start(m));
  for (float t : ts) {
    a.push_back(fixed.at(t));
    b.push_back(lib.sample(t));
  }
  double scale[5] = {}, err[5] = {};
  for (std::size_t k = 0; k < ts.size(); ++k) {
    const Eigen::Vector3f* x[5] = {&a[k].p, &a[k].v, &a[k].a, &a[k].j, &a[k].snap};
    const Eigen::Vector3f* y[5] = {&b[k].p, &b[k].v, &b[k].a, &b[k].j, &b[k].snap};
    for (int q = 0; q < 5; ++q) {
      scale[q] = std::max(scale[q], static_cast<double>(y[q]->cwiseAbs().maxCoeff()));
      err[q] = std::max(err[q], static_cast<double>((*x[q] - *y[q]).cwiseAbs().maxCoeff()));
    }
  }
  int bad = 0;
  std::printf("sampler-check %s: %zu times, duration %.3f s; largest difference / largest value:", name, ts.size(),
              static_cast<double>(T));
  const char* names[5] = {"p", "v", "a", "j", "snap"};
  for (int q = 0; q < 5; ++q) {
    const double r = scale[q] > 0 ? err[q] / scale[q] : err[q];
    std::printf(" %s %.1e", names[q], r);
    bad += !(r <= 1e-5);
  }
  std::printf("%s\n", bad ? "  FAILED" : "");
  return bad;
}

}  // namespace

int main() {
  int bad = check("firefly", fwdata::firefly::kSegmentTimes, fwdata::firefly::kCoefficients);
  bad += check("quad", fwdata::quad::kSegmentTimes, fwdata::quad::kCoefficients);
  return bad == 0 ? 0 : 1;
}
