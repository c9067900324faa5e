// The momentum observer's per-step terms come from Pinocchio's algorithms called, as in
// robot_terms.cpp, with Eigen::Ref<const Eigen::VectorXd> arguments, so that they link against the
// explicit instantiations of libpinocchio_default.
#include "bimanual/joint_estimation.hpp"

#include "bimanual/errors.hpp"
#include "bimanual/task_space.hpp"

#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/multibody.hpp>

#include <Eigen/LU>

#include <cmath>
#include <complex>
#include <limits>
#include <sstream>

namespace bimanual {

using ConstRef = Eigen::Ref<const Eigen::VectorXd>;

namespace {

/// Throws InvalidArgument unless period is finite and > 0.
void checkPeriod(double period) {
  if (!(std::isfinite(period) && period > 0.0)) {
    std::ostringstream msg;
    msg << "period: expected a finite sampling period > 0 [s], got " << detail::fmt(period);
    throw InvalidArgument(msg.str());
  }
}

/// Throws InvalidArgument unless every gain K is finite with 0 < K and K dt < 1 (`size` entries).
void checkGains(const ConstRef& K, Eigen::Index size, double dt, const char* what) {
  if (K.size() != size) {
    std::ostringstream msg;
    msg << "gains: expected a vector of size " << size << " (" << what << "), got size "
        << K.size();
    throw InvalidArgument(msg.str());
  }
  for (Eigen::Index i = 0; i < K.size(); ++i) {
    if (!(std::isfinite(K[i]) && K[i] > 0.0)) {
      std::ostringstream msg;
      msg << "gains: expected finite gains K > 0 [1/s], got " << detail::fmt(K[i]) << " at index "
          << i;
      throw InvalidArgument(msg.str());
    }
    if (!(K[i] * dt < 1.0)) {
      std::ostringstream msg;
      msg << "gains: expected K < 1 / period = " << detail::fmt(1.0 / dt)
          << " [1/s] (K period < 1 keeps the discrete filter x += K dt (u - x) stable and free "
             "of ringing: its pole is 1 - K dt), got K = "
          << detail::fmt(K[i]) << " at index " << i << " (K period = " << detail::fmt(K[i] * dt)
          << ")";
      throw InvalidArgument(msg.str());
    }
  }
}

/// Throws InvalidArgument unless x is finite and >= 0.
void checkNonNegative(double x, const char* name, const char* unit) {
  if (!(std::isfinite(x) && x >= 0.0)) {
    std::ostringstream msg;
    msg << name << ": expected a finite value >= 0 " << unit << ", got " << detail::fmt(x);
    throw InvalidArgument(msg.str());
  }
}

}  // namespace

// --- FirstOrderFilter ----------------------------------------------------------------------------

FirstOrderFilter::FirstOrderFilter(const ConstRef& gains, double period) : dt_(period) {
  checkPeriod(period);
  if (gains.size() == 0)
    throw InvalidArgument("gains: expected at least one gain, got an empty vector");
  checkGains(gains, gains.size(), period, "one gain per entry");
  K_ = gains;
  a_ = K_ * dt_;
  x_.setZero(K_.size());
}

FirstOrderFilter::FirstOrderFilter(double gain, double period, int size)
    : FirstOrderFilter(
          [&] {
            if (size < 1) {
              std::ostringstream msg;
              msg << "size: expected at least 1 entry, got " << size;
              throw InvalidArgument(msg.str());
            }
            return Eigen::VectorXd::Constant(size, gain);
          }(),
          period) {}

void FirstOrderFilter::reset(const ConstRef& x0) {
  detail::checkVector(x0, x_.size(), "x", "the filter's size");
  x_ = x0;
}

const Eigen::VectorXd& FirstOrderFilter::update(const ConstRef& u) {
  detail::checkVector(u, x_.size(), "u", "the filter's size");
  x_.array() += a_.array() * (u.array() - x_.array());
  return x_;
}

Eigen::VectorXd stationaryResidualVariance(const ConstRef& gains, double period, double sigma) {
  checkPeriod(period);
  if (gains.size() == 0)
    throw InvalidArgument("gains: expected at least one gain, got an empty vector");
  checkGains(gains, gains.size(), period, "one gain per joint");
  checkNonNegative(sigma, "sigma", "(std of the torque noise)");
  // x = sum_i (1 - a)^i a n: var = a^2 sigma^2 / (1 - (1 - a)^2) = a sigma^2 / (2 - a), a = K dt.
  const Eigen::ArrayXd a = gains.array() * period;
  return (a * sigma * sigma / (2.0 - a)).matrix();
}

// --- MomentumObserver ----------------------------------------------------------------------------

MomentumObserver::MomentumObserver(const SystemModel& system, const ConstRef& gains, double period,
                                   double rank_tolerance)
    : system_(std::make_shared<const SystemModel>(system)),
      data_(std::make_unique<pinocchio::Data>(system_->robot())),
      dt_(period),
      rank_tolerance_(rank_tolerance),
      hand_qr_(system_->nv(), system_->k()) {
  checkPeriod(period);
  const int nv = system_->nv(), k = system_->k();
  checkGains(gains, nv, period, "model.nv, one gain per joint");
  if (!(std::isfinite(rank_tolerance) && rank_tolerance > 0.0 && rank_tolerance < 1.0)) {
    std::ostringstream msg;
    msg << "rank_tolerance: expected a relative threshold in (0, 1), got "
        << detail::fmt(rank_tolerance);
    throw InvalidArgument(msg.str());
  }
  K_ = gains;
  I_.setZero(nv);
  r_.setZero(nv);
  phi_.setZero(nv);
  phi_new_.setZero(nv);
  p_.setZero(nv);
  lambda_.setZero(2 * k);
  M_.setZero(nv, nv);
  J_.setZero(2 * k, nv);
  J6_.setZero(6, nv);
  hand_qr_.C.setZero();
  cov_scratch_.setZero(2 * k, nv);
}

MomentumObserver::MomentumObserver(const SystemModel& system, double gain, double period,
                                   double rank_tolerance)
    : MomentumObserver(system, Eigen::VectorXd::Constant(system.nv(), gain), period,
                       rank_tolerance) {}

MomentumObserver::~MomentumObserver() = default;

void MomentumObserver::evaluate(const ConstRef& q, const ConstRef& v) {
  const pinocchio::Model& model = system_->robot();
  pinocchio::Data& data = *data_;
  const TaskSpace space = system_->taskSpace();
  const int k = system_->k();
  pinocchio::computeCoriolisMatrix(model, data, q, v);  // data.C, with M_dot = C + C^T
  pinocchio::computeGeneralizedGravity(model, data, q);  // data.g
  // Last, so that its by-products data.oMi and the joint Jacobians data.J are those the hands'
  // Jacobians read (as robot_terms.cpp's default algorithm does).
  pinocchio::crba(model, data, q, pinocchio::Convention::WORLD);  // upper triangle of data.M
  M_ = data.M;
  M_.triangularView<Eigen::StrictlyLower>() = M_.transpose().triangularView<Eigen::StrictlyLower>();
  p_.noalias() = M_ * v;
  phi_new_.noalias() = data.C.transpose() * v;
  phi_new_ -= data.g;
  phi_new_.array() -= system_->damping().array() * v.array();
  const pinocchio::FrameIndex frames[2] = {system_->frameA(), system_->frameB()};
  for (int hand = 0; hand < 2; ++hand) {
    J6_.setZero();
    pinocchio::updateFramePlacement(model, data, frames[hand]);
    pinocchio::getFrameJacobian(model, data, frames[hand], pinocchio::LOCAL_WORLD_ALIGNED, J6_);
    for (int i = 0; i < k; ++i) J_.row(hand * k + i) = J6_.row(spatialRow(space, i));
  }
}

void MomentumObserver::solveLambda() {
  identifiable_ = tryComputeHandJacobianQR(J_, rank_tolerance_, hand_qr_);
  if (identifiable_) {
    lambda_.noalias() = hand_qr_.C * r_;
  } else {
    hand_qr_.C.setZero();
    lambda_.setZero();
  }
}

void MomentumObserver::reset(const ConstRef& q, const ConstRef& v) {
  detail::checkVector(q, system_->nq(), "q", "model.nq");
  detail::checkVector(v, system_->nv(), "v", "model.nv");
  evaluate(q, v);
  I_ = p_;
  r_.setZero();
  phi_ = phi_new_;
  solveLambda();
  started_ = true;
  steps_ = 0;
}

void MomentumObserver::update(const ConstRef& q, const ConstRef& v, const ConstRef& tau) {
  if (!started_)
    throw CallOrderError(
        "MomentumObserver::update: call reset(q, v) first (it sets p(0) = M(q) v, r = 0)");
  detail::checkVector(q, system_->nq(), "q", "model.nq");
  detail::checkVector(v, system_->nv(), "v", "model.nv");
  detail::checkVector(tau, system_->nu(), "tau", "system.nu(), one torque per actuator");
  evaluate(q, v);
  // I += dt (S^T tau + r) + dt/2 (phi_k + phi_{k+1}): the held torque exactly, phi by the
  // trapezoid rule, r by forward Euler (the FirstOrderFilter recursion).
  I_.noalias() += dt_ * (system_->actuation().transpose() * tau);
  I_ += dt_ * r_ + (0.5 * dt_) * (phi_ + phi_new_);
  r_.array() = K_.array() * (p_.array() - I_.array());
  phi_.swap(phi_new_);
  solveLambda();
  ++steps_;
}

bool MomentumObserver::lambdaCovariance(const Eigen::Ref<const Eigen::MatrixXd>& Sigma,
                                        Eigen::Ref<Eigen::MatrixXd> out) const {
  const int nv = system_->nv(), k2 = 2 * system_->k();
  detail::checkMatrix(Sigma, nv, nv, "Sigma");
  if (out.rows() != k2 || out.cols() != k2) {
    std::ostringstream msg;
    msg << "out: expected a " << k2 << "x" << k2 << " matrix (2k), got " << out.rows() << "x"
        << out.cols();
    throw InvalidArgument(msg.str());
  }
  if (!identifiable_) {
    out.setZero();
    return false;
  }
  cov_scratch_.noalias() = hand_qr_.C * Sigma;
  out.noalias() = cov_scratch_ * hand_qr_.C.transpose();
  return true;
}

Eigen::MatrixXd MomentumObserver::lambdaCovariance(
    const Eigen::Ref<const Eigen::MatrixXd>& Sigma) const {
  const int k2 = 2 * system_->k();
  Eigen::MatrixXd out(k2, k2);
  if (!lambdaCovariance(Sigma, out)) {
    std::ostringstream msg;
    msg << "lambda covariance: the hand Jacobian J = [J_a; J_b] (" << k2 << " x " << system_->nv()
        << ") has rank " << hand_qr_.rank << " < 2k = " << k2 << " at the last q (smallest "
        << "|diag(R)| = " << detail::fmt(hand_qr_.min_abs_diag_R) << "): J^T lambda = r does "
        << "not determine lambda";
    throw SingularConfiguration(msg.str());
  }
  return out;
}

// --- JointStateEstimator -------------------------------------------------------------------------

namespace {

/// The steady state of the constant-acceleration filter in the scaled state (q, v dt, a dt^2) with
/// R = 1: F = [[1, 1, 1/2], [0, 1, 1], [0, 0, 1]], Q = rho Q1, rho = s_j dt^5 / R.
struct ScaledFilter {
  Eigen::Matrix3d F, Q, P_prior, P, A;
  Eigen::Vector3d L;
};

/// The filter's Riccati equation X = F X F^T - F X H^T (H X H^T + 1)^-1 H X F^T + Q by the
/// structure-preserving doubling algorithm (quadratic convergence; the plain iteration needs a
/// number of steps of the order of the filter's time constant in periods, 1 / rho^(1/6)):
/// A_0 = F^T, G_0 = H^T H, H_0 = Q; W = I + G H; A+ = A W^-1 A, G+ = G + A W^-1 G A^T,
/// H+ = H + A^T H W^-1 A; H -> X.
bool solveFilterRiccati(double rho, ScaledFilter& s, int& iterations) {
  s.F << 1, 1, 0.5, 0, 1, 1, 0, 0, 1;
  s.Q << 1.0 / 20, 1.0 / 8, 1.0 / 6, 1.0 / 8, 1.0 / 3, 1.0 / 2, 1.0 / 6, 1.0 / 2, 1.0;
  s.Q *= rho;
  Eigen::Matrix3d A = s.F.transpose(), G = Eigen::Matrix3d::Zero(), X = s.Q;
  G(0, 0) = 1.0;
  const Eigen::Matrix3d I = Eigen::Matrix3d::Identity();
  bool converged = false;
  for (iterations = 1; iterations <= 200; ++iterations) {
    const Eigen::Matrix3d W = I + G * X;
    const Eigen::PartialPivLU<Eigen::Matrix3d> lu(W);
    const Eigen::Matrix3d WinvA = lu.solve(A);       // W^-1 A
    const Eigen::Matrix3d WinvG = lu.solve(G);       // W^-1 G
    const Eigen::Matrix3d A_next = A * WinvA;
    const Eigen::Matrix3d G_next = G + A * WinvG * A.transpose();
    const Eigen::Matrix3d X_next = X + A.transpose() * X * WinvA;
    if (!X_next.allFinite()) return false;
    const double change = (X_next - X).cwiseAbs().maxCoeff();
    A = A_next;
    G = 0.5 * (G_next + G_next.transpose());
    X = 0.5 * (X_next + X_next.transpose());
    if (change <= 1e-15 * X.cwiseAbs().maxCoeff()) {
      converged = true;
      break;
    }
  }
  if (!converged) return false;
  // A few plain steps of the Riccati recursion polish the fixed point to rounding.
  for (int i = 0; i < 3; ++i) {
    const Eigen::Vector3d l = X.col(0) / (X(0, 0) + 1.0);
    const Eigen::Matrix3d post = X - l * X.row(0);
    X = s.F * post * s.F.transpose() + s.Q;
    X = 0.5 * (X + X.transpose());
  }
  s.P_prior = X;
  s.L = X.col(0) / (X(0, 0) + 1.0);
  Eigen::RowVector3d H = Eigen::RowVector3d::Zero();
  H(0) = 1.0;
  s.P = (I - s.L * H) * X;
  s.P = 0.5 * (s.P + s.P.transpose());
  s.A = (I - s.L * H) * s.F;
  // The fixed point's residual, relative to its size.
  const Eigen::Matrix3d residual = s.F * s.P * s.F.transpose() + s.Q - X;
  return s.P.allFinite() && residual.cwiseAbs().maxCoeff() <= 1e-9 * X.cwiseAbs().maxCoeff();
}

}  // namespace

JointStateEstimator::JointStateEstimator(int nv, double period, const EncoderModel& encoder)
    : dt_(period), encoder_(encoder) {
  if (nv < 1) {
    std::ostringstream msg;
    msg << "nv: expected at least 1 joint, got " << nv;
    throw InvalidArgument(msg.str());
  }
  checkPeriod(period);
  checkNonNegative(encoder.noise, "noise", "(reading noise std sigma_q [rad])");
  checkNonNegative(encoder.resolution, "resolution", "(quantisation step delta [rad])");
  if (!(std::isfinite(encoder.jerk_density) && encoder.jerk_density > 0.0)) {
    std::ostringstream msg;
    msg << "jerk_density: expected a finite spectral density s_j > 0 [rad^2/s^5] of the white "
           "jerk, got "
        << detail::fmt(encoder.jerk_density);
    throw InvalidArgument(msg.str());
  }
  R_ = encoder.noise * encoder.noise + encoder.resolution * encoder.resolution / 12.0;
  if (!(R_ > 0.0)) {
    std::ostringstream msg;
    msg << "noise, resolution: expected a measurement variance noise^2 + resolution^2 / 12 > 0 "
           "[rad^2] (a Kalman filter needs some reading noise; give the encoder's resolution), got "
           "noise = "
        << detail::fmt(encoder.noise) << ", resolution = " << detail::fmt(encoder.resolution);
    throw InvalidArgument(msg.str());
  }
  const double rho = encoder.jerk_density * std::pow(dt_, 5) / R_;
  ScaledFilter s;
  int iterations = 0;
  if (!(std::isfinite(rho) && rho > 0.0) || !solveFilterRiccati(rho, s, iterations)) {
    std::ostringstream msg;
    msg << "jerk_density, noise, resolution, period: the steady-state Riccati equation did not "
           "converge for rho = jerk_density period^5 / (noise^2 + resolution^2 / 12) = "
        << detail::fmt(rho) << " (the filter's cutoff times the period is rho^(1/6) = "
        << detail::fmt(std::pow(rho, 1.0 / 6.0)) << "); bring rho nearer to 1";
    throw InvalidArgument(msg.str());
  }
  // Back to (q, v, a): x = T x_scaled, T = diag(1, 1/dt, 1/dt^2); covariances carry R.
  const Eigen::Vector3d t(1.0, 1.0 / dt_, 1.0 / (dt_ * dt_));
  L_ = t.cwiseProduct(s.L);
  P_ = R_ * t.asDiagonal() * s.P * t.asDiagonal();

  // Reading noise alone: X = A X A^T + L L^T (R = 1), by the 9 x 9 Kronecker system.
  Eigen::Matrix<double, 9, 9> kron;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) kron.block<3, 3>(3 * i, 3 * j) = s.A(i, j) * s.A;
  const Eigen::Matrix3d LLt = s.L * s.L.transpose();
  const Eigen::Matrix<double, 9, 1> x =
      (Eigen::Matrix<double, 9, 9>::Identity() - kron)
          .partialPivLu()
          .solve(Eigen::Map<const Eigen::Matrix<double, 9, 1>>(LLt.data()));
  const Eigen::Matrix3d X = Eigen::Map<const Eigen::Matrix3d>(x.data());
  noise_std_ = (R_ * X.diagonal()).cwiseSqrt().cwiseProduct(t);

  // Constant jerk j: x_{k+1} = F x_k + g j, g = (dt^3/6, dt^2/2, dt) = T dt^3 (1/6, 1/2, 1); the
  // error e = x - x_hat obeys e+ = (I - L H)(F e + g j), so e = (I - A)^-1 (I - L H) g j.
  Eigen::RowVector3d H = Eigen::RowVector3d::Zero();
  H(0) = 1.0;
  const Eigen::Vector3d g_scaled = std::pow(dt_, 3) * Eigen::Vector3d(1.0 / 6, 0.5, 1.0);
  const Eigen::Vector3d e_scaled = (Eigen::Matrix3d::Identity() - s.A)
                                       .partialPivLu()
                                       .solve((Eigen::Matrix3d::Identity() - s.L * H) * g_scaled);
  jerk_lag_ = t.cwiseProduct(e_scaled);

  // -3 dB of z -> q_hat: |e_0^T (I - A e^{-i theta})^-1 L|, theta = omega dt, scanned upwards
  // geometrically from far below the cutoff, then bisected.
  auto gain = [&](double theta) {
    const std::complex<double> z = std::exp(std::complex<double>(0.0, -theta));
    const Eigen::Matrix3cd B = Eigen::Matrix3cd::Identity() - s.A.cast<std::complex<double>>() * z;
    const Eigen::Vector3cd h = B.partialPivLu().solve(s.L.cast<std::complex<double>>());
    return std::abs(h[0]);
  };
  const double half_power = std::sqrt(0.5), pi = 3.14159265358979323846;
  double lo = std::min(1e-3 * std::pow(rho, 1.0 / 6.0), 1e-3), hi = lo;
  bandwidth_ = pi / dt_;
  while (hi < pi) {
    const double next = std::min(hi * 1.02, pi);
    if (gain(next) < half_power) {
      lo = hi;
      hi = next;
      for (int i = 0; i < 60; ++i) {
        const double mid = 0.5 * (lo + hi);
        (gain(mid) < half_power ? hi : lo) = mid;
      }
      bandwidth_ = 0.5 * (lo + hi) / dt_;
      break;
    }
    hi = next;
  }

  q_.setZero(nv);
  v_.setZero(nv);
  a_.setZero(nv);
}

double JointStateEstimator::butterworthCutoff() const {
  return std::pow(encoder_.jerk_density / (R_ * dt_), 1.0 / 6.0);
}

void JointStateEstimator::reset(const ConstRef& q) {
  detail::checkVector(q, q_.size(), "q", "the estimator's number of joints");
  q_ = q;
  v_.setZero();
  a_.setZero();
  started_ = true;
}

void JointStateEstimator::reset(const ConstRef& q, const ConstRef& v, const ConstRef& a) {
  detail::checkVector(q, q_.size(), "q", "the estimator's number of joints");
  detail::checkVector(v, q_.size(), "v", "the estimator's number of joints");
  detail::checkVector(a, q_.size(), "a", "the estimator's number of joints");
  q_ = q;
  v_ = v;
  a_ = a;
  started_ = true;
}

void JointStateEstimator::update(const ConstRef& q_measured) {
  if (!started_)
    throw CallOrderError("JointStateEstimator::update: call reset(q) first");
  detail::checkVector(q_measured, q_.size(), "q_measured", "the estimator's number of joints");
  const double dt = dt_, half_dt2 = 0.5 * dt_ * dt_;
  for (Eigen::Index i = 0; i < q_.size(); ++i) {
    // Predict with F, correct with the steady-state gain.
    const double q_pred = q_[i] + dt * v_[i] + half_dt2 * a_[i];
    const double v_pred = v_[i] + dt * a_[i];
    const double innovation = q_measured[i] - q_pred;
    q_[i] = q_pred + L_[0] * innovation;
    v_[i] = v_pred + L_[1] * innovation;
    a_[i] = a_[i] + L_[2] * innovation;
  }
}

}  // namespace bimanual
