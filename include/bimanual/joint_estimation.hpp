#pragma once
/// Joint-side estimators of the arms: the external joint torque and the contact forces from the
/// generalised momentum (no joint accelerations, no wrist sensors), and (q, v, a) from encoders.
///
/// MomentumObserver [DeLuca 2005]: with p = M(q) v and, from [Shahbazi] eq. (1) (h = C v + g + D v,
/// M_dot = C + C^T),
///   p_dot = S^T tau + C^T(q, v) v - g(q) - D v + tau_ext,   tau_ext = J_a^T lambda_a + J_b^T lambda_b,
/// the residual
///   r(t) = K (p(t) - p(0) - integral_0^t (S^T tau + C^T v - g - D v + r) ds)
/// obeys r_dot = K (tau_ext - r) (K diagonal [1/s]): a first-order low pass of tau_ext that needs
/// no acceleration. lambda = [lambda_a; lambda_b] follows by least squares, J^T lambda = r.
///
/// JointStateEstimator: a per-joint constant-acceleration Kalman filter on the encoder readings
/// [BarShalom 2001], run with its steady-state gain (a fixed third-order linear filter) found by
/// the doubling iteration of the Riccati equation [Anderson 1978].

#include "bimanual/contact_force.hpp"
#include "bimanual/system_model.hpp"

#include <pinocchio/multibody/fwd.hpp>

#include <Eigen/Core>

#include <memory>

namespace bimanual {

/// x_{k+1} = x_k + K dt (u_k - x_k), per entry with diagonal gains K [1/s] and period dt [s]: the
/// forward-Euler discretisation of x_dot = K (u - x), time constant 1/K. It is the dynamics of
/// MomentumObserver's residual: with the torque held over a period and tau_ext constant over it,
/// r_{k+1} = r_k + K dt (tau_ext - r_k) up to the quadrature error of the observer's integral
/// (O(dt^3) per step, see MomentumObserver). Filtering a wrist-sensor reading u with the same
/// K and dt gives a signal that can be compared with the observer's estimate sample by sample.
class FirstOrderFilter {
 public:
  /// `gains` K (size n, all > 0 with K dt < 1), `period` dt > 0. x starts at zero.
  FirstOrderFilter(const Eigen::Ref<const Eigen::VectorXd>& gains, double period);
  /// The same gain K for all `size` entries.
  FirstOrderFilter(double gain, double period, int size);

  /// x = x0 (size n, finite).
  void reset(const Eigen::Ref<const Eigen::VectorXd>& x0);
  /// One period: x += K dt (u - x). `u` (n) finite. Allocates nothing; returns x.
  const Eigen::VectorXd& update(const Eigen::Ref<const Eigen::VectorXd>& u);

  const Eigen::VectorXd& value() const { return x_; }
  const Eigen::VectorXd& gains() const { return K_; }
  double period() const { return dt_; }
  int size() const { return static_cast<int>(x_.size()); }

 private:
  Eigen::VectorXd K_;  ///< (n) gains [1/s]
  Eigen::VectorXd a_;  ///< (n) K dt
  Eigen::VectorXd x_;  ///< (n) state
  double dt_;
};

/// Stationary variance of x_{k+1} = (1 - K dt) x_k + K dt n_k for white n_k of variance sigma^2:
/// K dt sigma^2 / (2 - K dt). For MomentumObserver, n_k is the error of the torque it is given
/// (white, std sigma per joint, S = I), so this is the variance of each r_i at rest without
/// contact; per entry of `gains`. Throws InvalidArgument unless K > 0, K dt < 1, sigma >= 0.
Eigen::VectorXd stationaryResidualVariance(const Eigen::Ref<const Eigen::VectorXd>& gains,
                                           double period, double sigma);

/// Generalised-momentum observer of the external joint torque [DeLuca 2005] and the contact
/// forces that cause it.
///
/// Discretisation, at the fixed period dt, samples (q_k, v_k) and the torque tau_k held over
/// (t_k, t_{k+1}] (zero-order hold):
///   I_{k+1} = I_k + dt (S^T tau_k + r_k) + dt/2 (phi_k + phi_{k+1}),  phi = C^T v - g - D v
///   r_{k+1} = K (p_{k+1} - I_{k+1}),                                   I_0 = p_0, r_0 = 0
/// The held torque is integrated exactly, the state terms phi by the trapezoid rule (local error
/// -dt^3/12 phi_ddot, second order), and r by forward Euler. So, with p_{k+1} - p_k the exact
/// integral of p_dot over the period,
///   r_{k+1} = r_k + K dt (tau_ext_bar - r_k) + K e_k,   e_k = integral phi - dt/2 (phi_k + phi_{k+1})
/// where tau_ext_bar is the mean of tau_ext over the period: FirstOrderFilter's recursion, and for
/// a constant tau_ext the steady-state error |r - tau_ext| <= dt^2/12 max |phi_ddot|. The discrete
/// loop is stable for 0 < K dt < 1 (pole 1 - K dt in (0, 1): no ringing), which the constructor
/// demands.
///
/// update() evaluates M (crba), C (computeCoriolisMatrix), g (computeGeneralizedGravity) and the
/// hand Jacobians J_a, J_b (world-aligned at the grasp points, the task rows of robot_terms.hpp)
/// once at the new sample. Allocates nothing after construction.
class MomentumObserver {
 public:
  /// `gains` K (size nv, each > 0 with K dt < 1), `period` dt [s] > 0. `system` is copied.
  /// `rank_tolerance`: the relative threshold of the rank test of J^T (qrDiagonalRank).
  MomentumObserver(const SystemModel& system, const Eigen::Ref<const Eigen::VectorXd>& gains,
                   double period, double rank_tolerance = kDefaultRankTolerance);
  /// The same gain K for every joint.
  MomentumObserver(const SystemModel& system, double gain, double period,
                   double rank_tolerance = kDefaultRankTolerance);
  MomentumObserver(const MomentumObserver&) = delete;
  MomentumObserver& operator=(const MomentumObserver&) = delete;
  ~MomentumObserver();

  /// sqrt of the controller's default 1e-9, as the controller's own test of J = [J_a; J_b].
  static constexpr double kDefaultRankTolerance = 3.1622776601683795e-5;

  /// Starts at the state (q, v): I = p(q, v), r = 0, lambda = 0. Allocates nothing.
  void reset(const Eigen::Ref<const Eigen::VectorXd>& q, const Eigen::Ref<const Eigen::VectorXd>& v);
  /// One period: `q` (nq), `v` (nv) the new sample, `tau` (nu) the torque applied over the period
  /// that ended there. Throws InvalidArgument on a wrong size or a non-finite entry (nothing is
  /// changed then) and CallOrderError before reset(). Allocates nothing.
  void update(const Eigen::Ref<const Eigen::VectorXd>& q, const Eigen::Ref<const Eigen::VectorXd>& v,
              const Eigen::Ref<const Eigen::VectorXd>& tau);

  /// (nv) r, the estimate of tau_ext = J_a^T lambda_a + J_b^T lambda_b [N m or N].
  const Eigen::VectorXd& residual() const { return r_; }
  /// (2k) [lambda_a; lambda_b], the least-squares solution of J^T lambda = r at the last q (force
  /// and moment of the object on each hand, world axes at the grasp point, linear first). Zero
  /// when !lambdaIdentifiable().
  const Eigen::VectorXd& lambdaEstimate() const { return lambda_; }
  /// False when J^T (nv x 2k) does not have full column rank 2k at the last q (nv < 2k, or a hand
  /// at a singular configuration): lambda is then not determined by r.
  bool lambdaIdentifiable() const { return identifiable_; }
  /// (2k x nv) (J^T)^+ = R^-1 Q_1^T at the last q, lambda = (J^T)^+ r. Zero when not identifiable.
  const Eigen::MatrixXd& lambdaMap() const { return hand_qr_.C; }
  /// Numerical rank of J at the last q and the smallest pivot |R_ii| of its QR.
  int jacobianRank() const { return hand_qr_.rank; }
  double smallestPivot() const { return hand_qr_.min_abs_diag_R; }

  /// (J^T)^+ Sigma (J^T)^+^T into `out` (2k x 2k): the covariance of lambdaEstimate() for a
  /// residual of covariance `Sigma` (nv x nv). Returns false (out zero) when !lambdaIdentifiable().
  /// Throws InvalidArgument on wrong sizes or non-finite entries. Allocates nothing.
  bool lambdaCovariance(const Eigen::Ref<const Eigen::MatrixXd>& Sigma,
                        Eigen::Ref<Eigen::MatrixXd> out) const;
  /// The same, returned; throws SingularConfiguration when !lambdaIdentifiable().
  Eigen::MatrixXd lambdaCovariance(const Eigen::Ref<const Eigen::MatrixXd>& Sigma) const;

  const Eigen::VectorXd& gains() const { return K_; }
  double period() const { return dt_; }
  const SystemModel& system() const { return *system_; }
  /// Number of update() calls since reset().
  long steps() const { return steps_; }

 private:
  /// phi_ = C^T v - g - D v, p_ = M v and J_ at (q, v); allocates nothing.
  void evaluate(const Eigen::Ref<const Eigen::VectorXd>& q, const Eigen::Ref<const Eigen::VectorXd>& v);
  void solveLambda();

  std::shared_ptr<const SystemModel> system_;
  std::unique_ptr<pinocchio::Data> data_;
  Eigen::VectorXd K_;        ///< (nv) gains [1/s]
  double dt_;
  double rank_tolerance_;
  Eigen::VectorXd I_;        ///< (nv) p(0) + integral of S^T tau + phi + r
  Eigen::VectorXd r_;        ///< (nv) residual
  Eigen::VectorXd phi_;      ///< (nv) C^T v - g - D v at the last sample
  Eigen::VectorXd phi_new_;  ///< (nv) the same at the new sample
  Eigen::VectorXd p_;        ///< (nv) M v at the new sample
  Eigen::VectorXd lambda_;   ///< (2k)
  Eigen::MatrixXd M_;        ///< (nv, nv) symmetrised crba
  Eigen::MatrixXd J_;        ///< (2k, nv) [J_a; J_b]
  Eigen::Matrix<double, 6, Eigen::Dynamic> J6_;  ///< (6, nv) frame Jacobian scratch
  HandJacobianQR hand_qr_;
  mutable Eigen::MatrixXd cov_scratch_;  ///< (2k, nv) (J^T)^+ Sigma
  bool identifiable_ = false;
  bool started_ = false;
  long steps_ = 0;
};

/// Settings of JointStateEstimator.
struct EncoderModel {
  double noise = 0.0;       ///< sigma_q, std of the white reading noise [rad]
  double resolution = 0.0;  ///< delta, quantisation step [rad] (variance delta^2 / 12)
  double jerk_density = 1.0;  ///< s_j, spectral density of the white jerk [rad^2 / s^5]
};

/// (q, v, a) of each joint from encoder readings at period dt: the constant-acceleration model
///   x = (q, v, a),  x_{k+1} = F x_k + w_k,  F = [[1, dt, dt^2/2], [0, 1, dt], [0, 0, 1]],
///   w_k ~ N(0, s_j Q1),  Q1 = [[dt^5/20, dt^4/8, dt^3/6], [dt^4/8, dt^3/3, dt^2/2], [dt^3/6, dt^2/2, dt]]
///   z_k = q_k + n_k,  var(n) = R = sigma_q^2 + delta^2 / 12,
/// filtered with the steady-state Kalman gain L (the discrete Riccati equation iterated to
/// convergence at construction): x_k = F x_{k-1} + L (z_k - [F x_{k-1}]_q). The same L serves every
/// joint; update() is 15 multiply-adds per joint.
///
/// Behaviour: the filter reproduces polynomials of degree <= 2 exactly (zero steady-state error on
/// a step, a ramp and a parabola: the model is exact there); a constant jerk j leaves the steady
/// bias jerkLag() * j. Bandwidth and lag: for omega_c dt << 1 the filter is the steady-state
/// Kalman-Bucy filter of a triple integrator with reading-noise density R dt, whose gains are
/// (2 w, 2 w^2, w^3) with w = omega_c = (s_j / (R dt))^(1/6) [rad/s]: its poles are those of a
/// third-order Butterworth filter of cutoff omega_c, and from readings to q it is
///   H(s) = (2 w s^2 + 2 w^2 s + w^3) / (s^3 + 2 w s^2 + 2 w^2 s + w^3),
///   |H(i x w)|^2 = (1 + 4 x^4) / (1 + x^6):
/// a peak of sqrt(5/2) = 1.58 at omega_c, and the -3 dB point at x = 2.831 (x^2 the root of
/// y^3 - 8 y^2 - 1 = 0). A constant jerk j makes q lag by j / omega_c^3 (the error of H on
/// j t^3 / 6). bandwidth() and jerkLag() are the exact values of the discrete filter. Everything
/// depends on the parameters through rho = s_j dt^5 / R = (omega_c dt)^6 alone (in the units q,
/// v dt, a dt^2).
class JointStateEstimator {
 public:
  /// `nv` joints (>= 1), `period` dt > 0 [s]. Throws InvalidArgument naming the field of `encoder`
  /// that is out of range (noise, resolution >= 0 with noise^2 + resolution^2/12 > 0; jerk_density
  /// > 0, all finite), and when the Riccati iteration does not converge (parameters so extreme
  /// that the doubling iteration of the Riccati equation fails to converge in 200 steps).
  JointStateEstimator(int nv, double period, const EncoderModel& encoder);

  /// x = (q, 0, 0) for every joint. `q` (nv) finite. Allocates nothing.
  void reset(const Eigen::Ref<const Eigen::VectorXd>& q);
  /// x = (q, v, a), each (nv) finite.
  void reset(const Eigen::Ref<const Eigen::VectorXd>& q, const Eigen::Ref<const Eigen::VectorXd>& v,
             const Eigen::Ref<const Eigen::VectorXd>& a);
  /// One reading `q_measured` (nv). Throws InvalidArgument on a wrong size or a non-finite entry;
  /// CallOrderError before reset(). Allocates nothing.
  void update(const Eigen::Ref<const Eigen::VectorXd>& q_measured);

  const Eigen::VectorXd& q() const { return q_; }  ///< (nv) [rad]
  const Eigen::VectorXd& v() const { return v_; }  ///< (nv) [rad/s]
  const Eigen::VectorXd& a() const { return a_; }  ///< (nv) [rad/s^2]

  /// (3) the steady-state gain L (for q, v, a).
  const Eigen::Vector3d& gain() const { return L_; }
  /// (3x3) steady-state a-posteriori covariance P of (q, v, a) under the model (white jerk of
  /// density s_j and reading noise R): the Riccati equation's fixed point.
  const Eigen::Matrix3d& steadyStateCovariance() const { return P_; }
  /// (3) sqrt(diag P): the stationary error std of (q, v, a) for a signal whose jerk is the
  /// model's white jerk.
  Eigen::Vector3d steadyStateStd() const { return P_.diagonal().cwiseSqrt(); }
  /// (3) stationary error std of (q, v, a) for a signal without jerk (any polynomial of degree
  /// <= 2): the reading noise alone through the filter, X = A X A^T + L R L^T, A = (I - L H) F.
  Eigen::Vector3d stationaryStd() const { return noise_std_; }
  /// (3) steady-state error (q, v, a)_true - estimate per unit constant jerk [s^3, s^2, s].
  const Eigen::Vector3d& jerkLag() const { return jerk_lag_; }
  /// -3 dB frequency of the discrete filter from readings to q [rad/s], the first one above the
  /// peak near omega_c (pi/dt if the gain stays above 1/sqrt(2) up to Nyquist); about
  /// 2.831 butterworthCutoff() for omega_c dt << 1.
  double bandwidth() const { return bandwidth_; }
  /// omega_c = (s_j / (R dt))^(1/6) [rad/s]: the radius of the continuous-time limit's
  /// Butterworth poles (see the class comment).
  double butterworthCutoff() const;

  double period() const { return dt_; }
  int size() const { return static_cast<int>(q_.size()); }
  const EncoderModel& encoder() const { return encoder_; }
  /// R = noise^2 + resolution^2 / 12 [rad^2].
  double measurementVariance() const { return R_; }

 private:
  double dt_;
  EncoderModel encoder_;
  double R_;
  Eigen::Vector3d L_;
  Eigen::Matrix3d P_;
  Eigen::Vector3d noise_std_;
  Eigen::Vector3d jerk_lag_;
  double bandwidth_ = 0.0;
  Eigen::VectorXd q_, v_, a_;
  bool started_ = false;
};

}  // namespace bimanual
