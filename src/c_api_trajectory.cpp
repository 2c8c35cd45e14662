// flatrate — the C ABI: trajectories (flatrate.h, "Trajectory"). The handle holds one
// Trajectory<N> for N = 7, 9 or 11 behind a small virtual interface.
#include <Eigen/Core>
#include <cmath>
#include <cstddef>
#include <memory>
#include <mutex>
#include <vector>

#include "c_api_internal.hpp"
#include "flatrate/flatrate.h"
#include "flatrate/trajectory/planner.hpp"

namespace tj = flatrate::trajectory;
using flatrate::Status;
namespace capi = flatrate::c_api;

struct flatrate_trajectory : flatrate::c_api::Handle<flatrate_trajectory> {
  virtual ~flatrate_trajectory() = default;
  virtual tj::Sample<double> sample(double t) const = 0;
  virtual int num_segments() const = 0;
  virtual int dims() const = 0;
  virtual double total_time() const = 0;
  virtual double segment_time(int m) const = 0;
  virtual void coefficients(int m, int d, double* out) const = 0;
  /// A deep copy (the autopilot keeps its own, c_api_autopilot.cpp).
  virtual flatrate_trajectory* clone() const = 0;

  /// The certified maxima that flatrate_trajectory_get_info reports.
  struct Extrema {
    double max_norm[4] = {0, 0, 0, 0};
    double position_min[3] = {0, 0, 0};
    double position_max[3] = {0, 0, 0};
  };
  /// They cost more than the solve (issue 12: 11 k + 5.8 k instructions per segment at N = 7
  /// against the solve's 6 k), and most callers plan with fixed durations and never ask: so
  /// they are certified on the first request. A trajectory is queried from several threads
  /// at once (flatrate.h, "Thread safety"), hence call_once; the result is deterministic,
  /// so a copy (clone) starts afresh and computes the same numbers.
  const Extrema& extrema() const {
    std::call_once(extrema_cache_.once, [this] { extrema_cache_.value = compute_extrema(); });
    return extrema_cache_.value;
  }

  int order = 11;
  int cost_derivative = 4;
  double cost = 0;
  double kkt_residual = 0;
  int iterations = 0;

 protected:
  virtual Extrema compute_extrema() const = 0;

 private:
  struct ExtremaCache {
    std::once_flag once;
    Extrema value;
    ExtremaCache() = default;
    ExtremaCache(const ExtremaCache&) {}  // a copy is not yet computed
    ExtremaCache& operator=(const ExtremaCache&) = delete;
  };
  mutable ExtremaCache extrema_cache_;
};

namespace {

template <int N>
struct TrajectoryN final : flatrate_trajectory {
  tj::Trajectory<N> tr;
  tj::Sample<double> sample(double t) const override { return tr.sample(t); }
  int num_segments() const override { return tr.num_segments(); }
  int dims() const override { return tr.dims(); }
  double total_time() const override { return tr.total_time(); }
  double segment_time(int m) const override { return tr.segment_time(m); }
  void coefficients(int m, int d, double* out) const override {
    const auto c = tr.coefficients_seconds(m, d);
    for (int i = 0; i <= N; ++i) out[i] = c(i);
  }
  flatrate_trajectory* clone() const override { return new TrajectoryN(*this); }

 protected:
  Extrema compute_extrema() const override {
    Extrema e;
    for (int k = 1; k <= 4; ++k) e.max_norm[k - 1] = tr.max_norm_all(k).value;
    const tj::PositionRange<double> range = tj::position_range(tr);
    for (int d = 0; d < 3; ++d) {
      e.position_min[d] = range.min[d].value;
      e.position_max[d] = range.max[d].value;
    }
    return e;
  }
};

template <int N>
int plan_n(const tj::Problem<double>& pb, const flatrate_plan_options& o, flatrate_trajectory** out) {
  auto h = std::make_unique<TrajectoryN<N>>();
  if (o.segment_times != nullptr) {
    const std::vector<double> times(o.segment_times, o.segment_times + o.num_segment_times);
    // One vertex storage per thread and order, kept between calls (issue 25, part 3): a caller
    // that plans again and again at a size does not allocate or fault it in again. Beyond
    // 64 MiB (about 200 000 segments at N = 7) it is given back after the solve, so that one
    // huge plan does not keep its memory for the life of the thread.
    static thread_local tj::SolveWorkspace ws;
    tj::SolveResult<N> r;
    tj::solve<N>(pb, times, ws, r);
    if (ws.capacity_bytes() > (std::size_t(64) << 20)) ws.release();
    if (!r.ok()) return capi::report(r.status, r.message.c_str());
    tj::PositionBox<double> box;
    for (int d = 0; d < 3; ++d) {
      box.lower[d] = o.position_lower[d];
      box.upper[d] = o.position_upper[d];
    }
    const flatrate::Error e = tj::certify_position_box(r.trajectory, box);
    if (!e.ok()) return capi::report(e.status, e.message.c_str());
    h->tr = r.trajectory;
    h->kkt_residual = r.kkt_residual;
    h->cost = r.cost;
    h->iterations = 1;
  } else {
    tj::Limits<double> lim;
    lim.velocity = o.max_velocity;
    lim.acceleration = o.max_acceleration;
    lim.jerk = o.max_jerk;
    lim.snap = o.max_snap;
    lim.per_axis = o.per_axis != 0;
    lim.vehicle.thrust_min = o.thrust_min;
    lim.vehicle.thrust_max = o.thrust_max;
    lim.vehicle.body_rate = o.body_rate_max;
    for (int d = 0; d < 3; ++d) {
      lim.box.lower[d] = o.position_lower[d];
      lim.box.upper[d] = o.position_upper[d];
    }
    tj::PlanOptions<double> popt;
    popt.reduce_total_time = o.reduce_total_time != 0;
    const tj::PlanResult<N> r = tj::plan<N>(pb, lim, popt);
    if (!r.ok()) return capi::report(r.status, r.message.c_str());
    h->tr = r.trajectory;
    h->kkt_residual = r.kkt_residual;
    h->cost = r.cost;
    h->iterations = r.iterations;
  }
  h->order = N;
  h->cost_derivative = pb.cost_order();
  // A plan whose numbers overflowed (limits like 1e300 give segment times near 1e-300)
  // is not a plan: refuse it rather than hand out infinities. (The maxima are certified
  // later, on request: flatrate_trajectory_get_info says if they overflow.)
  bool finite = std::isfinite(h->cost) && std::isfinite(h->tr.total_time());
  for (int m = 0; m < h->tr.num_segments() && finite; ++m)
    finite = std::isfinite(h->tr.segment_time(m)) && h->tr.segment_time(m) > 0;
  for (int m = 0; m < h->tr.num_segments() && finite; ++m)
    for (int d = 0; d < h->tr.dims(); ++d) finite = finite && h->tr.coefficients_seconds(m, d).allFinite();
  if (!finite)
    return capi::fail(Status::kNumericalError,
                      "flatrate_trajectory_plan: the plan's numbers are not finite (total time %g s, cost %g; "
                      "limits too large or too small for double precision?)",
                      h->tr.total_time(), h->cost);
  *out = capi::publish<flatrate_trajectory>(std::move(h));
  return capi::report(Status::kOk, "");
}

void write_row(double t, const tj::Sample<double>& s, double* row) {
  row[0] = t;
  for (int i = 0; i < 3; ++i) {
    row[1 + i] = s.p(i);
    row[4 + i] = s.v(i);
    row[7 + i] = s.a(i);
    row[10 + i] = s.j(i);
    row[13 + i] = s.snap(i);
  }
  row[16] = s.yaw;
  row[17] = s.yaw_rate;
}

int check_batch(const char* fn, int64_t count, double* out, int64_t capacity) {
  if (count < 0) return capi::fail(Status::kInvalidArgument, "%s: count must be >= 0, got %lld", fn,
                                   static_cast<long long>(count));
  if (count > 0 && out == nullptr) return capi::null_argument(fn, "out");
  // count * columns may not fit in int64_t: compare by division and print both factors.
  if (count > capacity / FLATRATE_SAMPLE_COLUMNS)
    return capi::fail(Status::kInvalidArgument, "%s: out holds %lld doubles, %lld samples need %lld x %d", fn,
                      static_cast<long long>(capacity), static_cast<long long>(count),
                      static_cast<long long>(count), FLATRATE_SAMPLE_COLUMNS);
  return 0;
}

}  // namespace

extern "C" {

FLATRATE_API int flatrate_plan_options_init(flatrate_plan_options* options) {
  return capi::guarded([&] {
    FLATRATE_C_REQUIRE_PTR("flatrate_plan_options_init", options);
    *options = flatrate_plan_options{};
    options->struct_size = sizeof(flatrate_plan_options);
    options->cost = FLATRATE_COST_SNAP;
    options->order = 11;
    options->continuity = 4;
    options->rest = -1;
    for (int d = 0; d < 3; ++d) {
      options->position_lower[d] = -HUGE_VAL;
      options->position_upper[d] = HUGE_VAL;
    }
    return capi::report(Status::kOk, "");
  });
}

FLATRATE_API int flatrate_trajectory_plan(const double* waypoints, int64_t num_waypoints, int32_t dims,
                                          const flatrate_plan_options* options, flatrate_trajectory** out) {
  return capi::guarded([&] {
    const char* fn = "flatrate_trajectory_plan";
    FLATRATE_C_REQUIRE_PTR(fn, out);
    FLATRATE_C_REQUIRE_PTR(fn, waypoints);
    flatrate_plan_options o;
    flatrate_plan_options_init(&o);
    if (options) {
      FLATRATE_C_REQUIRE_STRUCT(fn, options);
      o = capi::read_struct(*options, o);
    }
    if (dims != 3 && dims != 4)
      return capi::fail(Status::kInvalidArgument, "%s: dims must be 3 (x, y, z) or 4 (x, y, z, yaw), got %d", fn,
                        static_cast<int>(dims));
    if (num_waypoints < 2)
      return capi::fail(Status::kInvalidArgument, "%s: need at least 2 waypoints, got %lld", fn,
                        static_cast<long long>(num_waypoints));
    if (num_waypoints > 1000000)
      return capi::fail(Status::kInvalidArgument, "%s: %lld waypoints is more than the 1000000 supported", fn,
                        static_cast<long long>(num_waypoints));
    for (int64_t i = 0; i < num_waypoints; ++i)
      for (int d = 0; d < dims; ++d)
        if (!std::isfinite(waypoints[i * dims + d]))
          return capi::fail(Status::kInvalidArgument, "%s: waypoint %lld, coordinate %d is not finite", fn,
                            static_cast<long long>(i), d);
    if (o.cost < 1 || o.cost > 4)
      return capi::fail(Status::kInvalidArgument, "%s: cost must be 1..4 (velocity..snap), got %d", fn,
                        static_cast<int>(o.cost));
    if (o.order != 7 && o.order != 9 && o.order != 11)
      return capi::fail(Status::kInvalidArgument, "%s: order must be 7, 9 or 11, got %d", fn,
                        static_cast<int>(o.order));
    if (o.rest < -1 || o.rest > tj::kMaxVertexDerivative)
      return capi::fail(Status::kInvalidArgument, "%s: rest must be -1 (default) or 0..%d, got %d", fn,
                        tj::kMaxVertexDerivative, static_cast<int>(o.rest));
    if (o.segment_times != nullptr && (o.thrust_min != 0 || o.thrust_max != 0 || o.body_rate_max != 0))
      return capi::fail(Status::kInvalidArgument,
                        "%s: thrust_min, thrust_max and body_rate_max need the time allocation (segment_times NULL)", fn);
    if (o.segment_times != nullptr) {
      if (o.num_segment_times != num_waypoints - 1)
        return capi::fail(Status::kInvalidArgument, "%s: need %lld segment times for %lld waypoints, got %lld", fn,
                          static_cast<long long>(num_waypoints - 1), static_cast<long long>(num_waypoints),
                          static_cast<long long>(o.num_segment_times));
    } else if (o.num_segment_times != 0) {
      return capi::fail(Status::kInvalidArgument, "%s: num_segment_times is %lld but segment_times is NULL", fn,
                        static_cast<long long>(o.num_segment_times));
    }
    const int n = static_cast<int>(num_waypoints);
    Eigen::MatrixXd w(dims, n);
    for (int i = 0; i < n; ++i)
      for (int d = 0; d < dims; ++d) w(d, i) = waypoints[static_cast<int64_t>(i) * dims + d];
    tj::Problem<double> pb = tj::make_waypoint_problem<double>(w, static_cast<tj::Cost>(o.cost), o.continuity, o.rest);
    if (o.start_given != 0) {  // replanning from a state (issue 25 part 5)
      tj::StartState<double> st;
      for (int d = 0; d < 4; ++d) {
        int known = 0;
        for (int k = 1; k <= 4; ++k) {
          const double x = o.start_state[4 * d + k - 1];
          if (std::isnan(x)) continue;
          if (known != k - 1)
            return capi::fail(Status::kInvalidArgument,
                              "%s: start_state[%d] (dimension %d, derivative %d) follows a NaN (free): only the "
                              "highest derivatives of a dimension can be left free",
                              fn, 4 * d + k - 1, d, k);
          if (!std::isfinite(x))
            return capi::fail(Status::kInvalidArgument, "%s: start_state[%d] (dimension %d, derivative %d) is not finite",
                              fn, 4 * d + k - 1, d, k);
          st.derivative(d, k - 1) = x;
          known = k;
        }
        st.known_derivatives[d] = known;
      }
      const flatrate::Error e = tj::fix_start_state(pb, st);
      if (!e.ok()) return capi::fail(e.status, "%s: %s", fn, e.message.c_str());
    }
    switch (o.order) {
      case 7: return plan_n<7>(pb, o, out);
      case 9: return plan_n<9>(pb, o, out);
      default: return plan_n<11>(pb, o, out);
    }
  });
}

FLATRATE_API int flatrate_plan_options_set_start(flatrate_plan_options* options, const flatrate_reference* reference) {
  return capi::guarded([&] {
    const char* fn = "flatrate_plan_options_set_start";
    FLATRATE_C_REQUIRE_STRUCT(fn, options);
    FLATRATE_C_REQUIRE_STRUCT(fn, reference);
    if (options->struct_size < sizeof(flatrate_plan_options))
      return capi::fail(Status::kInvalidArgument, "%s: options is an ABI %s struct (%llu bytes) without a start state", fn,
                        "< 0.5", static_cast<unsigned long long>(options->struct_size));
    const flatrate_reference r = capi::read_struct(*reference, flatrate_reference{});
    double st[16];
    for (int d = 0; d < 3; ++d) {
      st[4 * d + 0] = r.v[d];
      st[4 * d + 1] = r.a[d];
      st[4 * d + 2] = r.j[d];
      st[4 * d + 3] = r.snap[d];
    }
    st[12] = r.yaw_rate;
    st[13] = r.yaw_acceleration;
    for (int i = 0; i < 14; ++i)
      if (!std::isfinite(st[i]))
        return capi::fail(Status::kInvalidArgument, "%s: the reference's derivatives are not finite", fn);
    st[14] = NAN;  // a reference has no yaw jerk and snap: free
    st[15] = NAN;
    for (int i = 0; i < 16; ++i) options->start_state[i] = st[i];
    options->start_given = 1;
    return capi::report(Status::kOk, "");
  });
}

FLATRATE_API int flatrate_trajectory_destroy(flatrate_trajectory* trajectory) {
  return capi::guarded(
      [&] { return capi::destroy_handle("flatrate_trajectory_destroy", "flatrate_trajectory", trajectory); });
}

FLATRATE_API int flatrate_trajectory_get_info(const flatrate_trajectory* trajectory, flatrate_trajectory_info* info) {
  return capi::guarded([&] {
    const char* fn = "flatrate_trajectory_get_info";
    FLATRATE_C_REQUIRE_HANDLE(fn, trajectory);
    FLATRATE_C_REQUIRE_STRUCT(fn, info);
    flatrate_trajectory_info r{};
    r.struct_size = sizeof(r);
    r.total_time = trajectory->total_time();
    r.num_segments = trajectory->num_segments();
    r.dims = trajectory->dims();
    r.order = trajectory->order;
    r.cost_derivative = trajectory->cost_derivative;
    r.cost = trajectory->cost;
    r.kkt_residual = trajectory->kkt_residual;
    r.iterations = trajectory->iterations;
    const flatrate_trajectory::Extrema& e = trajectory->extrema();
    // A search that overflowed (the squared norm of a derivative near 1e160 is infinite)
    // certifies nothing and gives NaN; the struct then says "no bound": +inf for a maximum,
    // -inf for a minimum, never NaN.
    auto upper = [](double x) { return std::isnan(x) ? HUGE_VAL : x; };
    bool finite = true;
    for (int k = 0; k < 4; ++k) {
      r.max_norm[k] = upper(e.max_norm[k]);
      finite = finite && std::isfinite(r.max_norm[k]);
    }
    for (int d = 0; d < 3; ++d) {
      r.position_min[d] = -upper(-e.position_min[d]);
      r.position_max[d] = upper(e.position_max[d]);
      finite = finite && std::isfinite(r.position_min[d]) && std::isfinite(r.position_max[d]);
    }
    capi::write_struct(info, r);
    // Everything is written either way; a maximum that overflowed is named.
    if (!finite)
      return capi::fail(Status::kNumericalError,
                        "%s: the trajectory's maxima are not finite in double precision (max norms %g, %g, %g, %g)",
                        fn, r.max_norm[0], r.max_norm[1], r.max_norm[2], r.max_norm[3]);
    return capi::report(Status::kOk, "");
  });
}

FLATRATE_API int flatrate_trajectory_segment_times(const flatrate_trajectory* trajectory, double* out,
                                                   int64_t capacity) {
  return capi::guarded([&] {
    const char* fn = "flatrate_trajectory_segment_times";
    FLATRATE_C_REQUIRE_HANDLE(fn, trajectory);
    FLATRATE_C_REQUIRE_PTR(fn, out);
    const int M = trajectory->num_segments();
    if (capacity < M)
      return capi::fail(Status::kInvalidArgument, "%s: out holds %lld doubles, need %d", fn,
                        static_cast<long long>(capacity), M);
    for (int m = 0; m < M; ++m) out[m] = trajectory->segment_time(m);
    return capi::report(Status::kOk, "");
  });
}

FLATRATE_API int flatrate_trajectory_coefficients(const flatrate_trajectory* trajectory, int32_t segment,
                                                  int32_t dim, double* out, int64_t capacity) {
  return capi::guarded([&] {
    const char* fn = "flatrate_trajectory_coefficients";
    FLATRATE_C_REQUIRE_HANDLE(fn, trajectory);
    FLATRATE_C_REQUIRE_PTR(fn, out);
    if (segment < 0 || segment >= trajectory->num_segments())
      return capi::fail(Status::kInvalidArgument, "%s: segment %d out of range 0..%d", fn,
                        static_cast<int>(segment), trajectory->num_segments() - 1);
    if (dim < 0 || dim >= trajectory->dims())
      return capi::fail(Status::kInvalidArgument, "%s: dimension %d out of range 0..%d", fn, static_cast<int>(dim),
                        trajectory->dims() - 1);
    if (capacity < trajectory->order + 1)
      return capi::fail(Status::kInvalidArgument, "%s: out holds %lld doubles, order %d needs %d", fn,
                        static_cast<long long>(capacity), trajectory->order, trajectory->order + 1);
    trajectory->coefficients(segment, dim, out);
    return capi::report(Status::kOk, "");
  });
}

FLATRATE_API int flatrate_trajectory_sample(const flatrate_trajectory* trajectory, double t, flatrate_sample* out) {
  return capi::guarded([&] {
    const char* fn = "flatrate_trajectory_sample";
    FLATRATE_C_REQUIRE_HANDLE(fn, trajectory);
    FLATRATE_C_REQUIRE_STRUCT(fn, out);
    if (!std::isfinite(t)) return capi::fail(Status::kInvalidArgument, "%s: t is not finite", fn);
    const tj::Sample<double> s = trajectory->sample(t);
    double row[FLATRATE_SAMPLE_COLUMNS];
    write_row(t, s, row);
    flatrate_sample r{};
    r.struct_size = sizeof(r);
    r.t = row[0];
    for (int i = 0; i < 3; ++i) {
      r.p[i] = row[1 + i];
      r.v[i] = row[4 + i];
      r.a[i] = row[7 + i];
      r.j[i] = row[10 + i];
      r.snap[i] = row[13 + i];
    }
    r.yaw = row[16];
    r.yaw_rate = row[17];
    r.yaw_acceleration = s.yaw_acceleration;
    capi::write_struct(out, r);
    return capi::report(Status::kOk, "");
  });
}

FLATRATE_API int flatrate_trajectory_sample_uniform(const flatrate_trajectory* trajectory, double t0, double dt,
                                                    int64_t count, double* out, int64_t capacity) {
  return capi::guarded([&] {
    const char* fn = "flatrate_trajectory_sample_uniform";
    FLATRATE_C_REQUIRE_HANDLE(fn, trajectory);
    if (const int rc = check_batch(fn, count, out, capacity)) return rc;
    if (!std::isfinite(t0) || !std::isfinite(dt))
      return capi::fail(Status::kInvalidArgument, "%s: t0 and dt must be finite", fn);
    for (int64_t i = 0; i < count; ++i) {
      const double ti = t0 + dt * static_cast<double>(i);
      write_row(ti, trajectory->sample(ti), out + i * FLATRATE_SAMPLE_COLUMNS);
    }
    return capi::report(Status::kOk, "");
  });
}

FLATRATE_API int flatrate_trajectory_sample_times(const flatrate_trajectory* trajectory, const double* times,
                                                  int64_t count, double* out, int64_t capacity) {
  return capi::guarded([&] {
    const char* fn = "flatrate_trajectory_sample_times";
    FLATRATE_C_REQUIRE_HANDLE(fn, trajectory);
    if (const int rc = check_batch(fn, count, out, capacity)) return rc;
    if (count > 0 && times == nullptr) return capi::null_argument(fn, "times");
    for (int64_t i = 0; i < count; ++i)
      if (!std::isfinite(times[i]))
        return capi::fail(Status::kInvalidArgument, "%s: times[%lld] is not finite", fn, static_cast<long long>(i));
    for (int64_t i = 0; i < count; ++i) write_row(times[i], trajectory->sample(times[i]), out + i * FLATRATE_SAMPLE_COLUMNS);
    return capi::report(Status::kOk, "");
  });
}

}  // extern "C"

// --- for the autopilot (c_api_trajectory_share.hpp) ------------------------------------------
namespace flatrate {
namespace c_api {

std::shared_ptr<const flatrate_trajectory> share_trajectory(const flatrate_trajectory* t) {
  if (t == nullptr || !is_live(t)) return nullptr;  // stale or forged: never dereferenced
  return std::shared_ptr<const flatrate_trajectory>(t->clone());
}
trajectory::Sample<double> sample_trajectory(const flatrate_trajectory& t, double time) { return t.sample(time); }
double trajectory_total_time(const flatrate_trajectory& t) { return t.total_time(); }
int trajectory_dims(const flatrate_trajectory& t) { return t.dims(); }

}  // namespace c_api
}  // namespace flatrate
