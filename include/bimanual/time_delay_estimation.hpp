#pragma once
/// Object-model-free control by time-delayed estimation, [Shahbazi] section III-C, eqs. (17)-(20).
///
/// The controller knows the arms but only a rough object: a diagonal inertia M_bar_o and an
/// assumed CoM (e.g. midway between the grasp points). With M_bar_1 = G_ob^-T M_bar_o G_ob^-1,
///   tau_nom(a) = (P S^T)^# P ((M + J_b^T M_bar_1 J_b) a + h)                        eq. (17)
///   H(t - L)   = tau(t - L) - tau_nom(a_measured)(t - L)                            eq. (19)
///   tau(t)     = tau_nom(a_des)(t) + H(t - L)                                       eq. (20)
/// and the force prediction lambda_hat = C (M a_des + h - S^T tau), eq. (14), uses no object
/// model at all. The delay L is `delay_steps` control periods (default 1). The torque cost is
/// 1/2 tau^T W_tau tau (tau0 = 0, as in the paper).
///
/// The caller supplies, at step t, the joint acceleration measured over the previous control
/// period. From joint encoders: a(t-1) ~ (v(t) - v(t-1)) / dt, the backward difference of the
/// velocities (filtered velocities if they are noisy); it is the mean acceleration under the
/// torque held during that period. Until `delay_steps` such measurements have arrived, H is the
/// first estimate chosen by ModelFreeSettings::initial_estimate: zero (the paper's choice) or the
/// rough model's static-hold term.
///
/// Routes (ControllerSettings::route of ModelFreeSettings::controller, see controller.hpp): on the
/// structured route (S square and invertible) the torque A^# P x of eq. (17) is the torque-cost
/// solve of structured_route.hpp on the family S^T tau = x - J_g^T lambda, and eq. (19) applies
/// the previous step's solve to M_bar_hat(t - L) a_measured + h(t - L): the step keeps that
/// step's M, h, J_ob, M_bar_o, J_g and grasp factor (O(nv^2 + nv k) numbers; they are read at the
/// start of the next step, before it overwrites them) instead of the paper's nv x nv matrix
/// A^# P M_bar_hat. The prediction of eq. (14) reuses the QR of K^T of eq. (21) (K = T J with T
/// invertible, so the rank test of K is J's and no QR of J is needed).

#include "bimanual/controller.hpp"

#include <Eigen/Core>

#include <vector>

namespace bimanual {

/// H before the first delayed estimate of eq. (19) exists (the first `delay_steps` steps).
enum class InitialEstimate {
  /// H = 0: tau is the nominal torque of eq. (17), which misses the object's weight (the paper).
  Zero,
  /// The rough model's static-hold term of eq. (18) at the current configuration (v = 0, a = 0):
  /// H_0 = (P S^T)^# P J_b^T G_ob^-T h_bar_o(q, v = 0) = (P S^T)^# P J_ob^T [-m_bar g; 0],
  /// the torque that the rough object (its mass and assumed CoM) needs against gravity.
  StaticHold,
};

/// The longest delay L the model-free controller accepts, in control periods: 10 s at 1 kHz. The
/// estimate of eq. (19) assumes H changes little over L; a longer delay is not a model-free
/// controller but a mistake, and its ring buffer (L vectors of nu doubles) would grow unbounded.
inline constexpr int kMaxDelaySteps = 10000;

struct ModelFreeSettings {
  ControllerSettings controller;  ///< W_tau, gains, rank tolerance (the cost is the torque cost)
  int delay_steps = 1;            ///< L / control period, in [1, kMaxDelaySteps]
  InitialEstimate initial_estimate = InitialEstimate::Zero;  ///< H until estimateReady()
};

/// A rough object for the model-free controller: CoM at the midpoint of the two grasp points at
/// configuration q, object frame with orientation `rotation` (world) there, mass `mass` and a
/// diagonal inertia `inertia_diagonal` (object frame).
ObjectModel roughObjectMidway(const SystemModel& system, const Eigen::VectorXd& q, double mass,
                              const Eigen::Vector3d& inertia_diagonal,
                              const Eigen::Matrix3d& rotation = Eigen::Matrix3d::Identity());

class ModelFreeController {
 public:
  /// `rough_system` carries the rough object (see roughObjectMidway).
  ModelFreeController(const SystemModel& rough_system, const ModelFreeSettings& settings = {});

  /// One control step, eq. (20). `a_measured` is the joint acceleration measured over the
  /// previous control period (ignored at the first step). Returns tau. Allocates nothing on
  /// success. Throws the exception of the failing check (tryStep, throwIfFailed).
  const Eigen::VectorXd& step(const Eigen::Ref<const Eigen::VectorXd>& q,
                              const Eigen::Ref<const Eigen::VectorXd>& v,
                              const ObjectReference& reference,
                              const Eigen::Ref<const Eigen::VectorXd>& a_measured);
  /// The same without exceptions, with the checks of Controller::tryStep (a_measured first,
  /// then q, v, reference; ranks of J_g, [J_g; J_ob] and, on the paper's route, J = [J_a; J_b]
  /// (the structured route's eq. (14) uses the QR of K^T, and K = T J has J's rank); closure of a_des;
  /// finite tau and lambda). Returns lastReport().status and allocates nothing, also on
  /// failure. On failure tau and lambdaPredicted() are NaN, and the step's estimate is not kept
  /// (no torque of it was applied): the next step records no H from its a_measured. An input
  /// failure leaves the ring of estimates untouched.
  Status tryStep(const Eigen::Ref<const Eigen::VectorXd>& q,
                 const Eigen::Ref<const Eigen::VectorXd>& v, const ObjectReference& reference,
                 const Eigen::Ref<const Eigen::VectorXd>& a_measured);
  /// What the last step found; status Ok after success.
  const StepReport& lastReport() const { return report_; }
  /// Forgets the delayed estimates (H = 0 again).
  void reset();

  const Eigen::VectorXd& tau() const { return tau_; }
  /// (2k) predicted contact force [lambda_a; lambda_b], eq. (14).
  const Eigen::VectorXd& lambdaPredicted() const { return lambda_hat_; }
  /// (nu) the estimate H(t - L) used in the last step, eq. (19) (before estimateReady(), the
  /// initial estimate).
  const Eigen::VectorXd& estimate() const { return H_used_; }
  /// True once H comes from measurements (after delay_steps steps).
  bool estimateReady() const { return ready_; }
  const Eigen::VectorXd& aDes() const { return base_.ws_.task.a_des; }
  /// The route of the steps (see Controller::activeRoute).
  Route activeRoute() const { return base_.activeRoute(); }
  const Controller& base() const { return base_; }
  int delaySteps() const { return delay_; }
  InitialEstimate initialEstimate() const { return initial_estimate_; }

 private:
  Status fail();     ///< NaN-poisons tau and lambda_hat, drops the step's estimate
  bool paperTorque();       ///< eqs. (17), (20), (14) by the projector; fills report_ on failure
  bool structuredTorque();  ///< the same on the structured route
  /// H = tau(t - L) - tau_nom(a_measured)(t - L), eq. (19), from the kept terms of the previous
  /// step (structured route).
  void structuredEstimate(const Eigen::Ref<const Eigen::VectorXd>& a_measured,
                          Eigen::Ref<Eigen::VectorXd> H);
  Controller base_;  ///< terms, projector and eq. (21) with the rough object
  StepReport report_;
  int delay_;
  InitialEstimate initial_estimate_;
  InverseDynamics id_;
  HandJacobianQR hand_qr_;
  Eigen::MatrixXd PM_;      ///< (nv - k, nv) P (M + J_ob^T M_bar_o J_ob)
  Eigen::VectorXd Ph_;      ///< (nv - k) P h
  Eigen::MatrixXd K_prev_;  ///< (nu, nv) A^# P M_bar_hat at the previous step
  Eigen::VectorXd c_prev_;  ///< (nu) tau - A^# P h at the previous step
  bool have_prev_ = false;
  std::vector<Eigen::VectorXd> ring_;  ///< the last delay_steps estimates H
  int ring_head_ = 0, ring_count_ = 0;
  bool ready_ = false;
  Eigen::VectorXd H_used_, tau_, tau_nom_, Ah_, lambda_hat_, scratch_nv_, zero_nu_;
  Eigen::MatrixXd Mbar_hat_;  ///< (nv, nv) M + J_ob^T M_bar_o J_ob
  Eigen::MatrixXd MoJob_;     ///< (k, nv)
  Eigen::VectorXd h_o_gravity_;  ///< (k) [-m_bar g; 0], the rough object's static bias
  Eigen::VectorXd hold_nv_;      ///< (nv) J_ob^T h_o_gravity_
  Eigen::VectorXd hold_p_;       ///< (nv - k) P J_ob^T h_o_gravity_
  // Structured route: the previous step's terms for eq. (19), and scratch.
  Eigen::MatrixXd M_prev_;       ///< (nv, nv) M(t - 1)
  Eigen::VectorXd h_prev_;       ///< (nv) h(t - 1)
  Eigen::MatrixXd J_ob_prev_;    ///< (k, nv) J_ob(t - 1)
  Eigen::MatrixXd M_o_prev_;     ///< (k, k) M_bar_o(t - 1), world-aligned
  Eigen::MatrixXd J_g_prev_;     ///< (k, nv) J_g(t - 1)
  Eigen::MatrixXd factor_prev_;  ///< (nv, k) QR of W'^(1/2) J_g^T at t - 1 (structured_route.hpp)
  Eigen::VectorXd factor_hcoeffs_prev_;  ///< (k)
  Eigen::VectorXd tau_prev_;     ///< (nu) tau(t - 1)
  Eigen::VectorXd x_, u_, c_, lambda_k_, kv_, kv2_;  ///< scratch (nv, nv, nv, k, k, k)
};

}  // namespace bimanual
