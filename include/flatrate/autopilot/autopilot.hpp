// flatrate — the onboard stack as one embeddable unit (issue 9; the paper's Fig. 3, DESIGN.md 1):
//
//   on_imu ──► PoseEkf prediction (Sec. II-A, 1 kHz)        on_pose / on_position ──► EKF update
//   on_rotor_speeds ──► rotor-failure detection (measured speed far below the command)
//   follow(trajectory) / hold(p, yaw) ──► FlatReference (Sec. IV)
//   tick(t): estimate ─► mode ─► reference ─► outer loop (eq 9-14 | SE(3) | cascade)
//            ─► rate loop ─► u_i ─► Allocator (eq 15-17; yaw given up when a failure demands it)
//            ─► rotor speeds
//
// Used the way an autopilot's scheduler calls it: sensor events as they arrive, tick() at the
// control rate. No heap allocation in any on_* call or in tick(), no exceptions, no printf-family
// formatting in any of them (a failure detected in on_rotor_speeds recomputes the allocation,
// whose messages are built by Message::append*), deterministic (the same calls give the same
// outputs, bit for bit).
// Time is integer microseconds (flatrate::Time, flatrate/time.hpp); the double-second
// overloads are host conveniences. Size: the EKF keeps 256 IMU samples (255 ms of pose
// latency at 1 kHz) and one covariance: Autopilot<float, 6> is about 14 KB (docs/embedded.md).
// The estimator is a template parameter: Autopilot<Scalar, Rotors, ExternalEstimator> holds
// no EKF and flies on the caller's estimate (tick(t, state)).
//
// Modes (AutopilotMode), each with a defined command and a reason in the output:
//   kWaiting          no converged estimate yet (never initialized, or the IMU stream broke):
//                     every rotor at its idle speed n_min;
//   kTracking         following the trajectory given to follow();
//   kHolding          holding a point (hold(), the end of a trajectory, no trajectory, or after
//                     a pose outage ended);
//   kDegradedHold     no pose fused for longer than pose_timeout: hold the position estimated
//                     when it began, on the IMU alone;
//   kDegradedDescent  no pose for longer than descent_timeout: descend at descent_rate; or no
//                     IMU sample accepted for longer than imu_timeout (the watchdog,
//                     kApImuStale): an open-loop descent on the vehicle model (no estimate
//                     can be propagated), until samples are accepted again;
//   kRotorFailure     a rotor is marked failed (set_failure_mask or detected): the reference is
//                     still flown, yaw is given up when the allocation must (follow_heading);
//                     all rotors failed: every command 0, status kInfeasible; a failure the
//                     vehicle cannot hover after: the best the rotors left can do, kInfeasible.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>

#include "flatrate/allocation/allocator.hpp"
#include "flatrate/allocation/rotor_geometry.hpp"
#include "flatrate/autopilot/control_chain.hpp"
#include "flatrate/autopilot/outer_loop.hpp"
#include "flatrate/control/controller_gains.hpp"
#include "flatrate/control/math.hpp"
#include "flatrate/control/types.hpp"
#include "flatrate/estimation/pose_ekf.hpp"
#include "flatrate/status.hpp"
#include "flatrate/time.hpp"
#include "flatrate/trajectory/trajectory.hpp"

#include <type_traits>

namespace flatrate {

/// What the Autopilot is doing (see the file comment for the command of each).
enum class AutopilotMode : int {
  kWaiting = 0,
  kTracking = 1,
  kHolding = 2,
  kDegradedHold = 3,
  kDegradedDescent = 4,
  kRotorFailure = 5,
};

/// Short static name of a mode ("waiting", "tracking", ...).
inline const char* autopilot_mode_name(AutopilotMode m) {
  switch (m) {
    case AutopilotMode::kWaiting: return "waiting";
    case AutopilotMode::kTracking: return "tracking";
    case AutopilotMode::kHolding: return "holding";
    case AutopilotMode::kDegradedHold: return "degraded-hold";
    case AutopilotMode::kDegradedDescent: return "degraded-descent";
    case AutopilotMode::kRotorFailure: return "rotor-failure";
  }
  return "unknown";
}

/// Bits of AutopilotOutput::autopilot_flags (the control flags stay in `flags`).
enum AutopilotFlag : std::uint32_t {
  kApNone = 0,
  kApNotConfigured = 1u << 0,        ///< configure() never succeeded
  kApNoEstimate = 1u << 1,           ///< the estimate is not (yet) usable
  kApPoseStale = 1u << 2,            ///< no pose fused for longer than pose_timeout
  kApRotorFailed = 1u << 3,          ///< failure mask non-zero
  kApYawDropped = 1u << 4,           ///< the allocation gave up yaw: the heading is followed
  kApSaturated = 1u << 5,            ///< the allocation saturated an axis
  kApRejectedInput = 1u << 6,        ///< an event since the last tick was rejected (see counters)
  kApTimeNotIncreasing = 1u << 7,    ///< tick time not after the previous tick: dt = 0 used
  kApNoTrajectory = 1u << 8,         ///< nothing to fly was given: holding the current position
  kApTrajectoryFinished = 1u << 9,   ///< past the end of the trajectory: holding its end
  kApInfeasible = 1u << 10,          ///< no rotor set left that can make thrust
  kApFailureDetected = 1u << 11,     ///< a rotor failure was detected from rotor speeds
  /// An input since the last tick, or this tick's own time, was stamped more than
  /// max_time_jump away from the IMU clock (the newest accepted IMU sample): refused, or the
  /// tick ran at its last good time.
  kApClockJump = 1u << 12,
  /// The IMU clock was restarted (clock_resync_samples consistent samples on a new clock):
  /// the estimate restarted there from the current one, braking to a hold.
  kApClockResync = 1u << 13,
  /// No IMU sample accepted for longer than imu_timeout: the watchdog's controlled descent.
  kApImuStale = 1u << 14,
  /// The EKF's noise model is raised above its options (PoseEkf::noise_adapted(): the pose
  /// innovations were consistently too large for it, e.g. rotor vibration on the IMU); the
  /// status is not lowered for it (docs/autopilot.md).
  kApNoiseAdapted = 1u << 15,
};

/// Options of the Autopilot. validate() says what is wrong.
template <class Scalar = double>
struct AutopilotOptions {
  OuterLoopType outer_loop = OuterLoopType::kInversion;  ///< inversion (default), SE(3) or cascade
  ControllerGains gains;                 ///< tuned defaults of docs/flight.md
  AllocatorOptions<Scalar> allocation;   ///< the allocator's options
  PoseEkfOptions<Scalar> ekf;            ///< noise model and gates of the pose EKF
  /// Initial uncertainty when the estimate starts from a pose (on_pose before initialize())
  /// or from initialize() [m], [m/s], [rad] per axis.
  Scalar initial_sigma_position = Scalar(0.05);
  Scalar initial_sigma_velocity = Scalar(0.05);
  Scalar initial_sigma_attitude = Scalar(0.05);
  /// The estimate counts as converged when the largest position standard deviation of the
  /// EKF is at most this [m].
  Scalar converged_sigma_position = Scalar(0.1);
  // The durations below are integer microseconds (flatrate::Time, e.g. micros(500000)): the
  // onboard clock's unit, checked and compared in integers (no double arithmetic on a
  // Cortex-M4F). The C ABI and Python take them in seconds and round to the microsecond.
  Time pose_timeout = micros(500000);  ///< no pose fused for this long: kDegradedHold [us], > 0
  /// set_reference(): no new reference for this long: brake to a stop and hold [us], (0, 10 s].
  Time reference_timeout = micros(100000);
  /// No pose for this long: kDegradedDescent [us] (> pose_timeout).
  Time descent_timeout = micros(5000000);
  Scalar descent_rate = Scalar(0.5);  ///< sink rate of the controlled descent [m/s]
  /// Deceleration when a pose outage begins: the reference brakes from the estimated velocity
  /// to a stop at this rate, then holds there [m/s^2]. The deceleration is reached at a jerk
  /// of g w_max / 2 (half the roll/pitch rate bound turns the thrust: rate_limit_xy()), not as
  /// a step, which the rate bound would make the vehicle lag.
  Scalar brake_acceleration = Scalar(2);
  /// hold() of a point farther than approach_distance from the estimate is not a step of the
  /// reference (which would fly the vehicle there at its limits): the reference brakes to a
  /// stop at brake_acceleration, then travels the straight line to the point at up to
  /// approach_speed, accelerating and stopping at brake_acceleration (a trapezoidal speed
  /// profile). Nearer points, e.g. a stream of setpoints, are stepped to as given [m], [m/s].
  Scalar approach_distance = Scalar(0.5);
  Scalar approach_speed = Scalar(1);
  /// The inversion loop's roll/pitch rate commands are bounded by the rate from which the
  /// vehicle can brake to rest within this angle, its braking starting one rate-loop time
  /// constant tau = 1 / rate_kp_xy late: w_max tau + w_max^2 / (2 alpha) = rate_brake_angle,
  /// alpha the smallest roll/pitch angular acceleration the allocation achieves at hover
  /// thrust, and at most PositionLimits::rate_max_xy (10 rad/s). A rate the rotors cannot stop in time
  /// overshoots the attitude: in 20-30 m/s gusty wind the FireFly (alpha 48 rad/s^2, 10 rad/s
  /// take 60 deg to stop) limit-cycled into the ground (docs/control.md) [rad].
  Scalar rate_brake_angle = Scalar(0.25);
  /// Rotor failure detection from on_rotor_speeds: rotor i is marked failed once its measured
  /// speed has stayed below failure_speed_fraction of its command for failure_detection_time
  /// while the command was at least twice its idle speed and a tenth of n_max. false: only
  /// set_failure_mask().
  bool detect_rotor_failures = true;
  /// The INDI outer loop's rotors' side corrected towards the speeds on_rotor_speeds() gives;
  /// false (default): its motor model of the achieved command alone (OuterLoopSettings).
  bool indi_measured_rotors = false;
  /// The inversion loop's accelerometer low-pass [Hz] (OuterLoopSettings::accel_filter_hz); 0: off.
  Scalar accel_filter_hz = Scalar(0);
  /// The rotor drag D = diag(d) every outer loop feeds forward [1/s] (OuterLoopSettings::
  /// rotor_drag; flatrate-identify's `drag`); 0 (default): none.
  Eigen::Matrix<Scalar, 3, 1> rotor_drag = Eigen::Matrix<Scalar, 3, 1>::Zero();
  Scalar failure_speed_fraction = Scalar(0.5);
  Time failure_detection_time = micros(50000);  ///< [us], (0, 10 s]
  /// Largest IMU gap bridged by repeating the last sample (in steps of ekf.max_imu_dt); a
  /// longer gap drops the estimate (kWaiting until a pose restarts it) [us], (0, 10 s].
  Time max_imu_gap = micros(1000000);
  /// Lumped parameters k = [k_wx, k_wy, k_wz, k_T] of eq (18) the allocation runs on, e.g.
  /// identified in flight (flatrate-identify, docs/identification.md); all zero (default): the
  /// geometry's own (lumped_parameters()). Each > 0 when set.
  Eigen::Matrix<Scalar, 4, 1> lumped_k = Eigen::Matrix<Scalar, 4, 1>::Zero();
  /// IMU samples beyond these magnitudes on any axis are rejected (counted) as implausible:
  /// beyond the full scale of the usual MEMS IMUs (2000 deg/s, 16 g), a reading there is a
  /// corrupt sample, not a state (a gyro reading of 1e300 rad/s otherwise reached the EKF).
  Scalar max_gyro = Scalar(35);             ///< [rad/s]
  Scalar max_specific_force = Scalar(160);  ///< [m/s^2]
  /// Time over a link (issue 27, N10): an IMU sample stamped more than max_time_jump after
  /// the newest accepted one, or not after it, is refused (counted in imu_rejected and
  /// time_rejected), and so are poses and rotor speeds stamped more than this ahead of
  /// it: one future stamp can never move the clock. A legitimate jump of the sender's clock
  /// (forward or back) is taken once clock_resync_samples refused samples in a row are
  /// consistent with each other (each after the previous by at most ekf.max_imu_dt): the
  /// estimate restarts there from the current one (kApClockResync) [us], (0, 10 s].
  Time max_time_jump = micros(500000);
  int clock_resync_samples = 10;  ///< [1, 1000]
  /// Watchdog: no IMU sample accepted for longer than this: kDegradedDescent (kApImuStale),
  /// open loop, until samples are accepted again [us], (0, 10 s].
  Time imu_timeout = micros(50000);
  /// hold(), set_reference() and follow() refuse points below this height (a trajectory: its
  /// start and end; the planner certifies the rest, plan_flight_trajectory's floor) [m];
  /// -infinity: no check. The default is the ground of a z-up world.
  Scalar floor = Scalar(0);

  /// The vehicle model's part of these options (what configure() builds the model from).
  VehicleModelOptions<Scalar> vehicle() const {
    VehicleModelOptions<Scalar> v;
    v.allocation = allocation;
    v.lumped_k = lumped_k;
    v.rate_brake_angle = rate_brake_angle;
    v.rate_brake_delay = chain().rate_loop_delay();  // the rate loop's lag (1 / rate_kp_xy)
    return v;
  }
  /// The control chain's part (outer loop and gains).
  ControlChainOptions<Scalar> chain() const {
    ControlChainOptions<Scalar> c;
    c.outer_loop = outer_loop;
    c.gains = gains;
    c.settings.indi_measured_rotors = indi_measured_rotors;
    c.settings.accel_filter_hz = accel_filter_hz;
    c.settings.rotor_drag = rotor_drag;
    return c;
  }

  FLATRATE_COLD Error validate() const {
    Error e = ekf.validate();
    if (!e.ok()) return e;
    e = vehicle().validate();  // the allocation options, lumped_k, rate_brake_angle
    if (!e.ok()) return e;
    e = chain().validate();  // every gain finite and >= 0
    if (!e.ok()) return e;
    const Scalar s[4] = {initial_sigma_position, initial_sigma_velocity, initial_sigma_attitude,
                         converged_sigma_position};
    for (Scalar v : s)
      if (!(math::finite(v) && v > Scalar(0)))
        return make_error(Status::kInvalidArgument, "autopilot options: sigmas must be positive and finite");
    const Time zero(0), ten_s(10000000);
    if (!(pose_timeout > zero && descent_timeout > pose_timeout))
      return make_error(Status::kInvalidArgument, "autopilot options: need 0 < pose_timeout < descent_timeout");
    if (!(reference_timeout > zero && reference_timeout <= ten_s))
      return make_error(Status::kInvalidArgument, "autopilot options: reference_timeout must be in (0, 10] s");
    if (!(math::finite(descent_rate) && descent_rate > Scalar(0) && descent_rate <= Scalar(5)))
      return make_error(Status::kInvalidArgument, "autopilot options: descent_rate must be in (0, 5] m/s");
    if (!(math::finite(brake_acceleration) && brake_acceleration >= Scalar(0.1) && brake_acceleration <= Scalar(20)))
      return make_error(Status::kInvalidArgument, "autopilot options: brake_acceleration must be in [0.1, 20] m/s^2");
    if (!(math::finite(approach_distance) && approach_distance >= Scalar(0) && math::finite(approach_speed) &&
          approach_speed >= Scalar(0.05) && approach_speed <= Scalar(20)))
      return make_error(Status::kInvalidArgument,
                        "autopilot options: need approach_distance >= 0 and approach_speed in [0.05, 20] m/s");
    if (!(math::finite(failure_speed_fraction) && failure_speed_fraction > Scalar(0) &&
          failure_speed_fraction < Scalar(1)))
      return make_error(Status::kInvalidArgument, "autopilot options: failure_speed_fraction must be in (0, 1)");
    if (!(failure_detection_time > zero && failure_detection_time <= ten_s))
      return make_error(Status::kInvalidArgument, "autopilot options: failure_detection_time must be in (0, 10] s");
    if (!(max_imu_gap > zero && max_imu_gap <= ten_s))
      return make_error(Status::kInvalidArgument, "autopilot options: max_imu_gap must be in (0, 10] s");
    if (!(math::finite(max_gyro) && max_gyro > Scalar(0) && math::finite(max_specific_force) &&
          max_specific_force > Scalar(0)))
      return make_error(Status::kInvalidArgument,
                        "autopilot options: max_gyro and max_specific_force must be positive and finite");
    if (!(max_time_jump > zero && max_time_jump <= ten_s))
      return make_error(Status::kInvalidArgument, "autopilot options: max_time_jump must be in (0, 10] s");
    if (!(clock_resync_samples >= 1 && clock_resync_samples <= 1000))
      return make_error(Status::kInvalidArgument, "autopilot options: clock_resync_samples must be in 1..1000");
    if (!(imu_timeout > zero && imu_timeout <= ten_s))
      return make_error(Status::kInvalidArgument, "autopilot options: imu_timeout must be in (0, 10] s");
    if (!(floor < Scalar(1e6)))  // NaN (false) or above any hold point: refused
      return make_error(Status::kInvalidArgument, "autopilot options: floor must be below 1e6 m or -infinity");
    return ok_error();
  }
};

/// What a tick produces besides the rotor commands: the same for every rotor count (the
/// rotor-count-independent part of the Autopilot fills it, detail::AutopilotCore).
template <class Scalar = double>
struct AutopilotReport {
  AutopilotMode mode = AutopilotMode::kWaiting;
  const char* reason = "";               ///< why this mode (static storage, never null)
  /// kOk; kLimited (a limit, a saturation, a degraded mode or a failure: usable); kNotAvailable
  /// (waiting: idle command); kInfeasible (no rotor left); kInvalidArgument (a safe command).
  Status status = Status::kNotAvailable;
  std::uint32_t flags = kFlagNone;       ///< ControlFlag bits of the outer and rate loops
  std::uint32_t autopilot_flags = kApNone;  ///< AutopilotFlag bits
  std::uint32_t saturated = 0;           ///< AxisBit: axes reduced by the allocation
  std::uint32_t dropped = 0;             ///< AxisBit: axes given up (failures)
  std::uint32_t failure_mask = 0;        ///< rotors treated as failed (bit i: rotor i+1)
  RateThrustCommand<Scalar> rate_thrust; ///< body rates and thrust (eq 13-14)
  VirtualInput<Scalar> u_i = VirtualInput<Scalar>::Zero();       ///< asked of the allocation
  VirtualInput<Scalar> achieved = VirtualInput<Scalar>::Zero();  ///< what the speeds produce (model)
  FlatReference<Scalar> reference;       ///< the reference flown this tick
  VehicleState<Scalar> state;            ///< the estimate the controller saw
};

/// What one tick produces: the report and the rotor commands. Always finite: every rotor
/// command is in [0, n_max].
template <class Scalar = double, int Rotors = Eigen::Dynamic>
struct AutopilotOutput : AutopilotReport<Scalar> {
  static constexpr int kCapacity = Rotors == Eigen::Dynamic ? kMaxRotors : Rotors;
  using Speeds = Eigen::Matrix<Scalar, Rotors, 1, Eigen::ColMajor, kCapacity, 1>;
  Speeds n;                              ///< rotor speed commands [rad/s] (failed rotors 0)
};


/// Counters of the inputs (for status messages and the LCM bridge's rejected_messages).
struct AutopilotCounters {
  std::uint64_t imu = 0, imu_rejected = 0;
  std::uint64_t poses = 0, poses_fused = 0, poses_rejected = 0;
  std::uint64_t rotor_speeds = 0, rotor_speeds_rejected = 0;
  std::uint64_t ticks = 0;
  /// Inputs refused for their time stamp (part of the *_rejected above): an IMU sample not
  /// after the newest accepted one or more than max_time_jump after it, a pose or rotor
  /// speeds more than max_time_jump ahead of it.
  std::uint64_t time_rejected = 0;
  std::uint64_t clock_resyncs = 0;  ///< restarts of the IMU clock (kApClockResync)
  /// Poses (and positions) the EKF's chi-square gate rejected (PoseEkfCounters::gated).
  std::uint64_t poses_gated = 0;
  /// Times the EKF raised its noise model (kApNoiseAdapted; PoseEkfCounters::adaptations).
  std::uint64_t noise_adaptations = 0;
  /// Restarts of the EKF's position and velocity from the next pose after a run of gated
  /// ones (PoseEkfCounters::reinitialized).
  std::uint64_t pose_reinits = 0;
};

/// The estimator slot of an Autopilot whose caller brings the estimate (tick(t, state)): it
/// holds nothing, so the Autopilot carries no EKF memory; on_imu / on_pose / on_position
/// return kNotAvailable.
struct ExternalEstimator {};

namespace detail {

/// Everything of the Autopilot that does not depend on the rotor count: the estimator, the
/// clock rules, the reference (trajectory, hand-over, hold, braking, approach, the caller's
/// stream), the modes and the rotor-failure detection. Autopilot<Scalar, Rotors, Estimator>
/// adds the control chain on top, itself runtime-sized (Autopilot::Chain): firmware that flies
/// vehicles with different rotor counts links all of it once (docs/embedded.md).
template <class Scalar, class Estimator>
class AutopilotCore {
 public:
  using Vector3 = Eigen::Matrix<Scalar, 3, 1>;
  using Quaternion = Eigen::Quaternion<Scalar>;
  using Options = AutopilotOptions<Scalar>;
  using Ekf = Estimator;
  /// The control chain: runtime-sized for every Autopilot (see the Autopilot's comment).
  using Chain = ControlChain<Scalar>;
  /// True when the Autopilot runs its own EKF.
  static constexpr bool kHasEkf = !std::is_same<Estimator, ExternalEstimator>::value;
  /// hold() refuses points farther than this from the origin on any axis [m] (1000 km: a
  /// coordinate beyond it is a corrupt input, and its square would overflow float).
  static constexpr double kMaxHoldCoordinate = 1e6;

  FLATRATE_COLD AutopilotCore() = default;
  AutopilotCore(const AutopilotCore&) = delete;
  AutopilotCore& operator=(const AutopilotCore&) = delete;

  bool configured() const { return configured_; }
  const Options& options() const { return options_; }
  int num_rotors() const { return num_; }

  /// Measured rotor speeds [rad/s] at t (num must equal the rotor count): rotor-failure
  /// detection (options.detect_rotor_failures), and with the INDI outer loop and
  /// options.indi_measured_rotors the correction of its motor model (ControlChain::observe_rotor_speeds). kInvalidArgument (rejected, counted) for a
  /// wrong count or non-finite or negative values; kLimited when a failure was detected now.
  Status on_rotor_speeds(Time t, const Scalar* n, int num) {
    std::uint32_t found = 0;
    const Status s = detect_failures(t, n, num, &found);
    if (s == Status::kOk) chain_.observe_rotor_speeds(n, num);  // INDI's rotors' side (others: no-op)
    if (found == 0u) return s;
    detected_ |= found;
    chain_.set_failure_mask_status(failure_mask_ | found);  // found names only its rotors
    failure_mask_ |= found;
    below_since_reset();
    set_brake_jerk();  // the rate bound follows the rotors left
    return Status::kLimited;
  }
  /// on_rotor_speeds() with t in seconds (host convenience).
  Status on_rotor_speeds(double t, const Scalar* n, int num) {
    return on_rotor_speeds(from_seconds(t), n, num);
  }

  /// Rotors known to have failed (bit i: rotor i+1); 0 clears. kInvalidArgument (nothing
  /// changes) for bits naming rotors the vehicle does not have; kLimited when axes were
  /// given up; kInfeasible when no rotor set is left that can make thrust, or the rotors left
  /// cannot hover (the mask is in use all the same: the ticks say kInfeasible).
  Error set_failure_mask(std::uint32_t mask) {
    if (!configured_) return error_text(Status::kNotAvailable, "autopilot: configure() first");
    const std::uint32_t valid = num_ >= 32 ? ~0u : ((1u << num_) - 1u);
    if ((mask & ~valid) != 0u)
      return failure_mask_beyond("autopilot", mask, num_);
    return apply_failure_mask(mask);
  }

  const Allocator<Scalar>& allocator() const { return chain_.allocator(); }
  /// The control chain (outer loop, rate loop, allocation) and its vehicle model.
  const Chain& chain() const { return chain_; }
  /// The roll/pitch rate bound of the inversion loop (AutopilotOptions::rate_brake_angle) [rad/s].
  Scalar rate_limit_xy() const { return chain_.rate_limit_xy(); }
  /// The smallest roll/pitch angular acceleration the allocation achieves at hover [rad/s^2].
  Scalar roll_pitch_authority() const { return chain_.roll_pitch_authority(); }

  /// Start the estimate at a known state at time t (sigmas from the options).
  FLATRATE_COLD Error initialize(Time t, const Vector3& p_W, const Quaternion& q_WB,
                                 const Vector3& v_W = Vector3::Zero()) {
    if (!configured_) return error_text(Status::kNotAvailable, "autopilot: configure() first");
    if (!valid_time(t)) return error_text(Status::kInvalidArgument, "autopilot: initialize: time out of range");
    if constexpr (!kHasEkf) {
      return error_text(Status::kNotAvailable, "autopilot: initialize: no EKF (ExternalEstimator)");
    } else {
      PoseEkfInitialState<Scalar> init;
      init.t = t;
      init.p_W = p_W;
      init.v_W = v_W;
      init.q_WB = q_WB;
      init.sigma_position = options_.initial_sigma_position;
      init.sigma_velocity = options_.initial_sigma_velocity;
      init.sigma_attitude = options_.initial_sigma_attitude;
      Error e = ekf_.restart(init);  // the options were validated by configure()
      if (!e.ok()) return e;
      estimate_ok_ = true;
      converged_once_ = false;
      last_imu_t_ = t;
      have_imu_ = true;
      initialized_at_ = t;
      return ok_error();
    }
  }
  /// initialize() with t in seconds (host convenience).
  Error initialize(double t, const Vector3& p_W, const Quaternion& q_WB, const Vector3& v_W = Vector3::Zero()) {
    Time tt;
    if (!Time::from_seconds(t, &tt))
      return error_text(Status::kInvalidArgument, "autopilot: initialize: time not finite");
    return initialize(tt, p_W, q_WB, v_W);
  }

  /// An IMU sample: body rate w_B [rad/s] and specific force f_B [m/s^2] at time t [s].
  /// kInvalidArgument (rejected, counted) for non-finite values, values beyond max_gyro /
  /// max_specific_force, or a time not after the last sample; kLimited for a gap bridged by repeating this sample; kNotAvailable when the gap
  /// was too long and the estimate was dropped.
  Status on_imu(Time t, const Vector3& w_B, const Vector3& f_B) {
    ++counters_.imu;
    if (!configured_) return reject_imu();
    if constexpr (!kHasEkf) {
      return Status::kNotAvailable;
    } else {
      if (!(valid_time(t) && detail::nan_probe(w_B) + detail::nan_probe(f_B) == Scalar(0))) return reject_imu();
      if (!(w_B.cwiseAbs().maxCoeff() <= options_.max_gyro && f_B.cwiseAbs().maxCoeff() <= options_.max_specific_force))
        return reject_imu();  // beyond the sensor's range: corrupt
      // Time: after the newest accepted sample by at most max_time_jump, or refused; a run
      // of refused samples consistent with each other is a new clock (resync_clock).
      bool resync = false;
      if (have_imu_ && !(t > last_imu_t_ && t.us - last_imu_t_.us <= options_.max_time_jump.us)) {
        const bool consistent = resync_run_ > 0 && t > resync_last_ && t.us - resync_last_.us <= max_imu_dt_us_;
        resync_run_ = consistent ? resync_run_ + 1 : 1;
        resync_last_ = t;
        if (resync_run_ < options_.clock_resync_samples) {
          ++counters_.time_rejected;
          clock_jump_ = true;
          return reject_imu();
        }
        resync = true;
      }
      resync_run_ = 0;
      if (resync && !(t > last_imu_t_ && t.us - last_imu_t_.us <= options_.max_imu_gap.us)) return resync_clock(t);
      if (!estimate_ok_) {  // nothing to propagate yet: remember the time
        last_imu_t_ = t;
        have_imu_ = true;
        return Status::kNotAvailable;
      }
      if (imu_gap_) return restart_after_imu_gap(t);  // the watchdog's descent was flown
      const std::int64_t gap = t.us - last_imu_t_.us;
      if (gap > options_.max_imu_gap.us) {
        estimate_ok_ = false;  // kWaiting until a pose restarts the filter
        last_imu_t_ = t;
        return Status::kNotAvailable;
      }
      // A gap longer than the EKF's max_imu_dt is bridged by repeating this sample in equal
      // steps (integer microseconds: the last step takes the remainder).
      // gap <= max_imu_gap (<= 10 s): 32-bit arithmetic (a 64-bit division is a library call
      // on a 32-bit core).
      const std::int32_t gap32 = static_cast<std::int32_t>(gap);
      const std::int32_t max_dt = static_cast<std::int32_t>(max_imu_dt_us_);
      Status st = Status::kOk;
      std::int32_t steps = 1, step_us = gap32;
      if (gap32 > max_dt) {
        steps = gap32 / max_dt + 1;
        step_us = gap32 / steps;
        st = Status::kLimited;
      }
      for (std::int32_t k = 0; k < steps; ++k) {
        const Time dt(k + 1 < steps ? step_us : gap32 - step_us * (steps - 1));
        const Error e = ekf_.predict(w_B, f_B, dt);
        if (!e.ok()) {
          estimate_ok_ = false;
          last_imu_t_ = t;
          ++counters_.imu_rejected;
          rejected_since_tick_ = true;
          return e.status;
        }
      }
      last_imu_t_ = t;
      return st;
    }
  }
  /// on_imu() with t in seconds (host convenience; a non-finite t is rejected).
  Status on_imu(double t, const Vector3& w_B, const Vector3& f_B) { return on_imu(from_seconds(t), w_B, f_B); }

  /// A pose measured at t_sample [s] (motion capture; may arrive late): position p_W [m] and
  /// attitude q_WB. Before any estimate exists it starts the filter there (at rest).
  /// kOk when fused; kLimited for a gated outlier; negative (rejected, counted) for bad input,
  /// an out-of-order or too old sample.
  Status on_pose(Time t_sample, const Vector3& p_W, const Quaternion& q_WB) {
    ++counters_.poses;
    if (!configured_ || !valid_time(t_sample)) return reject_pose(Status::kInvalidArgument);
    if (ahead_of_clock(t_sample)) return reject_pose(Status::kInvalidArgument);
    if constexpr (!kHasEkf) {
      return Status::kNotAvailable;
    } else {
      if (!estimate_ok_) {
        if (!have_imu_) return reject_pose(Status::kNotAvailable);  // no clock yet: wait for the IMU
        const Error e = initialize(last_imu_t_, p_W, q_WB);
        if (!e.ok()) return reject_pose(e.status);
        ++initial_poses_;
        return Status::kOk;
      }
      return pose_result(ekf_.update_pose(p_W, q_WB, t_sample));
    }
  }
  /// on_pose() with t_sample in seconds (host convenience).
  Status on_pose(double t_sample, const Vector3& p_W, const Quaternion& q_WB) {
    return on_pose(from_seconds(t_sample), p_W, q_WB);
  }

  /// A position-only measurement at t_sample. Needs a running estimate (kNotAvailable
  /// before: a position cannot start the attitude).
  Status on_position(Time t_sample, const Vector3& p_W) {
    ++counters_.poses;
    if (!configured_ || !valid_time(t_sample)) return reject_pose(Status::kInvalidArgument);
    if (ahead_of_clock(t_sample)) return reject_pose(Status::kInvalidArgument);
    if constexpr (!kHasEkf) {
      return Status::kNotAvailable;
    } else {
      if (!estimate_ok_) return reject_pose(Status::kNotAvailable);
      return pose_result(ekf_.update_position(p_W, t_sample));
    }
  }
  /// on_position() with t_sample in seconds (host convenience).
  Status on_position(double t_sample, const Vector3& p_W) { return on_position(from_seconds(t_sample), p_W); }

  /// Fly a trajectory: its time 0 is t_start [s] on the autopilot's clock. Before t_start the
  /// reference holds the trajectory's start, after its end the end. Only a pointer is kept:
  /// the trajectory must stay alive and unchanged until the next follow() or hold(). Three
  /// dimensions: the yaw reference stays what it was (0, or the last hold()'s); four: its yaw.
  template <int N>
  Error follow(const trajectory::Trajectory<N, Scalar>& trajectory, Time t_start) {
    if (trajectory.empty() || trajectory.dims() < 3)
      return error_text(Status::kInvalidArgument, "autopilot: follow: empty trajectory or fewer than 3 dimensions");
    return follow(&sample_thunk<N>, &trajectory, trajectory.total_time(), trajectory.dims() >= 4, t_start);
  }
  /// follow() with t_start in seconds (host convenience).
  template <int N>
  Error follow(const trajectory::Trajectory<N, Scalar>& trajectory, double t_start) {
    return follow(trajectory, from_seconds(t_start));
  }

  /// A reference source: the sample (p, v, a, j, snap, yaw, yaw rate) of `context` at time t
  /// in [0, duration]. Must not allocate, throw or block (it runs inside tick()).
  using Sampler = trajectory::Sample<Scalar> (*)(const void* context, Scalar t);

  /// Fly any reference source over [0, duration] [s] starting at t_start on the autopilot's
  /// clock (as follow(trajectory) does). has_yaw: take yaw from the samples. The context must
  /// stay valid until the next follow() or hold().
  FLATRATE_COLD Error follow(Sampler sampler, const void* context, Scalar duration, bool has_yaw,
                             Time t_start) {
    if (!configured_) return error_text(Status::kNotAvailable, "autopilot: configure() first");
    if (sampler == nullptr) return error_text(Status::kInvalidArgument, "autopilot: follow: no sampler");
    if (!valid_time(t_start) || !(math::finite(duration) && duration >= Scalar(0)))
      return error_text(Status::kInvalidArgument, "autopilot: follow: start time or duration not finite");
    const trajectory::Sample<Scalar> s0 = sampler(context, Scalar(0));
    const trajectory::Sample<Scalar> s1 = sampler(context, duration);
    if (!(detail::nan_probe(s0.p) + detail::nan_probe(s1.p) + (s0.yaw - s0.yaw) == Scalar(0)))
      return error_text(Status::kInvalidArgument, "autopilot: follow: trajectory not finite");
    if (!(s0.p.cwiseAbs().maxCoeff() <= Scalar(kMaxHoldCoordinate) &&
          s1.p.cwiseAbs().maxCoeff() <= Scalar(kMaxHoldCoordinate)))
      return error_text(Status::kInvalidArgument, "autopilot: follow: trajectory ends beyond 1e6 m of the origin");
    if (!(s0.p.z() >= options_.floor && s1.p.z() >= options_.floor))
      return error_text(Status::kInvalidArgument, "autopilot: follow: trajectory starts or ends below the floor");
    trajectory_ = context;
    sample_ = sampler;
    traj_duration_ = duration;
    traj_has_yaw_ = has_yaw;
    t_start_ = t_start;
    follow_ = true;
    pending_ = false;
    stream_ = false;
    hold_set_ = false;
    approach_pending_ = false;
    approach_L_ = Scalar(0);
    return ok_error();
  }
  /// follow(sampler, ...) with t_start in seconds (host convenience).
  Error follow(Sampler sampler, const void* context, Scalar duration, bool has_yaw, double t_start) {
    return follow(sampler, context, duration, has_yaw, from_seconds(t_start));
  }

  /// Replanning in flight (issue 25 part 5): the reference of the trajectory being followed at
  /// time t on the autopilot's clock, p, v, a, j, snap and yaw with its rate and acceleration
  /// (a three-dimensional trajectory: the held yaw at rest). Plan the next trajectory from it
  /// (trajectory::StartState::from_sample, fix_start_state) and give it to handover(). The
  /// trajectory's own sample, also while a degraded mode flies something else.
  /// kNotAvailable when no trajectory is followed (a hold, the caller's reference);
  /// kInvalidArgument for t outside [t_start, t_start + duration] of the trajectory.
  Error reference_at(Time t, trajectory::Sample<Scalar>* out) const {
    if (!follow_ || sample_ == nullptr)
      return error_text(Status::kNotAvailable, "autopilot: reference_at: no trajectory is being followed");
    if (!valid_time(t)) return error_text(Status::kInvalidArgument, "autopilot: reference_at: time not finite");
    const bool next = pending_ && t.us >= pending_t_.us;  // after a pending hand-over: the new trajectory's
    const Scalar tau = span_seconds<Scalar>(t, next ? pending_t_ : t_start_);
    if (!(tau >= Scalar(0) && tau <= (next ? pending_duration_ : traj_duration_)))
      return error_text(Status::kInvalidArgument,
                        "autopilot: reference_at: time outside the current trajectory [t_start, t_start + duration]");
    trajectory::Sample<Scalar> s = next ? pending_sampler_(pending_context_, tau) : sample_(trajectory_, tau);
    if (!(next ? pending_has_yaw_ : traj_has_yaw_)) {
      s.yaw = yaw_;
      s.yaw_rate = Scalar(0);
      s.yaw_acceleration = Scalar(0);
    }
    s.follow_heading = false;
    *out = s;
    return ok_error();
  }
  /// reference_at() with t in seconds (host convenience).
  Error reference_at(double t, trajectory::Sample<Scalar>* out) const { return reference_at(from_seconds(t), out); }

  /// Hand over from the trajectory being followed to `next` at time t: next's time 0 is t on
  /// the autopilot's clock, and it must start at reference_at(t), so that no derivative up to
  /// snap (and yaw to its acceleration) steps (issue 25 part 5). The current trajectory is
  /// flown until t, the new one from the first tick at or after t (a hand-over ahead of time,
  /// e.g. one planned while the vehicle flies on, waits: handover_pending()). kInvalidArgument,
  /// and the current trajectory goes on, when t is outside it or before the last tick (the
  /// reference has moved on), when next's start differs from reference_at(t) by more than about
  /// 1e-6 relative in a derivative (named), or when another hand-over is pending before t (a
  /// pending one after t is replaced); kNotAvailable when no trajectory is followed (use
  /// follow()). Only pointers are kept: both trajectories must stay alive and unchanged until
  /// the hand-over has happened and the next follow(), handover() or hold().
  template <int N>
  Error handover(const trajectory::Trajectory<N, Scalar>& next, Time t) {
    if (next.empty() || next.dims() < 3)
      return error_text(Status::kInvalidArgument, "autopilot: handover: empty trajectory or fewer than 3 dimensions");
    return handover(&sample_thunk<N>, &next, next.total_time(), next.dims() >= 4, t);
  }
  /// handover() with t in seconds (host convenience).
  template <int N>
  Error handover(const trajectory::Trajectory<N, Scalar>& next, double t) {
    return handover(next, from_seconds(t));
  }
  /// handover() of any reference source (see follow(sampler, ...)).
  FLATRATE_COLD Error handover(Sampler sampler, const void* context, Scalar duration, bool has_yaw,
                               Time t) {
    if (sampler == nullptr) return error_text(Status::kInvalidArgument, "autopilot: handover: no sampler");
    trajectory::Sample<Scalar> now;
    {
      const Error e = reference_at(t, &now);
      if (!e.ok()) {
        if (e.status == Status::kInvalidArgument)
          return error_text(Status::kInvalidArgument,
                            "autopilot: handover: time not finite or outside the current trajectory");
        return error_text(e.status, "autopilot: handover: no trajectory is being followed (use follow())");
      }
    }
    if (have_tick_ && t.us < last_tick_t_.us)
      return error_text(Status::kInvalidArgument,
                        "autopilot: handover: time before the last tick (the reference has moved on)");
    if (!(math::finite(duration) && duration >= Scalar(0)))
      return error_text(Status::kInvalidArgument, "autopilot: handover: duration not finite");
    const trajectory::Sample<Scalar> s = sampler(context, Scalar(0));
    const Scalar tol = std::max(Scalar(1e-6), Scalar(64) * std::numeric_limits<Scalar>::epsilon());
    auto differs = [tol](const Vector3& a, const Vector3& b) {
      return !((a - b).norm() <= tol * (Scalar(1) + b.norm()));
    };
    auto differs1 = [tol](Scalar a, Scalar b) { return !(std::abs(a - b) <= tol * (Scalar(1) + std::abs(b))); };
    const char* step = nullptr;
    if (differs(s.p, now.p)) step = "position";
    else if (differs(s.v, now.v)) step = "velocity";
    else if (differs(s.a, now.a)) step = "acceleration";
    else if (differs(s.j, now.j)) step = "jerk";
    else if (differs(s.snap, now.snap)) step = "snap";
    else if (has_yaw && (differs1(s.yaw, now.yaw) || differs1(s.yaw_rate, now.yaw_rate) ||
                         differs1(s.yaw_acceleration, now.yaw_acceleration)))
      step = "yaw";
    if (step != nullptr)
      return make_error(Status::kInvalidArgument,
                        "autopilot: handover: the new trajectory does not start at the reference at t: its %s "
                        "steps (plan it from reference_at(t))",
                        step);
    const trajectory::Sample<Scalar> s1 = sampler(context, duration);
    if (!(detail::nan_probe(s1.p) == Scalar(0) && s1.p.cwiseAbs().maxCoeff() <= Scalar(kMaxHoldCoordinate)))
      return error_text(Status::kInvalidArgument, "autopilot: handover: the trajectory ends beyond 1e6 m or not finite");
    if (!(s1.p.z() >= options_.floor))
      return error_text(Status::kInvalidArgument, "autopilot: handover: the trajectory ends below the floor");
    if (pending_ && t.us >= pending_t_.us)
      return error_text(Status::kInvalidArgument,
                        "autopilot: handover: another hand-over is pending at an earlier time; hand over after it");
    // The current trajectory is flown up to t, the new one from the first tick at or after t.
    pending_ = true;
    pending_context_ = context;
    pending_sampler_ = sampler;
    pending_duration_ = duration;
    pending_has_yaw_ = has_yaw;
    pending_t_ = t;
    return ok_error();
  }
  /// True from a handover() until the first tick at or after its time (both trajectories must
  /// stay alive until then).
  bool handover_pending() const { return pending_; }
  /// handover(sampler, ...) with t in seconds (host convenience).
  Error handover(Sampler sampler, const void* context, Scalar duration, bool has_yaw, double t) {
    return handover(sampler, context, duration, has_yaw, from_seconds(t));
  }

  /// Hold position p_W [m] with heading yaw [rad] (ends any trajectory). A point farther than
  /// options.approach_distance from the estimate at the next tick is approached at bounded
  /// speed and acceleration (AutopilotOptions::approach_speed), not stepped to.
  FLATRATE_COLD Error hold(const Vector3& p_W, Scalar yaw) {
    if (!configured_) return make_error(Status::kNotAvailable, "autopilot: configure() first");
    if (!(detail::nan_probe(p_W) == Scalar(0) && math::finite(yaw) && yaw < Scalar(1e6) && yaw > Scalar(-1e6)))
      return make_error(Status::kInvalidArgument, "autopilot: hold: point or yaw not finite");
    if (!(p_W.cwiseAbs().maxCoeff() <= Scalar(kMaxHoldCoordinate)))
      return make_error(Status::kInvalidArgument, "autopilot: hold: point beyond %g m of the origin on an axis",
                        kMaxHoldCoordinate);
    if (!(p_W.z() >= options_.floor))
      return make_error(Status::kInvalidArgument, "autopilot: hold: z = %g m is below the floor (%g m)",
                        message_arg(p_W.z()), message_arg(options_.floor));
    hold_p_ = p_W;
    brake_T_ = Scalar(0);
    approach_L_ = Scalar(0);
    approach_pending_ = true;  // near or far: decided at the next tick, from the estimate
    yaw_ = yaw;
    hold_set_ = true;
    follow_ = false;
    pending_ = false;
    stream_ = false;
    trajectory_ = nullptr;
    return ok_error();
  }

  /// Fly a reference the caller supplies, e.g. a setpoint stream from another planner or a
  /// ground station, valid from time t: p, v, a, j, snap, yaw, yaw rate and yaw acceleration
  /// are flown as given until the next set_reference(). Ends a trajectory or a hold. When no
  /// new one arrives within options.reference_timeout, the reference brakes from the last
  /// one's position and velocity to a stop (at brake_acceleration) and holds there, as when a
  /// pose outage begins. kInvalidArgument (nothing changes) for a non-finite field, a
  /// position beyond kMaxHoldCoordinate, or a time before the previous reference's;
  /// kNotAvailable before configure().
  Error set_reference(Time t, const FlatReference<Scalar>& reference) {
    if (!configured_) return error_text(Status::kNotAvailable, "autopilot: configure() first");
    const FlatReference<Scalar>& r = reference;
    if (!valid_time(t))
      return error_text(Status::kInvalidArgument, "autopilot: set_reference: time not finite");
    if (!(detail::nan_probe(r.p) + detail::nan_probe(r.v) + detail::nan_probe(r.a) + detail::nan_probe(r.j) +
              detail::nan_probe(r.snap) + detail::nan_probe_scalar(r.yaw) + detail::nan_probe_scalar(r.yaw_rate) +
              detail::nan_probe_scalar(r.yaw_acceleration) ==
          Scalar(0)))
      return error_text(Status::kInvalidArgument, "autopilot: set_reference: reference not finite");
    if (!(r.p.cwiseAbs().maxCoeff() <= Scalar(kMaxHoldCoordinate) && r.yaw < Scalar(1e6) && r.yaw > Scalar(-1e6)))
      return error_text(Status::kInvalidArgument,
                        "autopilot: set_reference: position beyond 1e6 m of the origin or |yaw| >= 1e6 rad");
    if (!(r.p.z() >= options_.floor))
      return error_text(Status::kInvalidArgument, "autopilot: set_reference: position below the floor");
    if (stream_ && t < stream_t_)
      return error_text(Status::kInvalidArgument, "autopilot: set_reference: time before the previous reference's");
    stream_ref_ = r;
    stream_t_ = t;
    stream_ = true;
    follow_ = false;
    pending_ = false;
    trajectory_ = nullptr;
    hold_set_ = false;
    approach_pending_ = false;
    approach_L_ = Scalar(0);
    brake_T_ = Scalar(0);
    return ok_error();
  }
  /// set_reference() with t in seconds (host convenience).
  Error set_reference(double t, const FlatReference<Scalar>& reference) {
    return set_reference(from_seconds(t), reference);
  }

  std::uint32_t failure_mask() const { return failure_mask_; }
  /// Rotors the autopilot found failed from their speeds (subset of failure_mask()).
  std::uint32_t detected_failures() const { return detected_; }
  /// The counters; poses_fused includes the poses the EKF fused after queuing them.
  AutopilotCounters counters() const {
    AutopilotCounters c = counters_;
    c.poses_fused = initial_poses_;
    if constexpr (kHasEkf) {
      c.poses_fused += ekf_.counters().fused;
      c.poses_gated = ekf_.counters().gated;
      c.noise_adaptations = ekf_.counters().adaptations;
      c.pose_reinits = ekf_.counters().reinitialized;
    }
    return c;
  }
  const Ekf& ekf() const { return ekf_; }
  /// True when the EKF runs and its position uncertainty is below converged_sigma_position.
  bool estimate_converged() const { return estimate_ok_ && converged(); }
  /// Capture time of the newest pose the EKF fused (its start counts as one).
  Time last_pose_time() const {
    if constexpr (kHasEkf) return ekf_.last_fused_time() > initialized_at_ ? ekf_.last_fused_time() : initialized_at_;
    return initialized_at_;
  }
  /// The IMU clock: the time of the newest accepted IMU sample (or of initialize()); Time(0)
  /// before the first. The LCM autopilot's status and waypoint plans run on it.
  Time imu_time() const { return have_imu_ ? last_imu_t_ : Time(0); }
  /// True when the EKF runs and has converged since it started (what tick() requires).
  bool estimate_usable() const { return estimate_ok_ && (converged_once_ || converged()); }
  /// The estimate in the controllers' form (meaningful when estimate_converged()).
  VehicleState<Scalar> estimate() const {
    VehicleState<Scalar> s;
    if constexpr (kHasEkf) {
      const PoseEkfEstimate<Scalar> e = ekf_.estimate();
      s.p_W = e.p_W;
      s.v_W = e.v_W;
      s.q_WB = e.q_WB;
      s.a_W = e.a_W;
      s.w_B = e.w_B;
    }
    return s;
  }

 protected:
  ~AutopilotCore() = default;

  // configure() of an Autopilot for `rotors` rotors (Eigen::Dynamic: any count).
  FLATRATE_COLD Error configure_chain(const RotorGeometry<Scalar>& geometry, const Options& options, int rotors) {
    Error e = options.validate();
    if (!e.ok()) return e;
    // The vehicle, derived once (VehicleModel), and the one control chain on it.
    VehicleModel<Scalar> model;
    e = model.build(geometry, options.vehicle());
    if (!usable(e.status)) return e;
    if (rotors != Eigen::Dynamic && model.num_rotors() != rotors)
      return make_error(Status::kInvalidArgument, "autopilot built for %d rotors, geometry has %d", rotors,
                        model.num_rotors());
    e = chain_.configure(model, options.chain());
    if (!e.ok()) return e;
    e = configure_core(geometry, options);
    if (!e.ok()) return e;
    chain_.reset();
    set_brake_jerk();
    return ok_error();
  }

  Error apply_failure_mask(std::uint32_t mask) {
    const Error e = chain_.set_failure_mask(mask);
    failure_mask_ = mask;
    below_since_reset();
    set_brake_jerk();  // the rate bound follows the rotors left
    return e;
  }
  // The braking reference's jerk: half the roll/pitch rate bound turning the thrust g.
  void set_brake_jerk() { brake_jerk_limit_ = Scalar(0.5) * Scalar(kGravity) * chain_.rate_limit_xy(); }

  // One tick (the Autopilot's tick() for every rotor count: one body, out of line): the report
  // and the rotor speed commands n[0, num_rotors()), which the caller zeroed (not configured:
  // left so).
  FLATRATE_NOINLINE void step_into(Time t, const VehicleState<Scalar>* external, AutopilotReport<Scalar>* out,
                                   Scalar* n) {
    TickPlan plan;
    switch (prepare_tick(t, external, chain_.allocator().dropped_axes(), out, &plan)) {
      case TickStage::kNotConfigured:
        return;
      case TickStage::kWaiting:
        // idle: every live rotor at n_min (the motors armed, no lift to speak of)
        for (int i = 0; i < num_; ++i) n[i] = ((failure_mask_ >> i) & 1u) ? Scalar(0) : geometry_.rotor(i).n_min;
        out->u_i.setZero();
        out->achieved.setZero();
        remember(n);
        return;
      case TickStage::kFly:
        break;
    }
    // --- outer loop, rate loop, allocation: the one chain ----------------------------------
    const ControlChainOutput<Scalar> c = chain_.step(plan.ref, plan.state, plan.dt);
    for (int i = 0; i < num_; ++i) n[i] = c.n(i);
    out->rate_thrust = c.rate_thrust;
    out->u_i = c.u_i;
    out->achieved = c.achieved;
    out->flags = c.flags;
    out->saturated = c.saturated;
    out->dropped = c.dropped;
    finish_tick(plan, c.status, c.saturated, c.status == Status::kInfeasible && chain_.allocator().cannot_hover(), out);
    remember(n);
  }
  void remember(const Scalar* n) {
    for (int i = 0; i < num_; ++i) last_n_cmd_[i] = n[i];
  }

  // configure(), after the control chain took the vehicle: the estimator's options, the time
  // options in integer microseconds, and everything reset (the estimate, the reference, the
  // failure mask). On error (the EKF's options) nothing of this part changes.
  FLATRATE_COLD Error configure_core(const RotorGeometry<Scalar>& geometry, const Options& options) {
    if constexpr (kHasEkf) {
      // validated once here; restart() in flight re-checks nothing
      const Error e = ekf_.set_options(options.ekf);
      if (!e.ok()) return e;
    }
    // max_imu_dt is validated in (0, 1] s: a 32-bit conversion (no double arithmetic)
    max_imu_dt_us_ = static_cast<std::int32_t>(options.ekf.max_imu_dt * Scalar(1000000));
    if (max_imu_dt_us_ < 1) max_imu_dt_us_ = 1;
    initialized_at_ = Time(0);
    initial_poses_ = 0;
    resync_run_ = 0;
    resynced_ = false;
    clock_jump_ = false;
    imu_gap_ = false;
    imu_back_ = false;
    options_ = options;
    geometry_ = geometry;
    num_ = geometry.num_rotors;
    configured_ = true;
    estimate_ok_ = false;
    have_imu_ = false;
    have_tick_ = false;
    follow_ = false;
    pending_ = false;
    stream_ = false;
    hold_set_ = false;
    approach_pending_ = false;
    approach_L_ = Scalar(0);
    pose_gap_ = false;
    descent_ = false;
    detected_ = 0;
    failure_mask_ = 0;
    rejected_since_tick_ = false;
    counters_ = AutopilotCounters();
    for (int i = 0; i < kMaxRotors; ++i) {
      below_since_[i] = kNever;
      last_n_cmd_[i] = Scalar(0);
    }
    return ok_error();
  }

  // on_rotor_speeds(): the checks and the detection; *found the rotors found failed now (the
  // Autopilot applies them to its chain).
  Status detect_failures(Time t, const Scalar* n, int num, std::uint32_t* found_now) {
    *found_now = 0;
    ++counters_.rotor_speeds;
    if (!configured_ || n == nullptr || num != num_ || !valid_time(t)) return reject_speeds();
    if (ahead_of_clock(t)) return reject_speeds();
    for (int i = 0; i < num; ++i)
      if (!(math::finite(n[i]) && n[i] >= Scalar(0))) return reject_speeds();
    if (!options_.detect_rotor_failures || !have_tick_) return Status::kOk;
    std::uint32_t found = 0;
    for (int i = 0; i < num_; ++i) {
      if ((failure_mask_ >> i) & 1u) continue;
      const Scalar cmd = last_n_cmd_[i];
      // Only a command well above idle and above a tenth of n_max is judged: a quantized
      // reading (eq 19, steps of ~5 rad/s) of a nearly stopped rotor says nothing.
      const Scalar floor = std::max(Scalar(2) * geometry_.rotor(i).n_min, Scalar(0.1) * geometry_.rotor(i).n_max);
      const bool low = cmd >= floor && cmd > Scalar(0) && n[i] < options_.failure_speed_fraction * cmd;
      if (!low) {
        below_since_[i] = kNever;
        continue;
      }
      if (below_since_[i] == kNever) below_since_[i] = t.us;
      if (t.us - below_since_[i] >= options_.failure_detection_time.us) found |= 1u << i;
    }
    *found_now = found;
    return Status::kOk;
  }

  // A tick, before and after the control chain (Autopilot::step): prepare_tick() decides the
  // time, the estimate, the mode and the reference; finish_tick() the status from the chain's.
  enum class TickStage { kNotConfigured, kWaiting, kFly };
  struct TickPlan {
    Scalar dt = Scalar(0);          // since the last tick [s] (0: no integration)
    VehicleState<Scalar> state;     // what the chain is given
    FlatReference<Scalar> ref;      // the reference it flies
    AutopilotMode mode = AutopilotMode::kTracking;
    const char* reason = "";
    std::uint32_t apf = kApNone;    // AutopilotFlag bits so far
  };

  // The chain's allocation has given up the axes `dropped_axes` (AxisBit). kNotConfigured and
  // kWaiting have filled *out (the Autopilot adds the idle command); kFly has filled
  // out->failure_mask, state and reference, and *plan.
  TickStage prepare_tick(Time t, const VehicleState<Scalar>* external, std::uint32_t dropped_axes,
                         AutopilotReport<Scalar>* report, TickPlan* plan) {
    AutopilotReport<Scalar>& out = *report;
    out.failure_mask = failure_mask_;
    if (!configured_) {
      out.reason = "not configured";
      out.status = Status::kNotAvailable;
      out.autopilot_flags = kApNotConfigured;
      out.flags = kFlagNotConfigured;
      return TickStage::kNotConfigured;
    }
    ++counters_.ticks;
    std::uint32_t apf = rejected_since_tick_ ? kApRejectedInput : kApNone;
    rejected_since_tick_ = false;
    if (clock_jump_) apf |= kApClockJump;
    if (resynced_) apf |= kApClockResync;
    clock_jump_ = false;
    resynced_ = false;
    // --- time ------------------------------------------------------------------------------
    // The IMU clock rules (max_time_jump): a tick more than that ahead of both the IMU clock
    // and the previous tick (a tick on a refused future stamp), or behind the IMU clock by
    // more, runs at the previous tick's time. Ticks that go on while the IMU is silent stay
    // near the previous one and are kept (the watchdog's descent runs on them).
    if (kHasEkf && external == nullptr && have_imu_ && valid_time(t) &&
        ((t.us - last_imu_t_.us > options_.max_time_jump.us && (!have_tick_ || t.us - last_tick_t_.us > options_.max_time_jump.us)) ||
         last_imu_t_.us - t.us > options_.max_time_jump.us)) {
      apf |= kApClockJump | kApTimeNotIncreasing;
      t = have_tick_ ? last_tick_t_ : last_imu_t_;
    }
    Scalar dt = Scalar(0);
    if (!valid_time(t)) {
      apf |= kApTimeNotIncreasing;
      t = have_tick_ ? last_tick_t_ : Time(0);
    } else if (have_tick_ && !(t > last_tick_t_)) {
      apf |= kApTimeNotIncreasing;
    } else if (have_tick_) {
      const std::int64_t d = t.us - last_tick_t_.us;
      dt = d < 1000000 ? diff_seconds<Scalar>(t, last_tick_t_) : Scalar(0);  // a gap of 1 s or more: no integration
    }
    if (!(apf & kApTimeNotIncreasing) || !have_tick_) {
      last_tick_t_ = t;
      have_tick_ = true;
    }
    // --- the estimate ----------------------------------------------------------------------
    VehicleState<Scalar> state;
    if (external != nullptr) {
      state = *external;
    } else {
      // Converged once, the estimate stays in use when its uncertainty grows (a pose outage):
      // the degraded modes below handle that; waiting is for the start only.
      if (estimate_ok_ && !converged_once_) converged_once_ = converged();
      if (!(estimate_ok_ && converged_once_)) {
        out.mode = AutopilotMode::kWaiting;
        out.reason = estimate_ok_ ? "waiting for a converged estimate" : "waiting for an estimate (no pose yet)";
        out.status = Status::kNotAvailable;
        out.autopilot_flags = apf | kApNoEstimate;
        return TickStage::kWaiting;
      }
      state = estimate();
    }
    out.state = state;
    // --- the IMU watchdog ------------------------------------------------------------------
    const bool imu_stale = kHasEkf && external == nullptr && t.us - last_imu_t_.us > options_.imu_timeout.us;
    if (imu_stale && !imu_gap_) {  // the descent starts where the vehicle was estimated
      imu_gap_ = true;
      imu_gap_t0_ = t;
      imu_gap_p0_ = state.p_W;
    } else if (!imu_stale && (imu_gap_ || imu_back_)) {  // samples are back (the EKF restarted): brake, hold
      imu_gap_ = false;
      imu_back_ = false;
      start_braking(t, state);
      hold_set_ = true;
      follow_ = false;
      stream_ = false;
      trajectory_ = nullptr;
    }
    // --- mode and reference ----------------------------------------------------------------
    AutopilotMode mode = AutopilotMode::kTracking;
    const char* reason = "tracking the trajectory";
    const std::int64_t pose_age = t.us - last_pose_time().us;
    const bool stale = external == nullptr && pose_age > options_.pose_timeout.us;
    if (stale && !pose_gap_) {  // the outage begins: brake to a stop, then hold there
      pose_gap_ = true;
      descent_ = false;
      start_braking(t, state);
      hold_set_ = true;
      follow_ = false;
      stream_ = false;
      trajectory_ = nullptr;
    } else if (!stale && pose_gap_) {  // poses are back: keep holding that point
      pose_gap_ = false;
      descent_ = false;
    }
    if (pending_ && !follow_) pending_ = false;  // the trajectory ended (an outage, a restart): none to hand over from
    if (pending_ && t.us >= pending_t_.us) {     // handover(): the new trajectory from its time on
      pending_ = false;
      trajectory_ = pending_context_;
      sample_ = pending_sampler_;
      traj_duration_ = pending_duration_;
      traj_has_yaw_ = pending_has_yaw_;
      t_start_ = pending_t_;
    }
    FlatReference<Scalar> ref;
    ref.yaw = yaw_;
    if (imu_stale) {
      // No estimate can be propagated: sink open loop on the vehicle model. The reference
      // accelerates down at brake_acceleration to descent_rate, then sinks at it; the chain is
      // given the reference as the state (no feedback error, zero body rates), so it commands
      // the reference's feed-forward thrust along the last estimated attitude.
      mode = AutopilotMode::kDegradedDescent;
      reason = "no IMU sample accepted for longer than imu_timeout: open-loop controlled descent";
      apf |= kApImuStale;
      descent_profile(t, &ref.p, &ref.v, &ref.a);
      state.p_W = ref.p;
      state.v_W = ref.v;
      state.a_W = ref.a;
      state.w_B.setZero();
    } else if (stale && pose_age > options_.descent_timeout.us) {
      if (!descent_) {
        descent_ = true;
        descent_start_ = t;
      }
      mode = AutopilotMode::kDegradedDescent;
      reason = "no pose for longer than descent_timeout: controlled descent on the IMU alone";
      apf |= kApPoseStale;
      ref.p = hold_p_ - Vector3::UnitZ() * (options_.descent_rate * span_seconds<Scalar>(t, descent_start_));
      ref.v = -Vector3::UnitZ() * options_.descent_rate;
    } else if (stale) {
      mode = AutopilotMode::kDegradedHold;
      reason = "no pose for longer than pose_timeout: holding on the IMU alone";
      apf |= kApPoseStale;
      braking_reference(t, &ref);
    } else if (follow_) {
      const Scalar tau = span_seconds<Scalar>(t, t_start_);
      const bool inside = tau >= Scalar(0) && tau < traj_duration_;  // at tau = 0 its own derivatives (a hand-over)
      // The trajectory's sample is the reference (one type, no conversion); before the start
      // and after the end it holds that end at rest.
      ref = sample_(trajectory_, tau > Scalar(0) ? (tau < traj_duration_ ? tau : traj_duration_) : Scalar(0));
      if (!inside) {
        ref.v.setZero();
        ref.a.setZero();
        ref.j.setZero();
        ref.snap.setZero();
        ref.yaw_rate = Scalar(0);
        ref.yaw_acceleration = Scalar(0);
      }
      if (!traj_has_yaw_) {
        ref.yaw = yaw_;
        ref.yaw_rate = Scalar(0);
        ref.yaw_acceleration = Scalar(0);
      }
      ref.follow_heading = false;
      if (!(tau < traj_duration_)) {
        mode = AutopilotMode::kHolding;
        reason = "trajectory finished: holding its end";
        apf |= kApTrajectoryFinished;
      } else if (!inside) {
        reason = "waiting for the trajectory's start time: holding its start";
      }
    } else if (stream_ && t.us - stream_t_.us <= options_.reference_timeout.us) {
      ref = stream_ref_;  // the caller's reference, as given (set_reference)
      ref.follow_heading = false;
      reason = "following the caller's reference";
    } else if (stream_) {  // it stopped coming: brake from its last state to a stop, hold there
      stream_ = false;
      VehicleState<Scalar> last;
      last.p_W = stream_ref_.p;
      last.v_W = stream_ref_.v;
      start_braking(t, last);
      hold_set_ = true;
      yaw_ = stream_ref_.yaw;
      ref.yaw = yaw_;
      mode = AutopilotMode::kHolding;
      reason = "the caller's reference stopped coming: braking to a hold";
      braking_reference(t, &ref);
    } else if (hold_set_) {
      mode = AutopilotMode::kHolding;
      reason = "holding";
      if (approach_pending_) {  // a new hold(): step to a near point, approach a far one
        approach_pending_ = false;
        if ((hold_p_ - state.p_W).squaredNorm() > options_.approach_distance * options_.approach_distance)
          start_approach(t, state);
      }
      if (approaching(t)) reason = "approaching the hold point (approach_speed, brake_acceleration)";
      braking_reference(t, &ref);  // the hold point, after a braking phase or an approach under way
    } else {  // nothing given: hold where we are
      hold_p_ = state.p_W;
      brake_T_ = Scalar(0);
      hold_set_ = true;
      mode = AutopilotMode::kHolding;
      reason = "no trajectory: holding the current position";
      apf |= kApNoTrajectory;
      ref.p = hold_p_;
    }
    const bool yaw_dropped = (dropped_axes & kAxisYaw) != 0u;
    if (yaw_dropped) {
      ref.follow_heading = true;
      apf |= kApYawDropped;
    }
    if (failure_mask_ != 0u) {
      apf |= kApRotorFailed;
      if (detected_ != 0u) apf |= kApFailureDetected;
      if (mode == AutopilotMode::kTracking || mode == AutopilotMode::kHolding) {
        mode = AutopilotMode::kRotorFailure;
        reason = yaw_dropped ? "rotor failure: yaw given up, flying the reference on the heading"
                             : "rotor failure: flying the reference on the remaining rotors";
      }
    }
    if ((apf & kApClockResync) != 0u && mode == AutopilotMode::kHolding)
      reason = "the IMU clock jumped: the estimate restarted on the new clock, braking to a hold";
    if constexpr (kHasEkf)
      if (external == nullptr && ekf_.noise_adapted()) apf |= kApNoiseAdapted;
    out.reference = ref;
    plan->dt = dt;
    plan->state = state;
    plan->ref = ref;
    plan->mode = mode;
    plan->reason = reason;
    plan->apf = apf;
    return TickStage::kFly;
  }

  // The tick's status from the chain's (its status and saturated axes; cannot_hover: the
  // rotors left cannot hover), then the autopilot's own limits.
  void finish_tick(const TickPlan& plan, Status chain_status, std::uint32_t saturated, bool cannot_hover,
                   AutopilotReport<Scalar>* report) const {
    AutopilotReport<Scalar>& out = *report;
    std::uint32_t apf = plan.apf;
    if (saturated != 0u) apf |= kApSaturated;
    out.mode = plan.mode;
    out.reason = plan.reason;
    Status st = chain_status;  // the chain's rule, then the autopilot's own limits
    if (st == Status::kInfeasible) {
      apf |= kApInfeasible;
      out.reason = cannot_hover
                       ? "the rotors left cannot hover: the commands are the most they can do, a controlled fall"
                       : "every rotor set left is unable to make thrust: all commands 0";
    } else if (usable(st) && (apf & (kApPoseStale | kApRotorFailed | kApTimeNotIncreasing | kApRejectedInput |
                                     kApClockJump | kApClockResync | kApImuStale)) != 0u) {
      st = Status::kLimited;
    }
    out.status = st;
    out.autopilot_flags = apf;
  }

  template <int N>
  static trajectory::Sample<Scalar> sample_thunk(const void* p, Scalar t) {
    return static_cast<const trajectory::Trajectory<N, Scalar>*>(p)->sample(t);
  }

  Status reject_imu() {
    ++counters_.imu_rejected;
    rejected_since_tick_ = true;
    return Status::kInvalidArgument;
  }
  Status reject_pose(Status s) {
    ++counters_.poses_rejected;
    rejected_since_tick_ = true;
    return s;
  }
  Status reject_speeds() {
    ++counters_.rotor_speeds_rejected;
    rejected_since_tick_ = true;
    return Status::kInvalidArgument;
  }

  // An event stamped more than max_time_jump ahead of the IMU clock (counted as such; the
  // caller counts the rejection itself).
  bool ahead_of_clock(Time t) {
    if (!(have_imu_ && t.us - last_imu_t_.us > options_.max_time_jump.us)) return false;
    ++counters_.time_rejected;
    clock_jump_ = true;
    return true;
  }

  // The watchdog's open-loop descent at time t: position, velocity, acceleration of the
  // vehicle model (down at brake_acceleration to descent_rate, then at that rate).
  void descent_profile(Time t, Vector3* p, Vector3* v, Vector3* a) const {
    const Scalar A = options_.brake_acceleration, V = options_.descent_rate, Ta = V / A;
    const Scalar tau = span_seconds<Scalar>(t, imu_gap_t0_);
    const bool ramp = tau < Ta;
    const Scalar z = ramp ? -Scalar(0.5) * A * tau * tau : -Scalar(0.5) * V * Ta - V * (tau - Ta);
    *p = imu_gap_p0_ + Vector3::UnitZ() * z;
    *v = -Vector3::UnitZ() * (ramp ? A * tau : V);
    *a = ramp ? Vector3(-Vector3::UnitZ() * A) : Vector3::Zero();
  }

  // IMU samples are back after the watchdog's descent: bridging the gap with this sample would
  // be a guess the poses could not correct (the EKF gates them). The EKF restarts at t where
  // the descent's model put the vehicle, with wide position and velocity uncertainty (1 m,
  // 1 m/s: the next pose is fused, not gated), its attitude and biases kept.
  Status restart_after_imu_gap(Time t) {
    last_imu_t_ = t;
    imu_gap_ = false;
    imu_back_ = true;  // the next tick brakes to a hold
    if constexpr (kHasEkf) {
      const PoseEkfEstimate<Scalar> e = ekf_.estimate();
      Vector3 a;
      PoseEkfInitialState<Scalar> init;
      init.t = t;
      descent_profile(t, &init.p_W, &init.v_W, &a);
      init.q_WB = e.q_WB;
      init.b_w = e.b_w;
      init.b_a = e.b_a;
      init.sigma_position = Scalar(1);
      init.sigma_velocity = Scalar(1);
      init.sigma_attitude = Scalar(0.2);
      if (!ekf_.restart(init).ok()) {
        estimate_ok_ = false;  // kWaiting until a pose restarts it
        return Status::kNotAvailable;
      }
      initialized_at_ = t;
    }
    return Status::kLimited;
  }

  // The IMU clock restarts at t (a run of consistent samples on a new clock, on_imu): the EKF
  // restarts there from its current estimate, the reference brakes to a hold (a trajectory or
  // a stream on the old clock means nothing on the new one), the tick clock starts again.
  Status resync_clock(Time t) {
    ++counters_.clock_resyncs;
    resynced_ = true;
    last_imu_t_ = t;
    have_imu_ = true;
    have_tick_ = false;
    below_since_reset();
    if (!estimate_ok_) return Status::kNotAvailable;
    if constexpr (kHasEkf) {
      const PoseEkfEstimate<Scalar> e = ekf_.estimate();
      PoseEkfInitialState<Scalar> init;
      init.t = t;
      init.p_W = e.p_W;
      init.v_W = e.v_W;
      init.q_WB = e.q_WB;
      init.b_w = e.b_w;
      init.b_a = e.b_a;
      init.sigma_position = options_.initial_sigma_position;
      init.sigma_velocity = options_.initial_sigma_velocity;
      init.sigma_attitude = options_.initial_sigma_attitude;
      if (!ekf_.restart(init).ok()) {
        estimate_ok_ = false;  // kWaiting until a pose restarts it
        return Status::kNotAvailable;
      }
      initialized_at_ = t;  // counts as a pose: no degraded mode from the old clock's poses
      start_braking(t, estimate());
      hold_set_ = true;
      follow_ = false;
      stream_ = false;
      trajectory_ = nullptr;
      pose_gap_ = false;
      descent_ = false;
      imu_gap_ = false;
    }
    return Status::kLimited;
  }

  // The "invalid" time of the double-second overloads (a NaN or out-of-range t) and the
  // "never" of the failure detection.
  static constexpr std::int64_t kInvalidTime = INT64_MIN;
  static constexpr std::int64_t kNever = INT64_MIN;
  // A stamp the onboard arithmetic can take differences of (|t| <= Time::kMaxSeconds).
  static bool valid_time(Time t) { return t.us >= -kMaxTimeUs && t.us <= kMaxTimeUs; }
  static constexpr std::int64_t kMaxTimeUs = static_cast<std::int64_t>(Time::kMaxSeconds * 1e6);
  static Time from_seconds(double t) {
    Time tt(kInvalidTime);
    Time::from_seconds(t, &tt);
    return tt;
  }

  // The EKF's verdict as the event's status: applied or queued kOk, gated kLimited.
  Status pose_result(const PoseEkfUpdateResult<Scalar>& r) {
    if (r.applied() || r.verdict == PoseEkfVerdict::kQueued) return Status::kOk;
    if (r.verdict == PoseEkfVerdict::kRejectedOutlier) return Status::kLimited;  // gated: a usable outcome
    return reject_pose(r.status);
  }

  void below_since_reset() {
    for (int i = 0; i < kMaxRotors; ++i) below_since_[i] = kNever;
  }

  bool converged() const {
    if constexpr (!kHasEkf) {
      return false;
    } else {
      const auto& P = ekf_.covariance();  // at the EKF's horizon: the filter proper
      Scalar m = P(0, 0);
      if (P(1, 1) > m) m = P(1, 1);
      if (P(2, 2) > m) m = P(2, 2);
      const Scalar s = options_.converged_sigma_position;
      return m <= s * s;  // false for NaN
    }
  }

  // Braking (entering a degraded hold): from the estimated p0, v0 (speed s0) along -v0, the
  // deceleration ramps up at jerk J = g w_max / 2 to a_p = min(brake_acceleration, sqrt(s0 J))
  // in T_r = a_p / J, then stays at a_p to the stop; then hold. Speed s0 - J tau^2 / 2 on the
  // ramp, s1 - a_p (tau - T_r) after it (s1 = s0 - a_p T_r / 2), stop after T_r + s1 / a_p at
  // x1 + s1^2 / (2 a_p) along v0 (x1 = s0 T_r - J T_r^3 / 6). Velocity and acceleration are
  // continuous at the start (no step of the acceleration the rate bound would make the vehicle
  // lag: 8 -> 10 cm behind the reference at the FireFly's 3 rad/s, docs/autopilot.md).
  void start_braking(Time t, const VehicleState<Scalar>& s) {
    using std::sqrt;
    const Scalar speed = sqrt(s.v_W.squaredNorm());
    const Scalar A = options_.brake_acceleration;
    const Scalar J = brake_jerk_limit_;  // 0: no ramp (a step to A)
    const Scalar a_peak = J > Scalar(0) && speed * J < A * A ? sqrt(speed * J) : A;
    brake_t0_ = t;
    brake_dir_ = speed > Scalar(0) ? Vector3(s.v_W / speed) : Vector3::Zero();
    brake_jerk_ = J;
    brake_a_ = a_peak;
    brake_Tr_ = J > Scalar(0) ? a_peak / J : Scalar(0);
    brake_s1_ = speed - Scalar(0.5) * a_peak * brake_Tr_;
    brake_x1_ = speed * brake_Tr_ - J * brake_Tr_ * brake_Tr_ * brake_Tr_ / Scalar(6);
    const bool moving = speed > Scalar(0);
    brake_T_ = moving ? brake_Tr_ + brake_s1_ / a_peak : Scalar(0);
    hold_p_ = s.p_W + brake_dir_ * (moving ? brake_x1_ + brake_s1_ * brake_s1_ / (Scalar(2) * a_peak) : Scalar(0));
    brake_p0_ = s.p_W;
    approach_pending_ = false;
    approach_L_ = Scalar(0);
  }

  // Approach (hold() of a far point): brake from the estimated state as start_braking does,
  // then the line from the stop point to the target with a trapezoidal speed profile: speed
  // V = min(approach_speed, sqrt(L A)), ramps of V / A at A = brake_acceleration, a cruise of
  // L / V - V / A between them.
  void start_approach(Time t, const VehicleState<Scalar>& s) {
    using std::sqrt;
    approach_pending_ = false;
    const Vector3 target = hold_p_;
    start_braking(t, s);  // sets hold_p_ to the stop point
    approach_p0_ = hold_p_;
    hold_p_ = target;
    const Vector3 d = target - approach_p0_;
    approach_L_ = sqrt(d.squaredNorm());
    if (!(approach_L_ > Scalar(0))) {
      approach_L_ = Scalar(0);
      return;
    }
    approach_dir_ = d / approach_L_;
    const Scalar A = options_.brake_acceleration;
    const Scalar v_peak = sqrt(approach_L_ * A);
    approach_V_ = v_peak < options_.approach_speed ? v_peak : options_.approach_speed;
    approach_Ta_ = approach_V_ / A;
    approach_T_ = approach_L_ / approach_V_ + approach_Ta_;  // 2 Ta + cruise
  }
  void braking_reference(Time t, FlatReference<Scalar>* ref) const {
    const Scalar tau = span_seconds<Scalar>(t, brake_t0_);
    if (brake_T_ > Scalar(0) && tau >= Scalar(0) && tau < brake_T_) {
      const Scalar s0 = brake_s1_ + Scalar(0.5) * brake_a_ * brake_Tr_;  // the starting speed
      Scalar x, v, a, j;
      if (tau < brake_Tr_) {  // the deceleration ramps up
        x = s0 * tau - brake_jerk_ * tau * tau * tau / Scalar(6);
        v = s0 - Scalar(0.5) * brake_jerk_ * tau * tau;
        a = -brake_jerk_ * tau;
        j = -brake_jerk_;
      } else {  // constant deceleration to the stop
        const Scalar r = tau - brake_Tr_;
        x = brake_x1_ + brake_s1_ * r - Scalar(0.5) * brake_a_ * r * r;
        v = brake_s1_ - brake_a_ * r;
        a = -brake_a_;
        j = Scalar(0);
      }
      ref->p = brake_p0_ + brake_dir_ * x;
      ref->v = brake_dir_ * v;
      ref->a = brake_dir_ * a;
      ref->j = brake_dir_ * j;
      return;
    }
    const Scalar ta = tau - brake_T_;  // time into the approach
    if (approach_L_ > Scalar(0) && ta < approach_T_) {
      const Scalar A = options_.brake_acceleration, V = approach_V_, Ta = approach_Ta_, T = approach_T_;
      Scalar x, v, a;
      if (ta < Ta) {  // speeding up
        x = Scalar(0.5) * A * ta * ta;
        v = A * ta;
        a = A;
      } else if (ta < T - Ta) {  // cruise
        x = Scalar(0.5) * V * Ta + V * (ta - Ta);
        v = V;
        a = Scalar(0);
      } else {  // stopping
        const Scalar r = T - ta;
        x = approach_L_ - Scalar(0.5) * A * r * r;
        v = A * r;
        a = -A;
      }
      ref->p = approach_p0_ + approach_dir_ * x;
      ref->v = approach_dir_ * v;
      ref->a = approach_dir_ * a;
      return;
    }
    ref->p = hold_p_;
  }
  bool approaching(Time t) const {
    return approach_L_ > Scalar(0) && span_seconds<Scalar>(t, brake_t0_) - brake_T_ < approach_T_;
  }

  Options options_;
  RotorGeometry<Scalar> geometry_;
  int num_ = 0;
  bool configured_ = false;
  Chain chain_;  // outer loop, rate loop, allocation on the vehicle model
  Estimator ekf_;  // the pose EKF, or nothing (ExternalEstimator)
  // estimate
  bool estimate_ok_ = false;
  bool converged_once_ = false;  // the estimate reached converged_sigma_position since it started
  bool have_imu_ = false;
  Time last_imu_t_;
  Time initialized_at_;          // when the estimate (re)started: counts as a pose
  std::uint64_t initial_poses_ = 0;  // poses that started the estimate
  bool pose_gap_ = false;
  bool descent_ = false;
  Time descent_start_;
  std::int64_t max_imu_dt_us_ = 100000;  // options_.ekf.max_imu_dt in microseconds (configure)
  // the IMU clock's rules (options_: max_time_jump, clock_resync_samples, imu_timeout)
  int resync_run_ = 0;       // consecutive refused samples consistent with each other
  Time resync_last_;         // the newest of them
  bool resynced_ = false;    // the clock restarted since the last tick
  bool clock_jump_ = false;  // an input was refused for its stamp since the last tick
  bool imu_gap_ = false;     // the watchdog's descent is under way
  bool imu_back_ = false;    // samples came back after it: the next tick brakes to a hold
  Time imu_gap_t0_;
  Vector3 imu_gap_p0_ = Vector3::Zero();
  // reference
  const void* trajectory_ = nullptr;
  Sampler sample_ = nullptr;
  Scalar traj_duration_ = Scalar(0);
  bool traj_has_yaw_ = false;
  Time t_start_;
  bool follow_ = false;
  // a hand-over (handover()) due at pending_t_: the trajectory followed from then on
  bool pending_ = false;
  const void* pending_context_ = nullptr;
  Sampler pending_sampler_ = nullptr;
  Scalar pending_duration_ = Scalar(0);
  bool pending_has_yaw_ = false;
  Time pending_t_;
  bool hold_set_ = false;
  Vector3 hold_p_ = Vector3::Zero();
  Vector3 brake_p0_ = Vector3::Zero();
  Scalar brake_T_ = Scalar(0);  // 0: no braking phase
  Vector3 brake_dir_ = Vector3::Zero();  // unit v0 (start_braking's profile)
  Scalar brake_jerk_limit_ = Scalar(0);  // g w_max / 2, set by the Autopilot from its rate bound
  Scalar brake_jerk_ = Scalar(0), brake_a_ = Scalar(0), brake_Tr_ = Scalar(0), brake_s1_ = Scalar(0),
         brake_x1_ = Scalar(0);
  Time brake_t0_;
  bool approach_pending_ = false;        // hold() given, near or far not decided yet
  bool stream_ = false;                  // set_reference(): the caller's reference is flown
  Time stream_t_;
  FlatReference<Scalar> stream_ref_;
  Vector3 approach_p0_ = Vector3::Zero(), approach_dir_ = Vector3::UnitX();
  Scalar approach_L_ = Scalar(0);        // 0: no approach
  Scalar approach_V_ = Scalar(0), approach_Ta_ = Scalar(0), approach_T_ = Scalar(0);
  Scalar yaw_ = Scalar(0);
  // time and failures
  bool have_tick_ = false;
  Time last_tick_t_;
  std::uint32_t failure_mask_ = 0;
  std::uint32_t detected_ = 0;
  std::int64_t below_since_[kMaxRotors] = {};
  Scalar last_n_cmd_[kMaxRotors] = {};
  bool rejected_since_tick_ = false;
  AutopilotCounters counters_;
};

}  // namespace detail

/// The onboard stack. Scalar float or double; Rotors the rotor count when fixed at compile
/// time (the output's size; configure() refuses a geometry with another count), or
/// Eigen::Dynamic (default) for up to kMaxRotors; Estimator the pose EKF (default) or
/// ExternalEstimator.
///
/// The control chain inside is the runtime-sized one (ControlChain<Scalar>) whatever Rotors is:
/// Autopilot<float, 4> and Autopilot<float, 6> share every line of the chain's code, the C
/// ABI's too. Measured (docs/embedded.md, bench/README.md "`.text` below 64 KiB"): the
/// Cortex-M4F program with both vehicles 4.8 KB of code smaller; the whole 1 kHz loop 5 % more
/// instructions on x86 (4 564 -> 4 795, fixed 6 rotors) and 1-3 % more on the M4F; 1.6 KB
/// more RAM per float autopilot at the default 16-rotor capacity (FLATRATE_ROTOR_CAPACITY 6:
/// 1 KB less). A caller who wants the fixed-size chain alone uses ControlChain<Scalar, Rotors>.
template <class Scalar = double, int Rotors = Eigen::Dynamic, class Estimator = PoseEkf<Scalar>>
class Autopilot : public detail::AutopilotCore<Scalar, Estimator> {
  using Core = detail::AutopilotCore<Scalar, Estimator>;

 public:
  using typename Core::Options;
  using typename Core::Vector3;
  using Output = AutopilotOutput<Scalar, Rotors>;
  static constexpr int kCapacity = Output::kCapacity;

  Autopilot() = default;
  Autopilot(const Autopilot&) = delete;
  Autopilot& operator=(const Autopilot&) = delete;

  /// Configure for a vehicle (validated) with options. Resets everything: the estimate, the
  /// reference (none), the failure mask. On error nothing changes.
  FLATRATE_COLD Error configure(const RotorGeometry<Scalar>& geometry, const Options& options = Options()) {
    return this->configure_chain(geometry, options, Rotors);
  }

  /// One control step at time t on the EKF's estimate (ExternalEstimator: waiting).
  Output tick(Time t) { return step(t, nullptr); }

  /// One control step on a state the caller supplies (an external estimator, or debugging
  /// with the truth): the EKF is bypassed and the estimate modes (waiting, degraded) are not
  /// entered; everything else is the same.
  Output tick(Time t, const VehicleState<Scalar>& external) { return step(t, &external); }

  /// tick() with t in seconds (host conveniences; a non-finite t counts as time not increasing).
  Output tick(double t) { return step(Core::from_seconds(t), nullptr); }
  Output tick(double t, const VehicleState<Scalar>& external) {
    return step(Core::from_seconds(t), &external);
  }

 private:
  Output step(Time t, const VehicleState<Scalar>* external) {
    Output out;
    out.n.setZero(Rotors == Eigen::Dynamic ? this->num_ : kCapacity);
    this->step_into(t, external, &out, out.n.data());
    return out;
  }
};


using AutopilotD = Autopilot<double>;
using AutopilotF = Autopilot<float>;

}  // namespace flatrate
