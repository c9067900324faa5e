#include "bimanual/time_delay_estimation.hpp"

#include "bimanual/errors.hpp"

#include <limits>

namespace bimanual {

ObjectModel roughObjectMidway(const SystemModel& system, const Eigen::VectorXd& q, double mass,
                              const Eigen::Vector3d& inertia_diagonal,
                              const Eigen::Matrix3d& rotation) {
  const auto [T_a, T_b] = system.handPoses(q);
  Eigen::Matrix4d T_o = Eigen::Matrix4d::Identity();
  T_o.topLeftCorner<3, 3>() = rotation;
  T_o.topRightCorner<3, 1>() = 0.5 * (T_a.topRightCorner<3, 1>() + T_b.topRightCorner<3, 1>());
  return ObjectModel::fromPoses(mass, inertia_diagonal.asDiagonal(), T_o, T_a, T_b);
}

namespace {
ControllerSettings torqueCost(ControllerSettings s) {
  s.cost = CostKind::Torque;
  s.b_tau.resize(0);
  return s;
}
}  // namespace

ModelFreeController::ModelFreeController(const SystemModel& rough_system,
                                         const ModelFreeSettings& settings)
    : base_(rough_system, torqueCost(settings.controller)),
      delay_(settings.delay_steps),
      initial_estimate_(settings.initial_estimate),
      id_(rough_system.nv(), rough_system.k(), rough_system.nu()),
      hand_qr_(rough_system.nv(), rough_system.k()) {
  if (delay_ < 1 || delay_ > kMaxDelaySteps)
    throw InvalidArgument("delay_steps: expected an integer in [1, " +
                          std::to_string(kMaxDelaySteps) + "] (L in control periods), got " +
                          std::to_string(delay_));
  if (initial_estimate_ != InitialEstimate::Zero &&
      initial_estimate_ != InitialEstimate::StaticHold)
    throw InvalidArgument("initial_estimate: expected Zero or StaticHold, got the value " +
                          std::to_string(static_cast<int>(initial_estimate_)));
  const int nv = rough_system.nv(), k = rough_system.k(), nu = rough_system.nu();
  const double nan = std::numeric_limits<double>::quiet_NaN();
  id_.W_llt.compute(base_.settings().W_tau);
  PM_.setConstant(nv - k, nv, nan);
  Ph_.setConstant(nv - k, nan);
  K_prev_.setConstant(nu, nv, nan);
  c_prev_.setConstant(nu, nan);
  ring_.assign(delay_, Eigen::VectorXd::Zero(nu));
  H_used_.setZero(nu);
  tau_.setConstant(nu, nan);
  tau_nom_.setConstant(nu, nan);
  Ah_.setConstant(nu, nan);
  lambda_hat_.setConstant(2 * k, nan);
  scratch_nv_.setConstant(nv, nan);
  zero_nu_.setZero(nu);
  Mbar_hat_.setConstant(nv, nv, nan);
  MoJob_.setConstant(k, nv, nan);
  h_o_gravity_.setConstant(k, nan);
  hold_nv_.setConstant(nv, nan);
  hold_p_.setConstant(nv - k, nan);
  M_prev_.setConstant(nv, nv, nan);
  h_prev_.setConstant(nv, nan);
  J_ob_prev_.setConstant(k, nv, nan);
  M_o_prev_.setConstant(k, k, nan);
  J_g_prev_.setConstant(k, nv, nan);
  factor_prev_.setConstant(nv, k, nan);
  factor_hcoeffs_prev_.setConstant(k, nan);
  tau_prev_.setConstant(nu, nan);
  x_.setConstant(nv, nan);
  u_.setConstant(nv, nan);
  c_.setConstant(nv, nan);
  lambda_k_.setConstant(k, nan);
  kv_.setConstant(k, nan);
  kv2_.setConstant(k, nan);
}

void ModelFreeController::reset() {
  have_prev_ = false;
  ring_head_ = ring_count_ = 0;
  ready_ = false;
  H_used_.setZero();
}

Status ModelFreeController::fail() {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  tau_.setConstant(nan);
  lambda_hat_.setConstant(nan);
  have_prev_ = false;
  return report_.status;
}

Status ModelFreeController::tryStep(const Eigen::Ref<const Eigen::VectorXd>& q,
                                    const Eigen::Ref<const Eigen::VectorXd>& v,
                                    const ObjectReference& reference,
                                    const Eigen::Ref<const Eigen::VectorXd>& a_measured) {
  const SystemModel& s = base_.system();
  report_ = StepReport{};
  // Validation before any computation; a bad input leaves the estimates untouched.
  if (!detail::tryCheckVector(a_measured, s.nv(), "a_measured", "model.nv", report_) ||
      !base_.checkState(q, v, report_) || !base_.tryCheckReference(reference, report_)) {
    const double nan = std::numeric_limits<double>::quiet_NaN();
    tau_.setConstant(nan);
    lambda_hat_.setConstant(nan);
    return report_.status;
  }

  // Eq. (19): the estimate of the previous step, now that its acceleration is measured.
  const bool structured = base_.structured();
  if (have_prev_) {
    Eigen::VectorXd& H = ring_[ring_head_];
    if (structured) {
      structuredEstimate(a_measured, H);
    } else {
      H = c_prev_;
      H.noalias() -= K_prev_ * a_measured;
    }
    ring_head_ = (ring_head_ + 1) % delay_;
    ring_count_ = std::min(ring_count_ + 1, delay_);
  }
  ready_ = ring_count_ == delay_;
  // With a full ring, the slot at ring_head_ holds the oldest estimate, H(t - L).
  if (ready_) H_used_ = ring_[ring_head_];
  else H_used_.setZero();  // InitialEstimate::StaticHold: set below, once the factors are known

  base_.report_ = StepReport{};
  base_.robotTerms(q, v);
  if (!base_.termsFromRobotTerms(report_) || !base_.desiredAcceleration(reference, report_) ||
      !base_.checkClosure(base_.ws_.task.a_des, report_))
    return fail();
  if (!(structured ? structuredTorque() : paperTorque())) return fail();
  const bool tau_ok = tau_.allFinite();
  if (!tau_ok || !lambda_hat_.allFinite()) {
    report_.status = Status::NonFinite;
    report_.check = Check::NonFiniteResult;
    report_.what = tau_ok ? "lambda" : "tau";
    return fail();
  }
  return Status::Ok;
}

void ModelFreeController::structuredEstimate(const Eigen::Ref<const Eigen::VectorXd>& a_measured,
                                             Eigen::Ref<Eigen::VectorXd> H) {
  // tau_nom(a)(t - L) = T_(t-L)(M_bar_hat(t - L) a + h(t - L)), with
  // M_bar_hat a = M a + J_ob^T M_bar_o J_ob a (eq. 17) and T the structured torque-cost solve.
  kv_.noalias() = J_ob_prev_ * a_measured;
  kv2_.noalias() = M_o_prev_ * kv_;
  x_ = h_prev_;
  x_.noalias() += M_prev_ * a_measured;
  x_.noalias() += J_ob_prev_.transpose() * kv2_;
  torqueCostOnFamily(base_.structured_setup_, factor_prev_, factor_hcoeffs_prev_, J_g_prev_, x_,
                     false, c_, lambda_k_, u_, tau_nom_);
  H = tau_prev_ - tau_nom_;
}

bool ModelFreeController::structuredTorque() {
  const SystemModel& s = base_.system();
  const Workspace& ws = base_.ws_;
  const StructuredSetup& setup = base_.structured_setup_;
  StructuredRoute& sr = base_.ws_.structured;
  const GraspJacobian& gj = ws.grasp_jacobian;
  const Eigen::VectorXd& a_des = ws.task.a_des;
  const int k = s.k();
  if (!factorWeightedGraspJacobian(setup, gj.J_g, base_.settings().rank_tolerance, sr)) {
    report_.status = Status::Singular;
    report_.check = Check::GraspJacobianRank;
    report_.what = "W^(1/2) J_g^T (eq. 17)";
    report_.expected = k;
    report_.received = sr.B_rank;
    report_.value = sr.B_min_abs_diag_R;
    report_.bound = base_.settings().rank_tolerance;
    return false;
  }
  const bool identity = setup.weight_kind == WeightKind::Identity;
  const Eigen::Ref<const Eigen::MatrixXd> factor =
      identity ? Eigen::Ref<const Eigen::MatrixXd>(sr.KT.leftCols(k))
               : Eigen::Ref<const Eigen::MatrixXd>(sr.B);
  const Eigen::Ref<const Eigen::VectorXd> hcoeffs =
      identity ? Eigen::Ref<const Eigen::VectorXd>(sr.KT_hcoeffs.head(k))
               : Eigen::Ref<const Eigen::VectorXd>(sr.B_hcoeffs);
  // tau_nom(a_des) = T(M_bar_hat a_des + h), eq. (17) without the unknown terms.
  sr.Ma.noalias() = ws.robot.M * a_des;
  kv_.noalias() = gj.J_ob * a_des;
  kv2_.noalias() = ws.dynamics.M_o * kv_;
  x_ = sr.Ma + ws.robot.h;
  x_.noalias() += gj.J_ob.transpose() * kv2_;
  torqueCostOnFamily(setup, factor, hcoeffs, gj.J_g, x_, false, c_, lambda_k_, u_, tau_nom_);
  if (!ready_ && initial_estimate_ == InitialEstimate::StaticHold) {
    // H_0 = T(J_ob^T h_bar_o(q, v = 0)), as on the paper's route.
    objectGravityBias(s, s.object(), h_o_gravity_);
    hold_nv_.noalias() = gj.J_ob.transpose() * h_o_gravity_;
    torqueCostOnFamily(setup, factor, hcoeffs, gj.J_g, hold_nv_, false, c_, lambda_k_, u_,
                       H_used_);
  }
  tau_ = tau_nom_ + H_used_;  // eq. (20)

  // Keep what eq. (19) needs at the next step (read there before this record is overwritten).
  M_prev_ = ws.robot.M;
  h_prev_ = ws.robot.h;
  J_ob_prev_ = gj.J_ob;
  M_o_prev_ = ws.dynamics.M_o;
  J_g_prev_ = gj.J_g;
  factor_prev_ = factor;
  factor_hcoeffs_prev_ = hcoeffs;
  tau_prev_ = tau_;
  have_prev_ = true;

  // Eq. (14) through the QR of K^T: lambda = argmin |J^T lambda - (M a_des + h - S^T tau)|.
  scratch_nv_ = sr.Ma + ws.robot.h;
  if (setup.S_identity)
    scratch_nv_ -= tau_;
  else
    scratch_nv_.noalias() -= s.actuation().transpose() * tau_;
  contactForceFromTaskQr(sr, gj.G_ab, ws.grasp.G_ob_inv, scratch_nv_, lambda_hat_);
  return true;
}

bool ModelFreeController::paperTorque() {
  const SystemModel& s = base_.system();
  const Workspace& ws = base_.ws_;
  const Eigen::MatrixXd& P = ws.projector.P;
  const Eigen::MatrixXd& S = s.actuation();
  const Eigen::VectorXd& a_des = ws.task.a_des;
  const double tol = base_.settings().rank_tolerance;

  // M + J_b^T M_bar_1 J_b = M + J_ob^T M_bar_o J_ob with the rough object (the workspace's M_hat).
  if (!tryFactorizeWeightedInverse(P, S, tol, id_)) {
    report_.status = Status::Singular;
    report_.check = Check::ActuationRank;
    report_.what = "P S^T (eq. 17)";
    report_.expected = static_cast<int>(id_.A.rows());
    report_.received = id_.rank;
    report_.value = id_.min_pivot;
    report_.bound = tol;
    return false;
  }
  PM_.noalias() = P * ws.dynamics.M_hat;
  Ph_.noalias() = P * ws.robot.h;
  // tau_nom(a_des) = A^# (P M_bar_hat a_des + P h), eq. (17) without the unknown terms.
  id_.d = Ph_;
  id_.d.noalias() += PM_ * a_des;
  applyWeightedInverse(id_, id_.d, tau_nom_);
  if (!ready_ && initial_estimate_ == InitialEstimate::StaticHold) {
    // H_0 = A^# P J_ob^T h_bar_o(q, v = 0): what remains of the object's terms of eq. (18) at
    // v = 0, a = 0 (no Jdot v, no gyroscopic term), i.e. A^# P (h_bar_hat - h) at rest.
    objectGravityBias(s, s.object(), h_o_gravity_);
    hold_nv_.noalias() = ws.grasp_jacobian.J_ob.transpose() * h_o_gravity_;
    hold_p_.noalias() = P * hold_nv_;
    applyWeightedInverse(id_, hold_p_, H_used_);
  }
  tau_ = tau_nom_ + H_used_;  // eq. (20)

  // Keep what eq. (19) needs at the next step: A^# P M_bar_hat and tau - A^# P h.
  solveGramInPlace(id_, PM_);
  K_prev_.noalias() = id_.Winv_At * PM_;
  applyWeightedInverse(id_, Ph_, Ah_);
  c_prev_ = tau_ - Ah_;
  have_prev_ = true;

  // Eq. (14): the force prediction from the arms' own dynamics.
  if (!tryComputeHandJacobianQR(ws.robot.J, tol, hand_qr_)) {
    report_.status = Status::Singular;
    report_.check = Check::HandJacobianRank;
    report_.what = "J = [J_a; J_b] (eq. 14)";
    report_.expected = 2 * s.k();
    report_.received = hand_qr_.rank;
    report_.value = hand_qr_.min_abs_diag_R;
    report_.bound = tol;
    return false;
  }
  computeContactForceFromArms(hand_qr_, ws.robot.M, ws.robot.h, S, a_des, tau_, scratch_nv_,
                              lambda_hat_);
  return true;
}

const Eigen::VectorXd& ModelFreeController::step(const Eigen::Ref<const Eigen::VectorXd>& q,
                                                 const Eigen::Ref<const Eigen::VectorXd>& v,
                                                 const ObjectReference& reference,
                                                 const Eigen::Ref<const Eigen::VectorXd>& a_measured) {
  if (!succeeded(tryStep(q, v, reference, a_measured))) throwIfFailed(report_);
  return tau_;
}

}  // namespace bimanual
