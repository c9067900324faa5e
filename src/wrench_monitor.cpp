#include "bimanual/wrench_monitor.hpp"

#include "bimanual/errors.hpp"
#include "bimanual/status.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/SVD>

#include <algorithm>
#include <cmath>
#include <sstream>
#include <string>

namespace bimanual {

// --- chi-square -----------------------------------------------------------------------------------

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr int kGammaMaxIterations = 100000;
constexpr double kGammaEpsilon = 1e-16;

void checkDof(int dof) {
  if (dof < 1 || dof > kMaxChiSquareDof)
    throw InvalidArgument("dof: expected an integer in [1, " + std::to_string(kMaxChiSquareDof) +
                          "] (degrees of freedom), got " + std::to_string(dof));
}

/// log(e^-x x^a / Gamma(a)), the common factor of the series and the continued fraction.
double logPrefactor(double a, double x) { return -x + a * std::log(x) - std::lgamma(a); }

/// P(a, x) by its series sum_n x^n / (a (a + 1) ... (a + n)), for x < a + 1.
double gammaPSeries(double a, double x) {
  double term = 1.0 / a, sum = term, ap = a;
  for (int n = 1; n < kGammaMaxIterations; ++n) {
    ap += 1.0;
    term *= x / ap;
    sum += term;
    if (std::abs(term) < std::abs(sum) * kGammaEpsilon) break;
  }
  return sum * std::exp(logPrefactor(a, x));
}

/// Q(a, x) by its continued fraction (modified Lentz), for x >= a + 1.
double gammaQFraction(double a, double x) {
  constexpr double tiny = 1e-300;
  double b = x + 1.0 - a, c = 1.0 / tiny, d = 1.0 / b, h = d;
  for (int i = 1; i < kGammaMaxIterations; ++i) {
    const double an = -i * (i - a);
    b += 2.0;
    d = an * d + b;
    if (std::abs(d) < tiny) d = tiny;
    c = b + an / c;
    if (std::abs(c) < tiny) c = tiny;
    d = 1.0 / d;
    const double delta = d * c;
    h *= delta;
    if (std::abs(delta - 1.0) < kGammaEpsilon) break;
  }
  return std::exp(logPrefactor(a, x)) * h;
}

/// (P, Q) of chi^2_dof at x >= 0, each without cancellation where it is the small one.
void chiSquareTails(int dof, double x, double& lower, double& upper) {
  if (x <= 0) {
    lower = 0;
    upper = 1;
    return;
  }
  if (std::isinf(x)) {
    lower = 1;
    upper = 0;
    return;
  }
  const double a = 0.5 * dof, z = 0.5 * x;
  if (z < a + 1.0) {
    lower = gammaPSeries(a, z);
    upper = 1.0 - lower;
  } else {
    upper = gammaQFraction(a, z);
    lower = 1.0 - upper;
  }
}

/// log of the chi^2_dof density at x > 0.
double logDensity(int dof, double x) {
  const double a = 0.5 * dof;
  return (a - 1.0) * std::log(x) - 0.5 * x - a * std::log(2.0) - std::lgamma(a);
}

/// x with P(x) = target (upper = false) or Q(x) = target (upper = true), target in (0, 1/2]
/// preferably. Newton on g(u) = +-(log tail(e^u) - log target), u = log x: nearly linear in both
/// tails; a step that leaves the bracket [u_lo, u_hi] is replaced by bisection.
double solveQuantile(int dof, double target, bool upper) {
  const double log_target = std::log(target);
  auto g = [&](double u, double& slope) {
    const double x = std::exp(u);
    double lower = 0, up = 0;
    chiSquareTails(dof, x, lower, up);
    const double tail = upper ? up : lower;
    const double density_over_tail = std::exp(logDensity(dof, x) - std::log(tail));
    // d/du log tail = x f(x) / tail, negative for the upper tail.
    slope = (upper ? -1.0 : 1.0) * x * density_over_tail;
    const double value = std::log(tail) - log_target;
    if (upper) {  // increasing in u
      slope = -slope;
      return -value;
    }
    return value;
  };
  double slope = 0;
  double u = std::log(static_cast<double>(dof));
  double u_lo = u, u_hi = u;
  // Bracket: g(u_lo) < 0 < g(u_hi).
  while (g(u_lo, slope) > 0 && u_lo > -690.0) u_lo -= 4.0;
  while (g(u_hi, slope) < 0 && u_hi < 700.0) u_hi += 1.0;
  u = 0.5 * (u_lo + u_hi);
  for (int iteration = 0; iteration < 500; ++iteration) {
    const double value = g(u, slope);
    if (value == 0) break;
    if (value < 0)
      u_lo = u;
    else
      u_hi = u;
    double next = u - value / slope;
    if (!(next > u_lo && next < u_hi)) next = 0.5 * (u_lo + u_hi);
    const double step = next - u;
    u = next;
    if (std::abs(step) <= 1e-15 || u_hi - u_lo <= 1e-15) break;
  }
  return std::exp(u);
}

void checkProbability(double p, const char* name) {
  if (!(p > 0 && p < 1))
    throw InvalidArgument(std::string(name) + ": expected a probability in (0, 1), got " +
                          detail::fmt(p));
}

void checkChiSquareArgument(double x) {
  if (std::isnan(x) || x < 0)
    throw InvalidArgument("x: expected a number >= 0 (a chi-square value), got " + detail::fmt(x));
}

}  // namespace

double chiSquareCdf(int dof, double x) {
  checkDof(dof);
  checkChiSquareArgument(x);
  double lower = 0, upper = 0;
  chiSquareTails(dof, x, lower, upper);
  return lower;
}

double chiSquareSurvival(int dof, double x) {
  checkDof(dof);
  checkChiSquareArgument(x);
  double lower = 0, upper = 0;
  chiSquareTails(dof, x, lower, upper);
  return upper;
}

double chiSquareQuantile(int dof, double p) {
  checkDof(dof);
  checkProbability(p, "p");
  return p <= 0.5 ? solveQuantile(dof, p, false) : solveQuantile(dof, 1.0 - p, true);
}

double chiSquareUpperQuantile(int dof, double q) {
  checkDof(dof);
  checkProbability(q, "q");
  return q <= 0.5 ? solveQuantile(dof, q, true) : solveQuantile(dof, 1.0 - q, false);
}

// --- fusion ---------------------------------------------------------------------------------------

namespace {

void checkTaskDimension(int k, const char* name) {
  if (k != 3 && k != 6)
    throw InvalidArgument(std::string(name) + ": expected 3 (planar) or 6 (spatial), got " +
                          std::to_string(k));
}

void checkNonNegative(double x, const char* name) {
  if (!(std::isfinite(x) && x >= 0))
    throw InvalidArgument(std::string(name) + ": expected a finite number >= 0, got " +
                          detail::fmt(x));
}

/// Per-axis values of one hand's wrench: force axes `f`, moment axes `m` (planar: f, f, m).
template <typename Vec>
void fillAxes(Vec& v, int k, double f, double m) {
  v.resize(2 * k);
  for (int i = 0; i < 2; ++i)
    for (int r = 0; r < k; ++r) v[i * k + r] = (k == 6 ? r < 3 : r < 2) ? f : m;
}

/// Throws unless `x` has `n` entries, finite and bounded, in the rows [offset, offset + count).
void checkRows(const Eigen::Ref<const Eigen::VectorXd>& x, Eigen::Index n, Eigen::Index offset,
               Eigen::Index count, const char* name, const char* what) {
  if (x.size() != n) {
    std::ostringstream msg;
    msg << name << ": expected a vector of size " << n << " (" << what << "), got size "
        << x.size();
    throw InvalidArgument(msg.str());
  }
  for (Eigen::Index i = offset; i < offset + count; ++i)
    if (!std::isfinite(x[i]) || std::abs(x[i]) > kInputBound) {
      std::ostringstream msg;
      msg << name << ": expected finite values of magnitude <= " << detail::fmt(kInputBound)
          << ", got " << x[i] << " at index " << i;
      throw InvalidArgument(msg.str());
    }
}

/// Throws unless X (finite, n x n) is symmetric to a relative 1e-9.
void checkSymmetric(const Eigen::Ref<const Eigen::MatrixXd>& X, Eigen::Index n, const char* name) {
  detail::checkMatrix(X, n, n, name);
  const double scale = std::max(1.0, X.cwiseAbs().maxCoeff());
  const double asym = (X - X.transpose()).cwiseAbs().maxCoeff();
  if (asym > 1e-9 * scale)
    throw InvalidArgument(std::string(name) + ": expected a symmetric matrix, got max |X - X^T| = " +
                          detail::fmt(asym));
}

}  // namespace

FusionBandwidth fusionBandwidth(double q, double r, double period) {
  detail::checkPositive(q, "q");
  detail::checkPositive(r, "r");
  detail::checkPositive(period, "period");
  FusionBandwidth b;
  b.prior_variance = 0.5 * (q + std::sqrt(q * q + 4.0 * q * r));
  b.gain = b.prior_variance / (b.prior_variance + r);
  b.posterior_variance = b.gain * r;
  const double a = 1.0 - b.gain, K = b.gain;
  const double nyquist = 0.5 / period;
  if (a <= 0) {
    b.cutoff_hz = nyquist;
    b.time_constant = 0;
    return b;
  }
  // |K / (1 - a e^{-i w dt})|^2 = 1/2  <=>  cos(w dt) = (1 + a^2 - 2 K^2) / (2 a).
  const double c = (1.0 + a * a - 2.0 * K * K) / (2.0 * a);
  b.cutoff_hz = c <= -1.0 ? nyquist : std::acos(std::min(1.0, c)) / (2.0 * kPi * period);
  b.time_constant = -period / std::log(a);
  return b;
}

void WrenchFusion::setAxisNoise(const Eigen::Ref<const Eigen::VectorXd>& q_abs,
                                const Eigen::Ref<const Eigen::VectorXd>& sensor_noise) {
  for (int pass = 0; pass < 2; ++pass) {
    const Eigen::Ref<const Eigen::VectorXd>& v = pass == 0 ? q_abs : sensor_noise;
    const char* name = pass == 0 ? "q_abs" : "sensor_noise";
    if (v.size() != n_)
      throw InvalidArgument(std::string(name) + ": expected " + std::to_string(n_) +
                            " entries (one per axis of [lambda_a; lambda_b]), got " +
                            std::to_string(v.size()));
    for (int i = 0; i < n_; ++i)
      if (!(std::isfinite(v[i]) && v[i] > 0))
        throw InvalidArgument(std::string(name) + ": expected finite numbers > 0, got " +
                              detail::fmt(v[i]) + " at index " + std::to_string(i));
  }
  q_abs_diag_ = q_abs.array().square().matrix();
  r_diag_ = sensor_noise.array().square().matrix();
}

WrenchFusion::WrenchFusion(const WrenchFusionSettings& settings) : settings_(settings) {
  checkTaskDimension(settings.k, "k");
  detail::checkPositive(settings.force_noise, "force_noise");
  detail::checkPositive(settings.moment_noise, "moment_noise");
  detail::checkPositive(settings.q_abs_force, "q_abs_force");
  detail::checkPositive(settings.q_abs_moment, "q_abs_moment");
  checkNonNegative(settings.q_rel, "q_rel");
  detail::checkPositive(settings.period, "period");
  k_ = settings.k;
  n_ = 2 * k_;
  fillAxes(r_diag_, k_, settings.force_noise * settings.force_noise,
           settings.moment_noise * settings.moment_noise);
  fillAxes(q_abs_diag_, k_, settings.q_abs_force * settings.q_abs_force,
           settings.q_abs_moment * settings.q_abs_moment);
  x_.setZero(n_);
  lambda_hat_prev_.setZero(n_);
  innovation_.setZero(n_);
  scratch_.setZero(n_);
  nu_.setZero(n_);
  P_.setZero(n_, n_);
  Q_.setZero(n_, n_);
  S_.setZero(n_, n_);
  K_.setZero(n_, n_);
  IKH_.setZero(n_, n_);
  tmp_.setZero(n_, n_);
}

void WrenchFusion::reset(const Eigen::Ref<const Eigen::VectorXd>& x0,
                         const Eigen::Ref<const Eigen::MatrixXd>& P0) {
  detail::checkVector(x0, n_, "x0", "2k stacked wrenches");
  detail::checkWeight(P0, n_, "P0");
  x_ = x0;
  P_ = 0.5 * (P0 + P0.transpose());
  Q_.setZero(n_, n_);
  innovation_.setZero(n_);
  nis_ = 0;
  nis_dof_ = 0;
  initialised_ = true;
  have_prediction_ = false;
}

void WrenchFusion::predict(const Eigen::Ref<const Eigen::VectorXd>& lambda_hat) {
  if (!initialised_)
    throw CallOrderError("WrenchFusion.predict: called before reset(x0, P0)");
  detail::checkVector(lambda_hat, n_, "lambda_hat", "2k stacked predicted wrenches");
  if (have_prediction_)
    scratch_ = lambda_hat - lambda_hat_prev_;
  else
    scratch_.setZero(n_);
  Q_.setZero(n_, n_);
  for (int i = 0; i < n_; ++i) {
    const double rel = settings_.q_rel * scratch_[i];
    Q_(i, i) = q_abs_diag_[i] + rel * rel;
  }
  x_ += scratch_;
  P_ += Q_;
  lambda_hat_prev_ = lambda_hat;
  have_prediction_ = true;
}

void WrenchFusion::update(const Eigen::Ref<const Eigen::VectorXd>& y,
                          const std::array<bool, 2>& valid) {
  if (!initialised_)
    throw CallOrderError("WrenchFusion.update: called before reset(x0, P0)");
  for (int i = 0; i < 2; ++i)
    checkRows(y, n_, valid[i] ? i * k_ : 0, valid[i] ? k_ : 0, "y", "2k stacked sensor readings");
  int m = 0;
  for (int i = 0; i < 2; ++i)
    if (valid[i])
      for (int r = 0; r < k_; ++r) rows_[m++] = i * k_ + r;
  innovation_.setZero(n_);
  nis_ = 0;
  nis_dof_ = m;
  if (m == 0) return;  // coast on the model
  nu_.resize(m);
  S_.resize(m, m);
  K_.resize(n_, m);  // P H^T first, then the gain
  for (int a = 0; a < m; ++a) {
    nu_[a] = y[rows_[a]] - x_[rows_[a]];
    for (int b = 0; b < m; ++b) S_(a, b) = P_(rows_[a], rows_[b]);
    S_(a, a) += r_diag_[rows_[a]];
    K_.col(a) = P_.col(rows_[a]);
  }
  Eigen::LLT<Matrix> llt(S_);
  // K = P H^T S^-1  <=>  K^T = S^-1 (P H^T)^T
  tmp_.resize(m, n_);
  tmp_ = llt.solve(K_.transpose());
  K_ = tmp_.transpose();
  x_.noalias() += K_ * nu_;
  // Joseph form: P = (I - K H) P (I - K H)^T + K R K^T.
  IKH_.setIdentity(n_, n_);
  for (int b = 0; b < m; ++b) IKH_.col(rows_[b]) -= K_.col(b);
  tmp_.resize(n_, n_);
  tmp_.noalias() = IKH_ * P_;
  P_.noalias() = tmp_ * IKH_.transpose();
  for (int b = 0; b < m; ++b) {
    const double r = r_diag_[rows_[b]];
    P_.noalias() += r * K_.col(b) * K_.col(b).transpose();
  }
  tmp_ = 0.5 * (P_ + P_.transpose());
  P_ = tmp_;
  for (int a = 0; a < m; ++a) innovation_[rows_[a]] = nu_[a];
  scratch_.resize(m);
  scratch_ = llt.solve(nu_);
  nis_ = nu_.dot(scratch_);
  scratch_.resize(n_);
}

double WrenchFusion::nees(const Eigen::Ref<const Eigen::VectorXd>& truth) const {
  if (!initialised_) throw CallOrderError("WrenchFusion.nees: called before reset(x0, P0)");
  detail::checkVector(truth, n_, "truth", "2k stacked wrenches");
  const Vector e = x_ - truth;
  const Eigen::LLT<Matrix> llt(P_);
  const Vector Pe = llt.solve(e);
  return e.dot(Pe);
}

FusionBandwidth WrenchFusion::bandwidth(bool force_axis) const {
  const double q = force_axis ? settings_.q_abs_force : settings_.q_abs_moment;
  const double s = force_axis ? settings_.force_noise : settings_.moment_noise;
  return fusionBandwidth(q * q, s * s, settings_.period);
}

// --- monitor --------------------------------------------------------------------------------------

const char* toString(SensorFaultKind kind) {
  switch (kind) {
    case SensorFaultKind::None: return "none";
    case SensorFaultKind::Dropout: return "dropout";
    case SensorFaultKind::Saturation: return "saturation";
    case SensorFaultKind::Offset: return "offset";
  }
  return "none";
}

const char* toString(ObjectEventKind kind) {
  switch (kind) {
    case ObjectEventKind::None: return "none";
    case ObjectEventKind::ExternalWrench: return "external_wrench";
    case ObjectEventKind::ObjectChange: return "object_change";
  }
  return "none";
}

WrenchMonitorInput::WrenchMonitorInput(int k) {
  checkTaskDimension(k, "k");
  y.setZero(2 * k);
  y_filtered.setZero(2 * k);
  Sigma_y.setIdentity(2 * k, 2 * k);
  lambda_j.setZero(2 * k);
  Sigma_j.setIdentity(2 * k, 2 * k);
  b_j.setZero(2 * k);
}

namespace {

void checkParameters(const Eigen::Ref<const Eigen::VectorXd>& pi,
                     const Eigen::Ref<const Eigen::MatrixXd>& Sigma_pi) {
  detail::checkVector(pi, 10, "pi", "inertial parameters (m, m c, I)");
  if (!(pi[0] > 0))
    throw InvalidArgument("pi: expected a mass pi[0] > 0 [kg], got " + detail::fmt(pi[0]));
  checkSymmetric(Sigma_pi, 10, "Sigma_pi");
  const Eigen::Matrix<double, 10, 10> S = 0.5 * (Sigma_pi + Sigma_pi.transpose());
  const double lmin =
      Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 10, 10>>(S, Eigen::EigenvaluesOnly)
          .eigenvalues()
          .minCoeff();
  const double scale = std::max(1e-300, S.cwiseAbs().maxCoeff());
  if (lmin < -1e-12 * scale)
    throw InvalidArgument("Sigma_pi: expected a positive semidefinite matrix, got smallest "
                          "eigenvalue " + detail::fmt(lmin));
}

}  // namespace

WrenchMonitor::WrenchMonitor(const WrenchMonitorSettings& settings,
                             const Eigen::Ref<const Eigen::VectorXd>& pi,
                             const Eigen::Ref<const Eigen::MatrixXd>& Sigma_pi)
    : settings_(settings) {
  checkTaskDimension(settings.k, "k");
  detail::checkPositive(settings.period, "period");
  checkProbability(settings.alpha, "alpha");
  if (settings.persistence < 1 || settings.persistence > 1000000)
    throw InvalidArgument("persistence: expected an integer in [1, 1000000] (samples), got " +
                          std::to_string(settings.persistence));
  if (settings.dropout_samples < 1 || settings.dropout_samples > 1000000)
    throw InvalidArgument("dropout_samples: expected an integer in [1, 1000000] (samples), got " +
                          std::to_string(settings.dropout_samples));
  if (!(settings.force_range > 0))
    throw InvalidArgument("force_range: expected a number > 0 [N] (inf: no range), got " +
                          detail::fmt(settings.force_range));
  if (!(settings.moment_range > 0))
    throw InvalidArgument("moment_range: expected a number > 0 [N m] (inf: no range), got " +
                          detail::fmt(settings.moment_range));
  checkNonNegative(settings.settle_time, "settle_time");
  checkNonNegative(settings.isolation_window, "isolation_window");
  detail::checkPositive(settings.change_radius, "change_radius");
  k_ = settings.k;
  threshold_k_ = chiSquareUpperQuantile(k_, settings.alpha);
  threshold_6_ = chiSquareUpperQuantile(6, settings.alpha);
  threshold_remainder_[0] = std::numeric_limits<double>::infinity();
  for (int d = 1; d <= 6; ++d) threshold_remainder_[d] = chiSquareUpperQuantile(d, settings.alpha);
  checkParameters(pi, Sigma_pi);
  pi0_ = pi;
  Sigma_pi0_ = 0.5 * (Sigma_pi + Sigma_pi.transpose());
  reset();
}

void WrenchMonitor::reset() {
  pi_ = pi0_;
  Sigma_pi_ = Sigma_pi0_;
  pi_before_ = pi0_;
  Sigma_before_ = Sigma_pi0_;
  r_o_.setZero();
  remainder_.setZero();
  S_o_.setIdentity();
  theta_.setZero();
  theta_cov_.setZero();
  remainder_dof_ = 6;
  remainder_over_ = 0;
  settle_until_ = 0;
  for (auto& e : e_) e.setZero();
  over_start_ = missing_start_ = saturated_start_ = {0.0, 0.0};
  state_ = WrenchMonitorState();
  state_.threshold_sensor = threshold_k_;
  state_.threshold_object = threshold_6_;
  state_.threshold_remainder = threshold_remainder_[6 - 4];
}

void WrenchMonitor::reset(const Eigen::Ref<const Eigen::VectorXd>& pi,
                          const Eigen::Ref<const Eigen::MatrixXd>& Sigma_pi) {
  checkParameters(pi, Sigma_pi);
  pi0_ = pi;
  Sigma_pi0_ = 0.5 * (Sigma_pi + Sigma_pi.transpose());
  reset();
}

void WrenchMonitor::clearSensorFault(int sensor) {
  if (sensor != 0 && sensor != 1)
    throw InvalidArgument("sensor: expected 0 (hand a) or 1 (hand b), got " +
                          std::to_string(sensor));
  state_.sensors[sensor] = SensorMonitorState();
  if (!state_.sensors[0].faulty || !state_.sensors[1].faulty) state_.joint_side_suspect = false;
}

Eigen::Matrix<double, Eigen::Dynamic, 1, 0, 6, 1> WrenchMonitor::sensorResidual(int sensor) const {
  if (sensor != 0 && sensor != 1)
    throw InvalidArgument("sensor: expected 0 (hand a) or 1 (hand b), got " +
                          std::to_string(sensor));
  return e_[sensor].head(k_);
}

void WrenchMonitor::checkInput(const WrenchMonitorInput& in) const {
  const int n = 2 * k_;
  if (!std::isfinite(in.t))
    throw InvalidArgument("t: expected a finite time [s], got " + detail::fmt(in.t));
  if (state_.samples > 0 && !(in.t > state_.t))
    throw InvalidArgument("t: expected a time after the last update's t = " +
                          detail::fmt(state_.t) + " s, got " + detail::fmt(in.t));
  for (int i = 0; i < 2; ++i) {
    const bool read = !in.missing[i];
    checkRows(in.y, n, read ? i * k_ : 0, read ? k_ : 0, "y", "2k raw sensor readings");
    checkRows(in.y_filtered, n, read ? i * k_ : 0, read ? k_ : 0, "y_filtered",
              "2k filtered sensor readings");
  }
  if (in.Sigma_y.rows() != n || in.Sigma_y.cols() != n)
    detail::checkMatrix(in.Sigma_y, n, n, "Sigma_y");
  for (int i = 0; i < 2; ++i) {
    const char* name = i == 0 ? "Sigma_y (block of sensor a)" : "Sigma_y (block of sensor b)";
    checkSymmetric(in.Sigma_y.block(i * k_, i * k_, k_, k_), k_, name);
  }
  detail::checkVector(in.lambda_j, n, "lambda_j", "2k joint-side wrench estimate");
  checkSymmetric(in.Sigma_j, n, "Sigma_j");
  detail::checkVector(in.b_j, n, "b_j", "2k per-axis model-error bounds");
  for (int i = 0; i < n; ++i)
    if (in.b_j[i] < 0)
      throw InvalidArgument("b_j: expected bounds >= 0, got " + detail::fmt(in.b_j[i]) +
                            " at index " + std::to_string(i));
  if (in.object_valid) {
    detail::checkMatrix(in.Y, 6, 10, "Y");
    detail::checkVector(in.w, 6, "w", "wrench of the hands on the object");
    checkSymmetric(in.Sigma_w, 6, "Sigma_w");
    detail::checkRotation(in.R, "R");
  }
}

void WrenchMonitor::fitObjectChange(const Eigen::Matrix<double, 6, 10>& Y,
                                    const Eigen::Matrix<double, 6, 1>& r) {
  // Whitened least squares with a plausibility prior: min |L^-1 (A theta - r)|^2 + |D theta|^2,
  // S_o = L L^T, D = diag(1 / (10 m), 1 / (m rho) (3)), rho = change_radius (an added mass near
  // the object, no larger than ten objects). Solved by the QR of the stacked 10 x 4 system.
  const Eigen::LLT<Eigen::Matrix<double, 6, 6>> llt(S_o_);
  Eigen::Matrix<double, 10, 4> Aw = Eigen::Matrix<double, 10, 4>::Zero();
  Aw.topRows<6>() = Y.leftCols<4>();
  llt.matrixL().solveInPlace(Aw.topRows<6>());
  Eigen::Matrix<double, 10, 1> rw = Eigen::Matrix<double, 10, 1>::Zero();
  rw.head<6>() = r;
  llt.matrixL().solveInPlace(rw.head<6>());
  const double m = std::max(pi_[0], 1e-6);
  const double rho = std::max(settings_.change_radius, 1e-9);
  Aw(6, 0) = 1.0 / (10.0 * m);
  for (int j = 1; j < 4; ++j) Aw(6 + j, j) = 1.0 / (m * rho);
  const Eigen::HouseholderQR<Eigen::Matrix<double, 10, 4>> qr(Aw);
  theta_ = qr.solve(rw);
  const Eigen::Matrix4d R = qr.matrixQR().topRows<4>().triangularView<Eigen::Upper>();
  const Eigen::Matrix4d R_inv = R.inverse();
  theta_cov_ = R_inv * R_inv.transpose();
  const Eigen::Matrix<double, 10, 1> e = rw - Aw * theta_;
  remainder_.setZero();
  remainder_ = e.head<6>();
  remainder_dof_ = 2;
  state_.d_remainder = e.squaredNorm();
  state_.threshold_remainder = threshold_remainder_[remainder_dof_];
}

void WrenchMonitor::absorb(const Eigen::Matrix<double, 10, 1>& pi_base,
                           const Eigen::Matrix<double, 10, 10>& Sigma_base) {
  ObjectMonitorState& o = state_.object;
  const double dm = theta_[0];
  const Eigen::Vector3d dmc = theta_.tail<3>();
  o.dm = dm;
  o.dm_std = std::sqrt(std::max(0.0, theta_cov_(0, 0)));
  pi_ = pi_base;
  pi_[0] += dm;
  pi_.segment<3>(1) += dmc;
  // Where the mass sits, p = delta(m c) / dm, when dm is significant (3 sigma). Its own inertia
  // dm (|p|^2 I - p p^T) is not absorbed: the component of p that the motion barely excites (at
  // rest, the one along gravity) is noise, and squared into the inertia it would be a large,
  // uncovered error; a small mass's inertia acts only through angular accelerations.
  const bool significant = std::abs(dm) > 3.0 * o.dm_std && std::abs(dm) > 1e-12;
  o.point = significant ? Eigen::Vector3d(dmc / dm) : Eigen::Vector3d::Zero();
  if (pi_[0] > 0 && pi_base[0] > 0)
    o.com_shift = pi_.segment<3>(1) / pi_[0] - pi_base.segment<3>(1) / pi_base[0];
  else
    o.com_shift.setZero();
  Sigma_pi_ = Sigma_base;
  Sigma_pi_.topLeftCorner<4, 4>() += theta_cov_;
}

void WrenchMonitor::setWrench(const WrenchMonitorInput& in) {
  ObjectMonitorState& o = state_.object;
  // w - Y pi = -w_ext: the external wrench on the object, rotated to the world.
  o.force = -(in.R * r_o_.head<3>());
  o.moment = -(in.R * r_o_.tail<3>());
  o.force_norm = o.force.norm();
  o.direction = o.force_norm > 0 ? Eigen::Vector3d(o.force / o.force_norm) : Eigen::Vector3d::Zero();
  o.peak_force = std::max(o.peak_force, o.force_norm);
}

void WrenchMonitor::withdrawObjectEvent(double sensor_onset) {
  ObjectMonitorState& o = state_.object;
  if (o.kind == ObjectEventKind::None || o.withdrawn) return;
  if (!(o.start_time >= sensor_onset - settings_.isolation_window)) return;
  if (o.kind == ObjectEventKind::ObjectChange) {
    pi_ = pi_before_;
    Sigma_pi_ = Sigma_before_;
  }
  const double start = o.start_time, detected = o.detected_time;
  o = ObjectMonitorState();
  o.start_time = start;
  o.detected_time = detected;
  o.end_time = state_.t;
  o.withdrawn = true;
}

const WrenchMonitorState& WrenchMonitor::update(const WrenchMonitorInput& in) {
  checkInput(in);
  // Statistics first (a covariance that is not positive definite throws before any decision
  // changes).
  std::array<double, 2> d{{0.0, 0.0}};
  for (int i = 0; i < 2; ++i) {
    if (in.missing[i]) continue;
    const int o = i * k_;
    Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, 6, 6> S =
        in.Sigma_y.block(o, o, k_, k_) + in.Sigma_j.block(o, o, k_, k_);
    for (int r = 0; r < k_; ++r) S(r, r) += in.b_j[o + r] * in.b_j[o + r];
    const Eigen::LLT<Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, 6, 6>> llt(S);
    if (llt.info() != Eigen::Success)
      throw InvalidArgument(std::string("Sigma_y, Sigma_j, b_j: expected a positive definite "
                                        "residual covariance of sensor ") +
                            (i == 0 ? "a" : "b") + ", got one that is not");
    e_[i].head(k_) = in.y_filtered.segment(o, k_) - in.lambda_j.segment(o, k_);
    Eigen::Matrix<double, Eigen::Dynamic, 1, 0, 6, 1> Se = llt.solve(e_[i].head(k_));
    d[i] = e_[i].head(k_).dot(Se);
  }
  double d_o = 0;
  Eigen::LLT<Eigen::Matrix<double, 6, 6>> llt_o;
  if (in.object_valid) {
    const Eigen::Matrix<double, 6, 10>& Y = in.Y;
    const bool settling = state_.object.active && state_.object.kind == ObjectEventKind::ObjectChange;
    const Eigen::Matrix<double, 10, 1>& pi = settling ? pi_before_ : pi_;
    const Eigen::Matrix<double, 10, 10>& Sigma = settling ? Sigma_before_ : Sigma_pi_;
    S_o_ = 0.5 * (in.Sigma_w + in.Sigma_w.transpose());
    S_o_.noalias() += Y * Sigma * Y.transpose();
    llt_o.compute(S_o_);
    if (llt_o.info() != Eigen::Success)
      throw InvalidArgument("Sigma_w: expected Sigma_w + Y Sigma_pi Y^T positive definite, got "
                            "one that is not");
    r_o_ = in.w - Y * pi;
    d_o = r_o_.dot(llt_o.solve(r_o_));
  }

  state_.t = in.t;
  ++state_.samples;
  const int n = settings_.persistence;

  // --- sensors ---
  std::array<bool, 2> decided_offset{{false, false}};
  for (int i = 0; i < 2; ++i) {
    SensorMonitorState& s = state_.sensors[i];
    s.statistic = d[i];
    auto decide = [&](SensorFaultKind kind, double onset) {
      s.faulty = true;
      s.kind = kind;
      s.onset_time = onset;
      s.detected_time = in.t;
      ++state_.event_count;
      if (kind != SensorFaultKind::Dropout) withdrawObjectEvent(onset);
    };
    if (in.missing[i]) {
      s.over_count = 0;
      s.saturated_count = 0;
      if (s.missing_count++ == 0) missing_start_[i] = in.t;
      if (!s.faulty && s.missing_count >= settings_.dropout_samples)
        decide(SensorFaultKind::Dropout, missing_start_[i]);
      continue;
    }
    s.missing_count = 0;
    bool saturated = false;
    for (int r = 0; r < k_; ++r) {
      const bool force_axis = k_ == 6 ? r < 3 : r < 2;
      const double range = force_axis ? settings_.force_range : settings_.moment_range;
      saturated = saturated || std::abs(in.y[i * k_ + r]) >= range;
    }
    if (saturated) {
      if (s.saturated_count++ == 0) saturated_start_[i] = in.t;
    } else {
      s.saturated_count = 0;
    }
    if (d[i] > threshold_k_) {
      if (s.over_count++ == 0) over_start_[i] = in.t;
    } else {
      s.over_count = 0;
    }
    if (s.faulty) continue;
    if (s.over_count >= n) {
      if (s.saturated_count > 0) {
        decide(SensorFaultKind::Saturation, std::min(over_start_[i], saturated_start_[i]));
      } else {
        decide(SensorFaultKind::Offset, over_start_[i]);
        decided_offset[i] = true;
      }
    } else if (s.saturated_count >= n) {
      decide(SensorFaultKind::Saturation, saturated_start_[i]);
    }
  }
  if (decided_offset[0] && decided_offset[1]) state_.joint_side_suspect = true;

  // --- object ---
  state_.d_o = d_o;
  if (!in.object_valid) return state_;
  ObjectMonitorState& o = state_.object;
  if (o.active && o.kind == ObjectEventKind::ObjectChange) {
    // Settling: refit from the parameters before the event (r_o_, S_o_ are relative to them).
    fitObjectChange(in.Y, r_o_);
    remainder_over_ = state_.d_remainder > state_.threshold_remainder ? remainder_over_ + 1 : 0;
    if (remainder_over_ >= n) {  // not a change of the object after all: a push
      pi_ = pi_before_;
      Sigma_pi_ = Sigma_before_;
      o.kind = ObjectEventKind::ExternalWrench;
      o.dm = 0;
      o.dm_std = 0;
      o.point.setZero();
      o.com_shift.setZero();
      o.under_count = 0;
      setWrench(in);
      return state_;
    }
    absorb(pi_before_, Sigma_before_);
    if (in.t >= settle_until_) {
      o.active = false;
      o.end_time = in.t;
    }
    return state_;
  }
  if (o.active) {  // an external wrench
    setWrench(in);
    if (d_o > threshold_6_) {
      o.under_count = 0;
      o.end_time = std::numeric_limits<double>::quiet_NaN();
    } else if (o.under_count++ == 0) {
      o.end_time = in.t;
    }
    if (o.under_count >= n) o.active = false;
    return state_;
  }
  // A healthy sensor over its threshold: the signature of a sensor fault, not of the object.
  bool sensors_quiet = true;
  for (const auto& s : state_.sensors) sensors_quiet = sensors_quiet && (s.faulty || s.over_count == 0);
  if (d_o > threshold_6_ && sensors_quiet) {
    if (o.over_count++ == 0) o.start_time = in.t;
  } else {
    o.over_count = 0;
  }
  if (o.over_count < n) return state_;
  // A new event.
  const double start = o.start_time;
  o = ObjectMonitorState();
  o.start_time = start;
  o.detected_time = in.t;
  o.active = true;
  ++state_.event_count;
  fitObjectChange(in.Y, r_o_);
  if (state_.d_remainder <= state_.threshold_remainder) {
    o.kind = ObjectEventKind::ObjectChange;
    pi_before_ = pi_;
    Sigma_before_ = Sigma_pi_;
    remainder_over_ = 0;
    settle_until_ = in.t + settings_.settle_time;
    absorb(pi_before_, Sigma_before_);
    if (in.t >= settle_until_) {
      o.active = false;
      o.end_time = in.t;
    }
  } else {
    o.kind = ObjectEventKind::ExternalWrench;
    setWrench(in);
  }
  return state_;
}

}  // namespace bimanual
