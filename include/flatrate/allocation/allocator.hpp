// flatrate — control allocation: rotor speeds from u_i = [w_dot; T] (paper eq 17,
// DESIGN.md 4.3; derivation and saturation strategy in docs/control.md).
//
//   n^2 = A^+ K^-1 I u_i   (eq 17)  ==  B^+ u_i with B = diag(k) A, the effectiveness
//
// The pseudo-inverse is computed once per configuration (geometry, lumped parameters,
// failure mask) by SVD, with a rank and condition check; allocate() is a matrix-vector
// product and a square root per rotor when it fits; the saturation path solves at most
// seven tiny LPs on the stack (detail/lp.hpp; tie-break: detail/box_least_squares.hpp).
// No heap, no transcendental call on either path.
//
// Failures: set_failure_mask() removes any subset of rotors and recomputes. When the
// remaining rotors cannot control all four axes (rank, or condition above
// max_condition) axes are dropped in priority order, yaw first, then one of roll/pitch,
// then both; thrust is never dropped while any rotor can lift. Yaw is also given up when
// holding zero yaw moment at hover leaves the live rotors less than min_hover_margin of
// their range from the limits and giving yaw up buys margin (an LP per configuration,
// hover_margin_of): the FireFly (PNPNPN) minus any one rotor needs the opposite rotor at
// n = 0 to hover without yaw moment (Michieletto, Ryll, Franchi, ICRA 2017), so it keeps
// roll, pitch and thrust (their pseudo-inverse) instead. Dropped axes are reported.
//
// Saturation: every n^2 stays in [n_min^2, n_max^2] (never negative). When B^+ u_i leaves
// that box, the whole box is searched (the null space of the kept axes too), by small
// linear programs in priority order: roll/pitch first (scaled together, direction kept,
// only when no thrust and no yaw can give them), then thrust (moved as little as needed:
// at full thrust it is lowered), then yaw (the nearest feasible value: yaw gives first).
// The achieved u_i and the saturated axes are reported. Among all n^2 producing that u_i
// the one closest to B^+ u_i (eq 17) is taken (a small box-constrained least-squares
// problem, tie_break below), not the LP's extreme vertex. docs/allocation.md.
#pragma once

#include <Eigen/Core>
#include <Eigen/SVD>
#include <algorithm>
#include <cstdint>
#include <limits>

#include "flatrate/allocation/allocation_matrix.hpp"
#include "flatrate/allocation/detail/box_least_squares.hpp"
#include "flatrate/allocation/detail/lp.hpp"
#include "flatrate/allocation/rotor_geometry.hpp"
#include "flatrate/control/math.hpp"
#include "flatrate/control/types.hpp"
#include "flatrate/status.hpp"

namespace flatrate {

/// Bits naming the axes of u_i in `saturated` and `dropped`.
enum AxisBit : std::uint32_t {
  kAxisRoll = 1u << 0,    ///< w_dot_x
  kAxisPitch = 1u << 1,   ///< w_dot_y
  kAxisYaw = 1u << 2,     ///< w_dot_z
  kAxisThrust = 1u << 3,  ///< T
  kAxesAll = 15u,
};

/// Options of the allocator.
template <class Scalar = double>
struct AllocatorOptions {
  /// Largest accepted condition number of the (dimensionless) allocation matrix of the
  /// axes kept; above it axes are dropped instead of amplified into huge gains.
  Scalar max_condition = Scalar(50);
  /// Saturated path: among all n^2 that produce the u_i the priority LPs decided, take the
  /// one closest (least squares) to the pseudo-inverse solution B^+ u_i (eq 17) instead of
  /// the LP vertex (unique and continuous in the demand). false: the LP vertex.
  bool least_squares_tie_break = true;
  /// Give up yaw when holding zero yaw moment at hover leaves less than this rotor margin
  /// (and giving yaw up raises it). The margin of an axis set is the largest s such that
  /// some n^2 with  B_kept n^2 = [0, 0, (0,) hover_thrust]  has every live rotor at least
  /// s (n_max^2 - n_min^2) away from both of its limits (a small LP, computed per
  /// configuration; 0.5 = all at mid range, 0 = some rotor on a limit, < 0 = beyond).
  /// Dimensionless, in n^2 (the roll/pitch authority left at hover is linear in it).
  /// The FireFly minus any one rotor has 0 with yaw (the opposite rotor must stop) and
  /// 0.28 without; intact vehicles 0.25 or more. The tilted hexacopter minus rotor 1 has
  /// 0.042 with yaw: kept, it survives with every controller; dropped (the default was 0.1
  /// before), the yaw acceleration left at hover (4.8 rad/s^2) spins it up and every
  /// controller crashed (docs/allocation.md). So the default only gives yaw up when zero
  /// yaw moment leaves (almost) no margin. <= 0 switches the check off (yaw is then only
  /// dropped for rank or condition, max_condition). Must be < 0.5.
  Scalar min_hover_margin = Scalar(0.02);
  /// The hover thrust of the margin check [m/s^2, mass-normalized like u_i(3)].
  Scalar hover_thrust = Scalar(kGravity);
};

/// Result of one allocation. `n` has one entry per rotor of the geometry [rad/s]; failed
/// rotors get 0.
template <class Scalar = double, int Rotors = Eigen::Dynamic>
struct AllocationResult {
  static constexpr int kCapacity = Rotors == Eigen::Dynamic ? kMaxRotors : Rotors;
  using Speeds = Eigen::Matrix<Scalar, Rotors, 1, Eigen::ColMajor, kCapacity, 1>;
  Speeds n;                                   ///< rotor speed commands [rad/s]
  VirtualInput<Scalar> achieved = VirtualInput<Scalar>::Zero();  ///< u_i the speeds produce (model)
  std::uint32_t saturated = 0;                ///< AxisBit: axes reduced by saturation
  std::uint32_t dropped = 0;                  ///< AxisBit: axes given up (failures: rank, condition, hover margin)
  /// Saturated path only: true when the least-squares tie-break converged (the speeds are
  /// the point closest to B^+ u_i); false when it did not (or is switched off): the LP
  /// vertex, which produces the same u_i. False on the fast path (B^+ u_i fits the box);
  /// the slow path can end with nothing saturated (the null space sufficed).
  bool tie_break = false;
  Status status = Status::kOk;  ///< kOk; kLimited (saturated/dropped); kInvalidArgument (non-finite
                                ///< u_i, treated as 0); kNotAvailable (not configured); kInfeasible
};

/// The allocator of eq (17). Rotors is the number of rotors when fixed at compile time
/// (faster), or Eigen::Dynamic (default) for up to kMaxRotors at run time.
template <class Scalar = double, int Rotors = Eigen::Dynamic>
class Allocator {
 public:
  static constexpr int kCapacity = Rotors == Eigen::Dynamic ? kMaxRotors : Rotors;
  using Vector4 = Eigen::Matrix<Scalar, 4, 1>;
  using Matrix = Eigen::Matrix<Scalar, 4, Rotors, Eigen::ColMajor, 4, kCapacity>;
  using Inverse = Eigen::Matrix<Scalar, Rotors, 4, Eigen::ColMajor, kCapacity, 4>;
  using Result = AllocationResult<Scalar, Rotors>;
  using Options = AllocatorOptions<Scalar>;

  Allocator() = default;

  /// Configure from a geometry (validated), running on the geometry's own parameters
  /// (B = diag(J^-1, 1/m) W, exact for any inertia). kInfeasible when no rotor set of
  /// the geometry can even control thrust; kInvalidArgument for a bad geometry or a
  /// rotor count that differs from a fixed Rotors.
  Error set_geometry(const RotorGeometry<Scalar>& g, const Options& options = Options()) {
    Error e = validate(g);
    if (!e.ok()) return e;
    if (Rotors != Eigen::Dynamic && g.num_rotors != Rotors)
      return make_error(Status::kInvalidArgument, "allocator built for %d rotors, geometry has %d", Rotors,
                        g.num_rotors);
    if (!(options.max_condition > Scalar(1) && math::finite(options.max_condition)))
      return make_error(Status::kInvalidArgument, "allocator: max_condition must be finite and > 1");
    if (!(options.min_hover_margin < Scalar(0.5) && math::finite(options.min_hover_margin)))
      return make_error(Status::kInvalidArgument, "allocator: min_hover_margin must be finite and < 0.5");
    if (!(options.hover_thrust > Scalar(0) && math::finite(options.hover_thrust)))
      return make_error(Status::kInvalidArgument, "allocator: hover_thrust must be finite and > 0");
    options_ = options;
    num_ = g.num_rotors;
    A_ = allocation_matrix(g);
    B_geometry_ = control_effectiveness(g);
    k_geometry_ = lumped_parameters(g);
    for (int i = 0; i < num_; ++i) {
      lo_nominal_(i) = g.rotor(i).n_min * g.rotor(i).n_min;
      hi_nominal_(i) = g.rotor(i).n_max * g.rotor(i).n_max;
    }
    use_lumped_ = false;
    k_ = k_geometry_;
    failed_ = 0;
    configured_ = true;
    return recompute();
  }

  /// Run on lumped parameters k = [k_wx, k_wy, k_wz, k_T] (eq 18), e.g. estimated in
  /// flight: B = diag(k) A, inertia taken as diagonal as in the paper. Each k > 0.
  Error set_lumped_parameters(const Vector4& k) {
    if (!configured_) return make_error(Status::kNotAvailable, "allocator: set a geometry first");
    if (!detail::all_finite(k) || (k.array() <= Scalar(0)).any())
      return make_error(Status::kInvalidArgument, "allocator: lumped parameters must be positive and finite");
    k_ = k;
    use_lumped_ = true;
    return recompute();
  }

  /// Back to the geometry's own parameters.
  Error use_geometry_parameters() {
    if (!configured_) return make_error(Status::kNotAvailable, "allocator: set a geometry first");
    use_lumped_ = false;
    k_ = k_geometry_;
    return recompute();
  }

  /// Mark rotors as failed: bit i set = rotor i+1 removed (any subset). Recomputes the
  /// pseudo-inverse, the dropped axes and the hover margin (yaw is dropped when it leaves
  /// less than AllocatorOptions::min_hover_margin, see there). kLimited when axes had to
  /// be dropped (the message says why), kInfeasible when not even thrust is left. No heap;
  /// an SVD per candidate axis set and up to three small LPs (~90k instructions for the
  /// FireFly), so callable in flight when a failure is detected.
  Error set_failure_mask(std::uint32_t failed) {
    if (!configured_) return make_error(Status::kNotAvailable, "allocator: set a geometry first");
    failed_ = failed & ((num_ >= 32 ? 0u : (1u << num_)) - 1u);
    return recompute();
  }

  bool configured() const { return configured_; }
  int num_rotors() const { return num_; }
  std::uint32_t failure_mask() const { return failed_; }
  std::uint32_t dropped_axes() const { return dropped_; }
  /// The lumped parameters in use (eq 18).
  const Vector4& lumped() const { return k_; }
  /// The effectiveness in use: u_i = effectiveness() n^2 (failed rotors' columns zero).
  const Matrix& effectiveness() const { return B_; }
  /// The pseudo-inverse in use: n^2 = pseudo_inverse() u_i before saturation.
  const Inverse& pseudo_inverse() const { return P_; }
  /// Condition number of the dimensionless matrix of the axes kept.
  Scalar condition() const { return condition_; }
  /// Hover margin (AllocatorOptions::min_hover_margin) of the axes kept, in [-1, 0.5]:
  /// the best any allocation of hover with those axes can do; -1 also when even one full
  /// range beyond the limits is not enough (or the rows cannot give the hover thrust).
  Scalar hover_margin() const { return hover_margin_; }
  /// Hover margin with zero yaw moment held (all four axes), computed whatever is kept.
  Scalar hover_margin_zero_yaw() const { return hover_margin_yaw_; }
  /// True when yaw was given up for the hover margin (not for rank or condition).
  bool yaw_dropped_for_hover() const { return yaw_dropped_for_hover_; }
  /// The outcome of the last configuration call (set_geometry, set_failure_mask, ...),
  /// with its message: why axes were dropped.
  const Error& configuration_status() const { return configuration_; }

  /// Rotor speeds for u_i = [w_dot [rad/s^2]; T [m/s^2]]. No heap, no transcendental call.
  Result allocate(const Vector4& u_in) const {
    Result res;
    const int n = Rotors == Eigen::Dynamic ? num_ : Rotors;  // a constant when fixed
    if (!configured_) {
      res.n.setZero(n);
      res.status = Status::kNotAvailable;
      res.dropped = kAxesAll;
      return res;
    }
    res.n.resize(n);
    Vector4 u = u_in;
    bool bad_input = false;
    if (!(detail::nan_probe(u) == Scalar(0))) {
      for (int a = 0; a < 4; ++a)
        if (!math::finite(u(a))) u(a) = Scalar(0);
      bad_input = true;
    }
    Scalar n2[kCapacity];
    bool fits = true;
    for (int i = 0; i < n; ++i) {  // n^2 = B^+ u_i (eq 17)
      n2[i] = P_(i, 0) * u(0) + P_(i, 1) * u(1) + P_(i, 2) * u(2) + P_(i, 3) * u(3);
      fits &= (n2[i] >= lo_(i)) & (n2[i] <= hi_(i));
    }
    std::uint32_t saturated = 0;
    if (!fits && !infeasible_) saturated = desaturate(u, n2, &res.tie_break);
    if (!fits && infeasible_)
      for (int i = 0; i < n; ++i) n2[i] = Scalar(0);
    for (int i = 0; i < n; ++i) res.n(i) = math::safe_sqrt(n2[i]);
    // achieved u_i = B n^2 (eq 18 with the parameters in use). Unsaturated with all four
    // axes kept, B B^+ = I (full row rank), so it is u_i itself up to round-off.
    if (fits && dropped_ == 0u) {
      res.achieved = u;
    } else {
      Vector4 achieved = Vector4::Zero();
      for (int i = 0; i < n; ++i) achieved += B_.col(i) * n2[i];
      res.achieved = achieved;
    }
    res.saturated = saturated;
    res.dropped = dropped_;
    if (bad_input)
      res.status = Status::kInvalidArgument;
    else if (infeasible_)
      res.status = Status::kInfeasible;
    else
      res.status = (saturated | dropped_) != 0u ? Status::kLimited : Status::kOk;
    return res;
  }

 private:
  using Speeds = Eigen::Matrix<Scalar, Rotors, 1, Eigen::ColMajor, kCapacity, 1>;

  // --- the slow path: prioritized allocation by small linear programs -------------------
  //
  // When B^+ u_i leaves the box [lo, hi], the null space of the kept axes is used as well:
  // every stage is a linear program over n^2 in the box (detail::lp_solve), in priority order
  //   1. roll/pitch: the largest alpha in [0, 1] such that alpha (u_roll, u_pitch) is
  //      produced exactly (direction kept), thrust and yaw free;
  //   2. thrust: the demanded T when feasible with those roll/pitch, else the nearest
  //      feasible T (the largest or the smallest one: "as little as needed");
  //   3. yaw: the demanded yaw when feasible with roll/pitch/thrust fixed, else the nearest
  //      feasible yaw; then a feasible n^2 producing exactly these four values.
  // Rows are the dimensionless An = diag(k)^-1 B scaled to max |entry| 1, n^2 scaled by the
  // largest n_max^2, so tolerances are relative. docs/allocation.md.

  static constexpr int kLpCols = kCapacity + 1;  // rotors + alpha
  using Lp = detail::LinearProgram<Scalar, 4, kLpCols>;
  using LpSolution = detail::LpSolution<Scalar, kLpCols>;

  static Scalar lp_tol() { return detail::lp_default_tolerance<Scalar>(); }

  // An LP over the scaled n^2 with equality rows for the given axes and targets (u_i
  // units), maximizing sense * (axis `objective` of B n^2) when objective >= 0. With
  // alpha_targets, one more variable alpha in [0, 1] is maximized and the rows read
  // B_a n^2 = alpha * target_a. Returns false when infeasible.
  bool lp_stage(int rows, const int* axes, const Scalar* targets, bool alpha_rows, int objective, Scalar sense,
                LpSolution* out) const {
    Lp lp;
    lp.rows = rows;
    lp.cols = num_ + (alpha_rows ? 1 : 0);
    for (int i = 0; i < num_; ++i) {
      lp.lo[i] = lo_(i) / n2_scale_;
      lp.hi[i] = hi_(i) / n2_scale_;
      lp.c[i] = objective >= 0 ? sense * An_(objective, i) * n2_scale_ * row_scale_(objective) : Scalar(0);
    }
    for (int r = 0; r < rows; ++r) {
      const int a = axes[r];
      // row a of An x n2_scale, normalized to max |entry| 1; n^2 = n2_scale * x
      for (int i = 0; i < num_; ++i) lp.E[r][i] = An_(a, i) * n2_scale_ * row_scale_(a);
      const Scalar f = targets[r] / k_(a) * row_scale_(a);
      if (alpha_rows) {
        lp.E[r][num_] = -f;
        lp.f[r] = Scalar(0);
      } else {
        lp.f[r] = f;
      }
    }
    if (alpha_rows) {
      lp.lo[num_] = Scalar(0);
      lp.hi[num_] = Scalar(1);
      lp.c[num_] = Scalar(1);
    }
    *out = detail::lp_solve(lp, lp_tol());
    return out->status == detail::LpStatus::kOptimal;
  }

  // The value of axis a of u_i = B n^2 at the LP's point.
  Scalar lp_value(const LpSolution& lp, int a) const {
    Scalar v = Scalar(0);
    for (int i = 0; i < num_; ++i) v += B_(a, i) * lp.x[i] * n2_scale_;
    return v;
  }

  // Nearest feasible value of axis `a` to `want`, with the rows already fixed. Leaves a
  // feasible point for the result in *lp. False when not even the fixed rows are feasible.
  bool nearest(int rows, int* axes, Scalar* targets, int a, Scalar want, Scalar* got, LpSolution* lp) const {
    axes[rows] = a;
    targets[rows] = want;
    if (lp_stage(rows + 1, axes, targets, false, -1, Scalar(1), lp)) {
      *got = want;
      return true;
    }
    if (!lp_stage(rows, axes, targets, false, a, Scalar(1), lp)) return false;
    Scalar v = lp_value(*lp, a);
    if (!(v < want)) {
      if (!lp_stage(rows, axes, targets, false, a, Scalar(-1), lp)) return false;
      v = lp_value(*lp, a);
      if (!(v > want)) v = want;  // inside [min, max] after all (round-off at the edge)
    }
    *got = v;
    targets[rows] = v;
    return true;
  }

  // Tie-break among all n^2 that produce the decided u_i (docs/allocation.md). The LP
  // vertex x (scaled n^2) is one point of  F = {x in [lo, hi] : E x = E x_vertex},  E the
  // scaled rows of An (eq 15/16, diag(k) An = B, eq 18) of the fixed axes. Returns in x the
  // unique point of F closest to p = B^+ u_i / n2_scale (eq 17):
  //   min 1/2 |x - p|^2   s.t.   E x = E x_vertex,  lo <= x <= hi   (strictly convex),
  // by detail::box_least_squares (primal active set on the bounds, started at the vertex;
  // failed rotors, lo = hi = 0, never leave). False after its iteration cap (4 n + 16);
  // x is then left unchanged.
  bool tie_break(int rows, const int* axes, const Scalar* p, Scalar* x_io) const {
    const int n = num_;
    detail::BoxLeastSquares<Scalar, 4, kCapacity> q;
    q.rows = rows;
    q.cols = n;
    for (int i = 0; i < n; ++i) {
      q.lo[i] = lo_(i) / n2_scale_;
      q.hi[i] = hi_(i) / n2_scale_;
      q.p[i] = p[i];
    }
    for (int r = 0; r < rows; ++r)
      for (int i = 0; i < n; ++i) q.E[r][i] = An_(axes[r], i) * n2_scale_ * row_scale_(axes[r]);
    const detail::BoxLsSolution<Scalar, kCapacity> sol = detail::box_least_squares(q, x_io, lp_tol(), 4 * n + 16);
    if (sol.status != detail::BoxLsStatus::kOptimal) return false;
    for (int i = 0; i < n; ++i) x_io[i] = sol.x[i];
    return true;
  }

  // The slow path (see above). Writes n2 (B^+ u_i on entry), returns the saturated axes;
  // *tie tells whether the least-squares tie-break converged.
  std::uint32_t desaturate(const Vector4& u, Scalar* n2, bool* tie) const {
    Scalar p[kCapacity];  // B^+ u_i (eq 17), scaled like the LPs' variables
    for (int i = 0; i < num_; ++i) p[i] = n2[i] / n2_scale_;
    const std::uint32_t keep = kAxesAll & ~dropped_;
    int axes[4];
    Scalar targets[4];
    int rows = 0;
    for (int a = 0; a < 2; ++a)
      if ((keep >> a) & 1u) {
        axes[rows] = a;
        targets[rows++] = u(a);
      }
    LpSolution lp;
    std::uint32_t saturated = 0;
    bool ok = true;
    // 1. roll/pitch, direction kept
    Scalar alpha = Scalar(1);
    bool rp_demand = false;
    for (int r = 0; r < rows; ++r) rp_demand = rp_demand || targets[r] != Scalar(0);
    if (rp_demand) {
      ok = lp_stage(rows, axes, targets, true, -1, Scalar(1), &lp);
      alpha = ok ? lp.x[num_] : Scalar(0);
      if (alpha >= Scalar(1) - lp_tol()) alpha = Scalar(1);
      if (alpha < Scalar(1)) {
        for (int r = 0; r < rows; ++r) {
          if (targets[r] != Scalar(0)) saturated |= 1u << axes[r];
          targets[r] *= alpha;
        }
      }
    }
    // 2. thrust, 3. yaw, then a point producing exactly what was decided
    Scalar T = u(3), y = u(2);
    ok = ok && nearest(rows, axes, targets, 3, u(3), &T, &lp);
    if (ok && T != u(3)) saturated |= kAxisThrust;
    if (ok) ++rows;
    if (ok && (keep & kAxisYaw)) {
      ok = nearest(rows, axes, targets, 2, u(2), &y, &lp);
      if (ok && y != u(2)) saturated |= kAxisYaw;
      if (ok) ++rows;
    }
    if (ok) {
      LpSolution exact;
      if (lp_stage(rows, axes, targets, false, -1, Scalar(1), &exact)) lp = exact;
    }
    if (ok) {
      Scalar x[kCapacity];
      for (int i = 0; i < num_; ++i) x[i] = lp.x[i];
      if (options_.least_squares_tie_break) *tie = tie_break(rows, axes, p, x);
      for (int i = 0; i < num_; ++i) n2[i] = math::clamp(x[i] * n2_scale_, lo_(i), hi_(i));
      return saturated;
    }
    // Not expected (the box always holds a point): clamp the pseudo-inverse solution.
    for (int i = 0; i < num_; ++i) {
      Scalar v = Scalar(0);
      for (int a = 0; a < 4; ++a) v += P_(i, a) * u(a);
      n2[i] = math::clamp(v, lo_(i), hi_(i));
    }
    return kAxesAll & keep;
  }

  // Pseudo-inverse, rank/condition check and axis dropping for the current k and mask.
  Error recompute() {
    using Dyn = Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic, Eigen::ColMajor, kMaxRotors, 4>;
    // The matrix u_i = B n^2 in use, and its dimensionless form An = diag(k)^-1 B whose
    // singular values decide the rank (rows of the same scale, entries O(1)).
    Matrix B(4, num_);
    if (use_lumped_)
      B = k_.asDiagonal() * A_;
    else
      B = B_geometry_;
    for (int i = 0; i < num_; ++i) {
      const bool failed = (failed_ >> i) & 1u;
      if (failed) B.col(i).setZero();
      lo_(i) = failed ? Scalar(0) : lo_nominal_(i);
      hi_(i) = failed ? Scalar(0) : hi_nominal_(i);
    }
    const Matrix An = k_.cwiseInverse().asDiagonal() * B;
    An_ = An;
    n2_scale_ = Scalar(0);
    for (int i = 0; i < num_; ++i) n2_scale_ = std::max(n2_scale_, hi_(i));
    if (!(n2_scale_ > Scalar(0))) n2_scale_ = Scalar(1);
    for (int a = 0; a < 4; ++a) {
      const Scalar m = An.row(a).cwiseAbs().maxCoeff() * n2_scale_;
      row_scale_(a) = m > Scalar(0) ? Scalar(1) / m : Scalar(1);
    }
    // Candidate axis sets in priority order (rows of u_i kept).
    static constexpr std::uint32_t kCandidates[5] = {kAxesAll, kAxisRoll | kAxisPitch | kAxisThrust,
                                                     kAxisRoll | kAxisThrust, kAxisPitch | kAxisThrust,
                                                     kAxisThrust};
    B_ = B;
    P_.setZero(num_, 4);
    infeasible_ = true;
    dropped_ = kAxesAll;
    condition_ = std::numeric_limits<Scalar>::infinity();
    yaw_dropped_for_hover_ = false;
    // The rank and condition check of one candidate; on success it becomes the one in use.
    auto take = [&](std::uint32_t keep) -> bool {
      int rows[4];
      int m = 0;
      for (int a = 0; a < 4; ++a)
        if ((keep >> a) & 1u) rows[m++] = a;
      Dyn At(num_, m);  // transpose of the kept rows: num_ x m
      for (int c = 0; c < m; ++c) At.col(c) = An.row(rows[c]).transpose();
      Eigen::JacobiSVD<Dyn> svd(At, Eigen::ComputeThinU | Eigen::ComputeThinV);
      const auto& sv = svd.singularValues();
      const Scalar s_max = sv(0), s_min = sv(m - 1);
      if (!(s_max > Scalar(1e-9)) || !(s_min * options_.max_condition >= s_max)) return false;
      // (An_kept)^+ = (At^+)^T = U S^-1 V^T
      Dyn pinv = svd.matrixU() * sv.cwiseInverse().asDiagonal() * svd.matrixV().transpose();  // num_ x m
      P_.setZero(num_, 4);
      for (int c = 0; c < m; ++c) P_.col(rows[c]) = pinv.col(c) / k_(rows[c]);
      // A failed rotor's row is zero in exact arithmetic (its column of An is); the SVD
      // leaves round-off there (1e-12), which would put B^+ u_i outside the failed rotor's
      // [0, 0] box on every call and send each allocation down the slow path.
      for (int i = 0; i < num_; ++i)
        if ((failed_ >> i) & 1u) P_.row(i).setZero();
      dropped_ = kAxesAll & ~keep;
      condition_ = s_max / s_min;
      infeasible_ = false;
      return true;
    };
    for (std::uint32_t keep : kCandidates)
      if (take(keep)) break;
    if (infeasible_) {
      hover_margin_ = hover_margin_yaw_ = Scalar(-1);
      configuration_ = make_error(Status::kInfeasible, "allocator: the remaining rotors cannot produce thrust");
      return configuration_;
    }
    // Yaw for the hover margin (docs/allocation.md): when all four axes passed the rank
    // check but zero yaw moment at hover leaves less than min_hover_margin, and giving yaw
    // up buys margin, keep roll, pitch and thrust (their pseudo-inverse) instead.
    constexpr std::uint32_t kRpt = kAxisRoll | kAxisPitch | kAxisThrust;
    hover_margin_yaw_ = hover_margin_of(kAxesAll);
    hover_margin_ = dropped_ == 0u ? hover_margin_yaw_ : hover_margin_of(kAxesAll & ~dropped_);
    const Scalar gain_tol = Scalar(1e-4);  // round-off of the two LPs (float too)
    if (dropped_ == 0u && options_.min_hover_margin > Scalar(0) && hover_margin_yaw_ < options_.min_hover_margin) {
      const Scalar m3 = hover_margin_of(kRpt);
      if (m3 >= Scalar(0) && m3 > hover_margin_yaw_ + gain_tol) {
        const Scalar condition4 = condition_;
        Inverse P4 = P_;
        if (take(kRpt)) {
          hover_margin_ = m3;
          yaw_dropped_for_hover_ = true;
        } else {  // roll, pitch, thrust alone ill-conditioned: stay with all four
          P_ = P4;
          condition_ = condition4;
          dropped_ = 0u;
        }
      }
    }
    if (yaw_dropped_for_hover_)
      configuration_ = make_error(Status::kLimited,
                                  "allocator: yaw dropped (failure mask 0x%x): zero yaw moment at hover leaves a rotor "
                                  "margin of %.3f < min_hover_margin %.3f; without yaw %.3f",
                                  failed_, static_cast<double>(hover_margin_yaw_),
                                  static_cast<double>(options_.min_hover_margin), static_cast<double>(hover_margin_));
    else if (dropped_ != 0u)
      configuration_ = make_error(Status::kLimited, "allocator: axes dropped (mask 0x%x) after rotor failure (mask 0x%x)",
                                  dropped_, failed_);
    else
      configuration_ = ok_error();
    return configuration_;
  }

  // Hover margin of the axis set `keep` (AllocatorOptions::min_hover_margin): an LP over
  // the live rotors' normalized n^2, x_i = lo_i + d_i (s + p_i), d_i = hi_i - lo_i:
  //   maximize s  s.t.  sum_i E_a,i d_i p_i + (sum_i E_a,i d_i) s = f_a - sum_i E_a,i lo_i
  //                     (the kept axes a, f = [0, 0, 0, hover_thrust] scaled as lp_stage),
  //                     p_i + q_i + 2 s = 1   (x_i <= hi_i - s d_i),
  //                     p_i, q_i in [0, 3],  s in [-1, 1/2]
  // (p_i >= 0 is x_i >= lo_i + s d_i). -1 when infeasible (or not solved).
  Scalar hover_margin_of(std::uint32_t keep) const {
    detail::LinearProgram<Scalar, 4 + kCapacity, 2 * kCapacity + 1> lp;
    int live[kCapacity];
    int L = 0;
    for (int i = 0; i < num_; ++i)
      if (hi_(i) > lo_(i)) live[L++] = i;
    if (L == 0) return Scalar(-1);
    int m = 0;
    const int s_col = 2 * L;
    lp.cols = 2 * L + 1;
    for (int a = 0; a < 4; ++a) {
      if (!((keep >> a) & 1u)) continue;
      Scalar f = a == 3 ? options_.hover_thrust / k_(a) * row_scale_(a) : Scalar(0);
      Scalar sum = Scalar(0);
      for (int j = 0; j < L; ++j) {
        const int i = live[j];
        const Scalar e = An_(a, i) * n2_scale_ * row_scale_(a);
        const Scalar d = (hi_(i) - lo_(i)) / n2_scale_;
        lp.E[m][j] = e * d;
        lp.E[m][L + j] = Scalar(0);
        sum += e * d;
        f -= e * lo_(i) / n2_scale_;
      }
      lp.E[m][s_col] = sum;
      lp.f[m] = f;
      ++m;
    }
    for (int j = 0; j < L; ++j, ++m) {
      for (int c = 0; c < lp.cols; ++c) lp.E[m][c] = Scalar(0);
      lp.E[m][j] = Scalar(1);
      lp.E[m][L + j] = Scalar(1);
      lp.E[m][s_col] = Scalar(2);
      lp.f[m] = Scalar(1);
    }
    lp.rows = m;
    for (int c = 0; c < 2 * L; ++c) {
      lp.lo[c] = Scalar(0);
      lp.hi[c] = Scalar(3);
      lp.c[c] = Scalar(0);
    }
    lp.lo[s_col] = Scalar(-1);
    lp.hi[s_col] = Scalar(0.5);
    lp.c[s_col] = Scalar(1);
    const auto sol = detail::lp_solve(lp, lp_tol());
    return sol.status == detail::LpStatus::kOptimal ? sol.x[s_col] : Scalar(-1);
  }

  Options options_;
  int num_ = 0;
  bool configured_ = false;
  bool use_lumped_ = false;
  bool infeasible_ = false;
  std::uint32_t failed_ = 0;
  std::uint32_t dropped_ = kAxesAll;
  Matrix A_;           // eq (15), dimensionless
  Matrix B_geometry_;  // diag(J^-1, 1/m) W
  Matrix B_;           // in use (failed columns zero)
  Inverse P_;          // B_^+ with dropped axes' columns zero
  Vector4 k_geometry_ = Vector4::Zero();
  Vector4 k_ = Vector4::Ones();
  Speeds lo_nominal_ = Speeds::Zero(kCapacity), hi_nominal_ = Speeds::Zero(kCapacity);
  Speeds lo_ = Speeds::Zero(kCapacity), hi_ = Speeds::Zero(kCapacity);
  Scalar condition_ = Scalar(0);
  Matrix An_;                                   // diag(k)^-1 B_, dimensionless
  Vector4 row_scale_ = Vector4::Ones();         // 1 / max |An_ row| n2_scale_ (slow path)
  Scalar n2_scale_ = Scalar(1);                 // largest n_max^2 (slow path)
  Scalar hover_margin_ = Scalar(-1);            // of the axes kept
  Scalar hover_margin_yaw_ = Scalar(-1);        // with zero yaw moment held
  bool yaw_dropped_for_hover_ = false;
  Error configuration_ = make_error(Status::kNotAvailable, "allocator: no geometry");
};

using AllocatorD = Allocator<double>;
using AllocatorF = Allocator<float>;

}  // namespace flatrate
