// flatrate firmware replay — a fixed-size, heap-free trajectory sampler for Autopilot::follow.
//
// The planner (trajectory/planner.hpp) needs std::vector and runs on the host; firmware gets the
// plan as data: M segments of durations T_m and, per position axis, the N + 1 coefficients of the
// segment's polynomial in normalized time tau = t / T_m in [0, 1] (the Trajectory's own storage,
// eq 22; scripts/firmware-record writes them). sample() evaluates p, v, a, j, snap by Horner in
// tau and scales derivative k by T_m^-k, as Trajectory::sample does. No yaw axis (has_yaw false).
#pragma once

#include <flatrate/trajectory/trajectory.hpp>

namespace fw {

template <int N, int MaxSegments>
class FixedTrajectory {
 public:
  using Sample = flatrate::trajectory::Sample<float>;

  /// Copy a plan: `segments` durations [s] and coefficients [segment][axis][power].
  void set(int segments, const float* times, const float (*coefficients)[3][N + 1]) {
    segments_ = segments < MaxSegments ? segments : MaxSegments;
    float start = 0.0f;
    for (int m = 0; m < segments_; ++m) {
      times_[m] = times[m];
      starts_[m] = start;
      start += times[m];
      // Derivative k's coefficients in tau: c_i i! / (i - k)!, computed once here.
      for (int d = 0; d < 3; ++d)
        for (int k = 0; k <= 4; ++k)
          for (int i = 0; i <= N; ++i) {
            float w = 1.0f;
            for (int j = 0; j < k; ++j) w *= static_cast<float>(i - j);
            c_[m][d][k][i] = i >= k ? coefficients[m][d][i] * w : 0.0f;
          }
    }
    starts_[segments_] = start;
  }

  float duration() const { return starts_[segments_]; }

  /// The Autopilot::Sampler: context is a FixedTrajectory, t in [0, duration()] [s].
  static Sample sample(const void* context, float t) {
    return static_cast<const FixedTrajectory*>(context)->at(t);
  }

  Sample at(float t) const {
    Sample s;

    if (segments_ == 0) return s;
    int m = 0;
    while (m + 1 < segments_ && t >= starts_[m + 1]) ++m;
    float tl = t - starts_[m];
    if (tl < 0.0f) tl = 0.0f;
    if (tl > times_[m]) tl = times_[m];
    const float T = times_[m];
    const float tau = tl / T;
    const float inv = 1.0f / T;
    for (int d = 0; d < 3; ++d) {
      float scale = 1.0f;
      float out[5];
      for (int k = 0; k <= 4; ++k, scale *= inv) out[k] = horner(c_[m][d][k], k, tau) * scale;
      s.p(d) = out[0];
      s.v(d) = out[1];
      s.a(d) = out[2];
      s.j(d) = out[3];
      s.snap(d) = out[4];
    }
    return s;
  }

 private:
  // sum_{i >= k} c_i tau^(i - k) by Horner.
  static float horner(const float* c, int k, float tau) {
    float acc = c[N];
    for (int i = N - 1; i >= k; --i) acc = acc * tau + c[i];
    return acc;
  }

  int segments_ = 0;
  float times_[MaxSegments] = {};
  float starts_[MaxSegments + 1] = {};
  float c_[MaxSegments][3][5][N + 1] = {};  // [segment][axis][derivative][power]
};

/// The replay's plans: order 11 (the paper's), up to 8 segments.
using ReplayTrajectory = FixedTrajectory<11, 8>;

}  // namespace fw
