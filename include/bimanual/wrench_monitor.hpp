#pragma once
/// Wrench fusion and the residual tests of the grasp wrenches (issue 12): a Kalman filter that
/// fuses the controller's predicted grasp wrenches with the wrist force/torque sensors, and a
/// monitor that detects and isolates sensor faults, external wrenches on the object (collisions)
/// and changes of the held object.
///
/// Symbols (k = 6 spatial, 3 planar; all wrenches linear part first):
///   lambda_hat (2k)  [lambda_a; lambda_b] predicted from the object model, [Shahbazi] eqs. (12),
///                    (14): the force and moment the object applies on hand i, world axes at
///                    grasp point i ("virtual force sensor")
///   y (2k)           the wrist sensors' readings of the same wrenches (noisy, biased, failing)
///   lambda_j (2k)    the joint side's estimate (a momentum observer), which uses no object model
///   w (6)            the wrench the hands apply on the object, reference frame fixed on the object
///   Y (6 x 10)       regressor of the object's inertial parameters pi: w = Y pi in a fault-free
///                    hold; an external wrench w_ext on the object gives w - Y pi = -w_ext (six
///                    rows for k = 3 too: the planar motion seen in 3-D, e.g. Pinocchio's
///                    bodyRegressor with gravity as an upward acceleration)
///   pi (10)          (m, m c_x, m c_y, m c_z, I_xx, I_xy, I_yy, I_xz, I_yz, I_zz), the inertia
///                    about the reference frame's origin (Pinocchio's dynamic parameters)
/// The chi-square thresholds follow [Bar-Shalom 2001] (NIS, NEES) and the residual logic the
/// structured residuals of [Gertler 1998]; see docs/references.md.
///
/// Every update writes into buffers of fixed maximal size (2k <= 12): no heap allocation after
/// construction. Bad input throws InvalidArgument naming the argument.

#include <Eigen/Core>

#include <array>
#include <limits>

namespace bimanual {

/// The largest number of degrees of freedom the chi-square functions accept.
inline constexpr int kMaxChiSquareDof = 1000000;

/// P(chi^2_dof <= x) = P(dof / 2, x / 2), the regularised lower incomplete gamma function (series
/// for x < dof / 2 + 1, Lentz's continued fraction for the upper tail otherwise, [Press 2007]
/// sec. 6.2; relative error ~1e-15, ~1e-16 dof log(dof) for large dof). dof in
/// [1, kMaxChiSquareDof], x >= 0 (x = +inf gives 1).
double chiSquareCdf(int dof, double x);

/// P(chi^2_dof > x) = 1 - chiSquareCdf(dof, x), computed without the cancellation of 1 - P in the
/// far tail (x = +inf gives 0).
double chiSquareSurvival(int dof, double x);

/// The x with chiSquareCdf(dof, x) = p, p in (0, 1): safeguarded Newton (bisection whenever a
/// step leaves the bracket) to a relative 1e-14. For p > 1/2 it solves the upper tail
/// chiSquareSurvival = 1 - p, so chiSquareQuantile(6, 1 - 1e-7) keeps its digits.
double chiSquareQuantile(int dof, double p);

/// The x with chiSquareSurvival(dof, x) = q, q in (0, 1): the threshold of a test with
/// false-alarm probability q, without forming 1 - q (exact for q = 1e-12 too).
double chiSquareUpperQuantile(int dof, double q);

// --- fusion ---------------------------------------------------------------------------------------

/// Noise levels and process model of WrenchFusion. Units: [N] for forces, [N m] for moments.
struct WrenchFusionSettings {
  int k = 6;                   ///< 3 planar (f_x, f_y, m_z), 6 spatial per hand
  double force_noise = 0.5;    ///< sigma_f: std of one sensor sample's force axis [N]
  double moment_noise = 0.05;  ///< sigma_m: std of one sensor sample's moment axis [N m]
  /// q_abs: the model's unexplained change of a force axis per step [N] (what the closed-chain
  /// prediction misses from one step to the next: unmodelled friction, a slowly wrong mass).
  double q_abs_force = 0.01;
  double q_abs_moment = 0.001;  ///< the same for a moment axis [N m]
  /// q_rel: the relative error of the model's predicted change per step [-]; the process noise
  /// grows with |lambda_hat_k - lambda_hat_(k-1)| (a wrong mass scales the predicted increments).
  double q_rel = 0.1;
  double period = 1e-3;  ///< control period dt [s] (only for the bandwidth)
};

/// Steady state of a scalar random walk x_k = x_(k-1) + u_k + w (var q) measured as y = x + v
/// (var r): the Kalman filter becomes the complementary filter
///   x_k = (1 - K) (x_(k-1) + u_k) + K y_k,
/// a first-order low-pass of the sensor (pole 1 - K) plus the high-pass (1 - K)(1 - z^-1) of
/// the model's prediction; the two transfer functions sum to 1. K ~ sqrt(q / r) for q << r, so
/// the crossover is ~ sqrt(q / r) / dt [rad/s].
struct FusionBandwidth {
  double gain = 0;             ///< K = P_prior / (P_prior + r)
  double prior_variance = 0;   ///< P_prior = (q + sqrt(q^2 + 4 q r)) / 2
  double posterior_variance = 0;  ///< P_post = K r (= P_prior - q)
  double cutoff_hz = 0;        ///< exact -3 dB frequency of the sensor's low-pass K / (1 - (1 - K) z^-1) [Hz]
                               ///< (the Nyquist frequency when the gain never falls to 1/sqrt 2)
  double time_constant = 0;    ///< -dt / ln(1 - K) [s] (0 when K = 1)
};

/// The steady state above for process variance q > 0 and measurement variance r > 0 per step of
/// `period` [s].
FusionBandwidth fusionBandwidth(double q, double r, double period);

/// Kalman filter of the grasp wrenches x = lambda (2k), [Bar-Shalom 2001] ch. 5:
///   predict:  x_k = x_(k-1) + (lambda_hat_k - lambda_hat_(k-1)),
///             P_k = P_(k-1) + Q,  Q = diag(q_abs^2) + diag((q_rel |lambda_hat_k - lambda_hat_(k-1)|)^2)
///             (the closed-chain dynamics' prediction drives the state; its offset, e.g. from a
///             wrong mass, does not enter: the sensors fix the level, the model the fast changes)
///   update:   the rows of the valid sensors, y_i = x_i + v, R_i = diag(sigma_f^2 (3), sigma_m^2 (3))
///             (planar: (sigma_f^2, sigma_f^2, sigma_m^2)); Joseph form for P.
/// With no valid sensor the update does nothing: the estimate coasts on the model and P grows.
/// The first predict() after reset() has no previous prediction: its increment is 0.
class WrenchFusion {
 public:
  using Vector = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, 12, 1>;
  using Matrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, 12, 12>;

  /// Throws InvalidArgument for k not 3 or 6, a noise <= 0, q_abs_force or q_abs_moment <= 0 (Q
  /// positive definite keeps P so), q_rel < 0, period <= 0.
  explicit WrenchFusion(const WrenchFusionSettings& settings = {});

  /// Starts from x0 (2k) with covariance P0 (2k x 2k, symmetric positive definite).
  void reset(const Eigen::Ref<const Eigen::VectorXd>& x0, const Eigen::Ref<const Eigen::MatrixXd>& P0);
  /// The time update with the model's prediction lambda_hat (2k). Throws CallOrderError before
  /// reset().
  void predict(const Eigen::Ref<const Eigen::VectorXd>& lambda_hat);
  /// The measurement update with the readings y (2k) of the sensors marked valid (valid[0]: hand
  /// a, valid[1]: hand b); the rows of an invalid sensor are not read (they may be NaN).
  void update(const Eigen::Ref<const Eigen::VectorXd>& y, const std::array<bool, 2>& valid);

  const Vector& state() const { return x_; }        ///< (2k) fused lambda
  const Matrix& covariance() const { return P_; }   ///< (2k x 2k) its covariance
  const Matrix& processNoise() const { return Q_; } ///< (2k x 2k) Q of the last predict()
  /// (2k) y - x_prior of the last update on the valid sensors' rows, 0 on the others.
  const Vector& innovation() const { return innovation_; }
  /// Normalised innovation squared nu^T S^-1 nu of the last update (0 without a valid sensor);
  /// chi-square with innovationDof() degrees of freedom for a consistent filter.
  double nis() const { return nis_; }
  int innovationDof() const { return nis_dof_; }
  /// Normalised estimation error squared (x - truth)^T P^-1 (x - truth) against a known truth (2k);
  /// chi-square with 2k degrees of freedom for a consistent filter.
  double nees(const Eigen::Ref<const Eigen::VectorXd>& truth) const;
  /// The steady-state complementary filter of a force axis (`force_axis` true) or a moment axis
  /// with Q = q_abs^2 (a constant prediction, q_rel's term 0) and the sensor's R: fusionBandwidth.
  FusionBandwidth bandwidth(bool force_axis) const;
  /// Per-axis noise levels instead of the settings' two per kind: q_abs (2k) the model's
  /// unexplained change per step and sensor_noise (2k) each reading's std, both > 0 and finite
  /// [N, N m]. Allocates nothing. Throws InvalidArgument naming the argument.
  void setAxisNoise(const Eigen::Ref<const Eigen::VectorXd>& q_abs,
                    const Eigen::Ref<const Eigen::VectorXd>& sensor_noise);

  int k() const { return k_; }
  const WrenchFusionSettings& settings() const { return settings_; }
  bool initialised() const { return initialised_; }

 private:
  WrenchFusionSettings settings_;
  int k_, n_;
  bool initialised_ = false, have_prediction_ = false;
  Vector x_, lambda_hat_prev_, innovation_, r_diag_, q_abs_diag_, nu_, scratch_;
  Matrix P_, Q_, S_, K_, IKH_, tmp_;
  double nis_ = 0;
  int nis_dof_ = 0;
  std::array<int, 12> rows_{};
};

// --- residual tests and decisions -----------------------------------------------------------------

/// What a sensor's fault looks like.
enum class SensorFaultKind {
  None,        ///< healthy
  Dropout,     ///< `dropout_samples` consecutive samples did not arrive
  Saturation,  ///< the raw reading sat at the range on an axis for `persistence` samples
  Offset,      ///< its residual against the joint side exceeded the threshold: bias jump or drift
};

/// What the object residual found.
enum class ObjectEventKind {
  None,
  ExternalWrench,  ///< a collision: r_o outside the span of Y's (mass, m c) columns
  ObjectChange,    ///< mass added or removed: r_o inside that span
};

const char* toString(SensorFaultKind kind);  ///< "none", "dropout", "saturation", "offset"
const char* toString(ObjectEventKind kind);  ///< "none", "external_wrench", "object_change"

/// Settings of WrenchMonitor (units in brackets).
struct WrenchMonitorSettings {
  int k = 6;              ///< 3 planar, 6 spatial
  double period = 1e-3;   ///< control period [s]
  /// alpha: false-alarm probability of one test per sample [-]; each threshold is
  /// chiSquareUpperQuantile(dof, alpha). With `persistence` n, a fault-free Gaussian residual
  /// that is white raises an alarm with probability ~alpha^n per sample (filtered residuals are
  /// correlated: then ~alpha per correlation time, still negligible at 1e-7).
  double alpha = 1e-7;
  int persistence = 3;    ///< n: consecutive samples over a threshold before a decision [-]
  double force_range = std::numeric_limits<double>::infinity();   ///< sensor range per force axis [N]
  double moment_range = std::numeric_limits<double>::infinity();  ///< per moment axis [N m]
  int dropout_samples = 1;  ///< m: consecutive missing samples that make a dropout [-]
  /// How long an object change keeps refitting dm after its detection [s]: the residual w - Y pi
  /// reaches its final value only after the filters that feed w (a few of their time constants).
  double settle_time = 0.05;
  /// A sensor fault (offset or saturation) whose run began at most this long after an object
  /// event's start withdraws that event [s]: when w is computed from the faulty sensor, the
  /// fault moves r_o too, and through a faster path than the filtered sensor residual.
  double isolation_window = 0.05;
  /// Where an added or removed mass can sit: within this distance of the reference origin [m].
  /// The object-change fit takes it as a prior on delta(m c) of std m * change_radius (and on dm
  /// of std 10 m, m the monitor's mass): at rest the column of m c_z (along gravity) only sees
  /// the noisy angular acceleration, and without the prior a huge delta(m c_z) would explain any
  /// horizontal push as a change of the object.
  double change_radius = 0.5;
};

/// One step's inputs. Fixed maximal sizes: fill in place, no allocation. Sizes (k or 2k) must
/// match the monitor's k.
struct WrenchMonitorInput {
  using Vector = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, 12, 1>;
  using Matrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, 12, 12>;
  double t = 0;                         ///< time [s]
  Vector y;                             ///< (2k) raw readings [y_a; y_b] (saturation test)
  Vector y_filtered;                    ///< (2k) readings through the joint side's filter
  std::array<bool, 2> missing{{false, false}};  ///< the sample of sensor i did not arrive
  /// (2k x 2k) covariance of y_filtered's noise; only the two diagonal k x k blocks are read
  /// (the sensors' noises are independent).
  Matrix Sigma_y;
  Vector lambda_j;                      ///< (2k) joint-side estimate (momentum observer)
  Matrix Sigma_j;                       ///< (2k x 2k) its covariance
  /// (2k) a per-axis bound of the joint side's model error (joint friction mapped to the hands),
  /// treated as an extra variance b^2 on each axis: the conservative choice that keeps the false-
  /// alarm rate at or below alpha when the error is at most b (a uniform error in [-b, b] has
  /// variance b^2 / 3), at the price of sensitivity.
  Vector b_j;
  bool object_valid = false;            ///< false: skip the object residual this step
  Eigen::Matrix<double, 6, 10> Y = Eigen::Matrix<double, 6, 10>::Zero();  ///< regressor at the current motion
  Eigen::Matrix<double, 6, 1> w = Eigen::Matrix<double, 6, 1>::Zero();     ///< hands' wrench on the object
  Eigen::Matrix<double, 6, 6> Sigma_w = Eigen::Matrix<double, 6, 6>::Identity();  ///< its covariance
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();  ///< reference frame's orientation in the world

  /// Sizes everything for `k` (zeros, identity covariances).
  explicit WrenchMonitorInput(int k = 6);
};

/// A sensor's test and decision.
struct SensorMonitorState {
  bool faulty = false;   ///< latched until reset() or clearSensorFault()
  SensorFaultKind kind = SensorFaultKind::None;
  double onset_time = std::numeric_limits<double>::quiet_NaN();     ///< first sample of the run that decided [s]
  double detected_time = std::numeric_limits<double>::quiet_NaN();  ///< the sample that decided [s]
  double statistic = 0;  ///< d_i = e_i^T S_i^-1 e_i of the last sample (0 while missing)
  int over_count = 0;    ///< consecutive samples with d_i over the threshold
  int missing_count = 0; ///< consecutive missing samples
  int saturated_count = 0;  ///< consecutive saturated raw samples
};

/// The object residual's test and its event.
struct ObjectMonitorState {
  ObjectEventKind kind = ObjectEventKind::None;  ///< of the current or last event
  bool active = false;    ///< external wrench: still pushing; object change: still settling
  double start_time = std::numeric_limits<double>::quiet_NaN();     ///< first sample over [s]
  double detected_time = std::numeric_limits<double>::quiet_NaN();  ///< the deciding sample [s]
  double end_time = std::numeric_limits<double>::quiet_NaN();  ///< end of the push / settling [s]
  Eigen::Vector3d force = Eigen::Vector3d::Zero();   ///< external force on the object, world [N]
  Eigen::Vector3d moment = Eigen::Vector3d::Zero();  ///< its moment about the reference origin, world [N m]
  double force_norm = 0;                             ///< |force| [N]
  Eigen::Vector3d direction = Eigen::Vector3d::Zero();  ///< force / |force| (0 for a pure moment)
  double peak_force = 0;  ///< largest |force| during the push [N]
  double dm = 0;          ///< mass added (> 0) or removed (< 0) [kg]
  double dm_std = 0;      ///< std of dm from the residual's covariance [kg]
  Eigen::Vector3d point = Eigen::Vector3d::Zero();      ///< where dm sits, reference frame: delta(m c) / dm [m]
  Eigen::Vector3d com_shift = Eigen::Vector3d::Zero();  ///< new CoM - old CoM, reference frame [m]
  int over_count = 0;     ///< consecutive samples with d_o over the threshold
  int under_count = 0;    ///< consecutive samples under it during a push
  /// The event was attributed to a sensor fault decided after it (kind None, not active; an
  /// absorbed object change is undone). Withdrawn events stay counted in event_count.
  bool withdrawn = false;
};

/// Everything the monitor decided, fixed size.
struct WrenchMonitorState {
  std::array<SensorMonitorState, 2> sensors;
  /// Both sensor tests decided on the same sample: two simultaneous sensor faults cannot be told
  /// from an error of the joint side (lambda_j is common to both residuals); both are marked
  /// faulty and this flag says the joint side is the likelier culprit.
  bool joint_side_suspect = false;
  ObjectMonitorState object;
  /// r_o^T S_o^-1 r_o of the last sample (0 when skipped; while an object change settles, against
  /// the parameters before it)
  double d_o = 0;
  double d_remainder = 0;       ///< the remainder's statistic after the (mass, m c) fit
  double threshold_sensor = 0;  ///< chi2_k(1 - alpha)
  double threshold_object = 0;  ///< chi2_6(1 - alpha)
  double threshold_remainder = 0;  ///< chi2_(6 - rank)(1 - alpha) of the last fit
  int event_count = 0;          ///< sensor faults + object events decided so far
  long samples = 0;             ///< updates since reset()
  double t = std::numeric_limits<double>::quiet_NaN();  ///< time of the last update [s]
};

/// Residual tests and decisions on the grasp wrenches. Structured residuals: a collision or an
/// object change moves lambda, so both y and lambda_j alike (the sensor residuals stay quiet)
/// and the object residual fires; a sensor fault moves only y_i (its residual fires, the other
/// sensor's does not).
///
/// Per sensor i: e_i = y_filtered_i - lambda_j,i, S_i = Sigma_y,ii + Sigma_j,ii + diag(b_j,i^2),
/// d_i = e_i^T S_i^-1 e_i ~ chi2_k; d_i over chi2_k(1 - alpha) for n consecutive samples makes i
/// faulty (kind Saturation when the raw reading sits at the range, else Offset). A missing
/// sample skips the test; m consecutive ones make a Dropout. A raw reading at the range on an
/// axis for n samples is a Saturation by itself.
///
/// Object: r_o = w - Y pi, S_o = Sigma_w + Y Sigma_pi Y^T, d_o = r_o^T S_o^-1 r_o ~ chi2_6; n
/// consecutive samples over chi2_6(1 - alpha), while no healthy sensor's test is over its
/// threshold (the signature of a sensor fault when w uses that sensor), make an event
/// (a sensor fault decided within `isolation_window` of its start withdraws it), classified by the S_o-weighted least
/// squares fit of r_o onto Y's columns of (m, m c) (A, 6 x 4) with the plausibility prior of
/// `change_radius` (at rest the CoM's component along gravity is unobservable): a remainder
/// (data and prior) under the chi-square threshold of dof 2 is an ObjectChange: dm and delta(m c)
/// are absorbed into pi (Sigma_pi grows by the fit's covariance; the added mass's own inertia is
/// left out, see absorb) so that r_o returns to zero and
/// later events stay detectable; during `settle_time` the fit is redone on each sample from the
/// parameters before the event, and a remainder over its threshold for n samples turns the
/// event into an ExternalWrench (the absorption is undone). Otherwise an ExternalWrench:
/// w_ext = -r_o, rotated to the world by R, active until d_o stays under the threshold for n
/// samples; start, end and peak force are recorded.
///
/// Reactions are the caller's: a sensor fault latches (clearSensorFault re-arms it), and the
/// caller computes w from the sensors it still trusts; a faulty sensor left in w would read as an
/// external wrench once the sensor is flagged.
///
/// Limit: an external wrench inside the span of the (m, m c) columns at the current motion is
/// indistinguishable from an object change: at rest, a push along gravity through the CoM (or a
/// pure moment about a horizontal axis) that persists reads as a mass (or CoM) change.
class WrenchMonitor {
 public:
  /// Throws InvalidArgument for k not 3 or 6, period <= 0, alpha outside (0, 1), persistence
  /// or dropout_samples < 1, a range <= 0, settle_time or isolation_window < 0; pi (10) finite with a positive
  /// mass and Sigma_pi (10 x 10) symmetric positive semidefinite.
  WrenchMonitor(const WrenchMonitorSettings& settings, const Eigen::Ref<const Eigen::VectorXd>& pi,
                const Eigen::Ref<const Eigen::MatrixXd>& Sigma_pi);

  /// One sample. Throws InvalidArgument for a wrong size, a non-finite entry (the raw and
  /// filtered rows of a missing sensor are not read), a covariance that is not symmetric, a
  /// residual covariance that is not positive definite, a time not after the last one.
  const WrenchMonitorState& update(const WrenchMonitorInput& input);

  /// Forgets every decision and counter; the object parameters go back to those given (or to
  /// those of the constructor).
  void reset();
  void reset(const Eigen::Ref<const Eigen::VectorXd>& pi, const Eigen::Ref<const Eigen::MatrixXd>& Sigma_pi);
  /// Re-arms sensor i (0: a, 1: b) after the caller has dealt with its fault.
  void clearSensorFault(int sensor);

  const WrenchMonitorState& state() const { return state_; }
  const Eigen::Matrix<double, 10, 1>& parameters() const { return pi_; }        ///< pi (10)
  const Eigen::Matrix<double, 10, 10>& parameterCovariance() const { return Sigma_pi_; }
  const WrenchMonitorSettings& settings() const { return settings_; }
  /// (k) e_i of the last sample.
  Eigen::Matrix<double, Eigen::Dynamic, 1, 0, 6, 1> sensorResidual(int sensor) const;
  const Eigen::Matrix<double, 6, 1>& objectResidual() const { return r_o_; }  ///< r_o (6)

 private:
  void checkInput(const WrenchMonitorInput& in) const;
  void sensorTests(const WrenchMonitorInput& in);
  void objectTest(const WrenchMonitorInput& in);
  /// Fits r onto A = Y(:, 0:4) weighted by S_o^-1 (its LLT in llt_): theta_, its covariance,
  /// the remainder's statistic and dof.
  void fitObjectChange(const Eigen::Matrix<double, 6, 10>& Y, const Eigen::Matrix<double, 6, 1>& r);
  void absorb(const Eigen::Matrix<double, 10, 1>& pi_base,
              const Eigen::Matrix<double, 10, 10>& Sigma_base);
  void setWrench(const WrenchMonitorInput& in);
  /// Withdraws the object event when it began within isolation_window of a sensor fault's onset.
  void withdrawObjectEvent(double sensor_onset);

  WrenchMonitorSettings settings_;
  int k_;
  double threshold_k_, threshold_6_;
  std::array<double, 7> threshold_remainder_{};  ///< by dof 0..6 (dof 0: +inf)
  Eigen::Matrix<double, 10, 1> pi_, pi0_, pi_before_;
  Eigen::Matrix<double, 10, 10> Sigma_pi_, Sigma_pi0_, Sigma_before_;
  Eigen::Matrix<double, 6, 1> r_o_, remainder_;
  Eigen::Matrix<double, 6, 6> S_o_;
  Eigen::Matrix<double, 4, 1> theta_;
  Eigen::Matrix<double, 4, 4> theta_cov_;
  int remainder_dof_ = 6;
  int remainder_over_ = 0;
  double settle_until_ = 0;
  std::array<Eigen::Matrix<double, 6, 1>, 2> e_;
  std::array<double, 2> over_start_{}, missing_start_{}, saturated_start_{};  ///< run onsets [s]
  WrenchMonitorState state_;
};

}  // namespace bimanual
