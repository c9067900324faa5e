#include "bimanual/controller.hpp"

#include "bimanual/errors.hpp"

#include <Eigen/LU>

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <utility>

namespace bimanual {

Workspace::Workspace(const SystemModel& s)
    : robot(s),
      grasp(s),
      grasp_jacobian(s),
      dynamics(s),
      projector(s.nv(), s.k()),
      task(s.nv(), s.k()),
      hand_qr(s.nv(), s.k()),
      contact_cost(s.nv(), s.k(), s.nu()),
      inverse_dynamics(s.nv(), s.k(), s.nu()),
      contact(s.nv(), s.k()),
      split(s.k()),
      tau0(Eigen::VectorXd::Zero(s.nu())),
      structured(s.nv(), s.k()) {}

namespace {
ControllerSettings completeSettings(const SystemModel& s, ControllerSettings c) {
  const int k = s.k(), nu = s.nu();
  if (s.hasContactList())
    throw InvalidArgument("system: the two-grasp Controller takes exactly the grasps frame_a, "
                          "frame_b and no world contact; got " + std::to_string(s.graspCount()) +
                          " grasps and " + std::to_string(s.worldContacts().size()) +
                          " world contacts (use WholeBodyController)");
  if (c.W_tau.size() == 0) c.W_tau = Eigen::MatrixXd::Identity(nu, nu);
  if (c.b_tau.size() == 0) c.b_tau = Eigen::VectorXd::Zero(nu);
  if (c.W_lambda.size() == 0) c.W_lambda = Eigen::MatrixXd::Identity(2 * k, 2 * k);
  if (c.gains.Kp.size() == 0) c.gains.Kp = 100.0 * Eigen::MatrixXd::Identity(k, k);
  if (c.gains.Kd.size() == 0) c.gains.Kd = 20.0 * Eigen::MatrixXd::Identity(k, k);
  if (c.gains.q_posture.size() == 0) c.gains.q_posture = s.neutralConfiguration();
  detail::checkWeight(c.W_tau, nu, "W_tau");
  detail::checkVector(c.b_tau, nu, "b_tau", "number of actuators");
  detail::checkWeight(c.W_lambda, 2 * k, "W_lambda");
  detail::checkWeight(c.gains.Kp, k, "kp");
  detail::checkWeight(c.gains.Kd, k, "kd");
  detail::checkVector(c.gains.q_posture, s.nq(), "q_posture", "model.nq");
  for (const auto& [gain, name] : {std::pair{c.gains.posture_kp, "posture_kp"},
                                    std::pair{c.gains.posture_kd, "posture_kd"}}) {
    if (!(std::isfinite(gain) && gain >= 0))
      throw InvalidArgument(std::string(name) + ": expected a finite number >= 0, got " +
                            detail::fmt(gain));
    if (gain > kInputBound)
      throw InvalidArgument(std::string(name) + ": expected a number <= " +
                            detail::fmt(kInputBound) +
                            " (larger values overflow the dynamics), got " + detail::fmt(gain));
  }
  if (!(std::isfinite(c.rank_tolerance) && c.rank_tolerance > 0 && c.rank_tolerance < 1))
    throw InvalidArgument("rank_tolerance: expected a number in (0, 1), got " +
                          detail::fmt(c.rank_tolerance));
  if (!(std::isfinite(c.closure_tolerance) && c.closure_tolerance > 0 &&
        c.closure_tolerance < 1))
    throw InvalidArgument("closure_tolerance: expected a number in (0, 1), got " +
                          detail::fmt(c.closure_tolerance));
  if (c.squeeze_des.size() > k)
    throw InvalidArgument("squeeze_des: expected at most k = " + std::to_string(k) +
                          " internal-force coordinates (squeeze first), got " +
                          std::to_string(c.squeeze_des.size()));
  if (c.squeeze_des.size() > 0)
    detail::checkVector(c.squeeze_des, c.squeeze_des.size(), "squeeze_des",
                        "internal-force coordinates");
  validateLimitSettings(c.limits, nu, s.taskSpace());
  if (s.nv() < 2 * k)
    throw InvalidArgument("robot: eq. (21) needs nv >= 2k = " + std::to_string(2 * k) +
                          " degrees of freedom, got nv = " + std::to_string(s.nv()));
  if (nu < s.nv() - k)
    throw InvalidArgument("S: expected at least nv - k = " + std::to_string(s.nv() - k) +
                          " actuators, got " + std::to_string(nu));
  return c;
}
}  // namespace

Controller::Controller(const SystemModel& system, const ControllerSettings& settings)
    : system_(std::make_shared<SystemModel>(system)),
      settings_(completeSettings(*system_, settings)),
      ws_(*system_),
      q_(system_->neutralConfiguration()),
      v_(Eigen::VectorXd::Zero(system_->nv())),
      a_des_(Eigen::VectorXd::Constant(system_->nv(), std::numeric_limits<double>::quiet_NaN())),
      closure_(Eigen::VectorXd::Zero(system_->k())),
      family_(system_->k(), system_->nu()) {
  ws_.inverse_dynamics.W_llt.compute(settings_.W_tau);
  ws_.tau0 = -settings_.b_tau;
  // The structured route needs S square and invertible (tested once, here); otherwise the paper's.
  if (settings_.route == Route::Structured &&
      makeStructuredSetup(system_->actuation(), settings_.W_tau, ws_.tau0, settings_.W_lambda,
                          system_->k(), settings_.rank_tolerance, structured_setup_))
    active_route_ = Route::Structured;
  // The internal-force family needs tau = S^-T u (S square and invertible).
  const Eigen::MatrixXd& S = system_->actuation();
  if (S.rows() == S.cols()) {
    if (S.isIdentity(0.0)) {
      family_capable_ = true;
    } else {
      Eigen::FullPivLU<Eigen::MatrixXd> lu(S);
      lu.setThreshold(settings_.rank_tolerance);
      if (lu.isInvertible()) {
        family_capable_ = true;
        S_inv_T_ = lu.inverse().transpose();
      }
    }
  }
  try {
    if_frame_ = bimanual::internalForceFrame(system_->taskSpace(), system_->object());
    if_frame_ok_ = true;
  } catch (const InvalidArgument&) {
    if (settings_.squeeze_des.size() > 0 || settings_.limits.any()) throw;
  }
  uses_family_ = settings_.squeeze_des.size() > 0;
  const bool limits = settings_.limits.any();
  if ((uses_family_ || limits) && !family_capable_)
    throw InvalidArgument(std::string(uses_family_ ? "squeeze_des" : "limits") +
                          ": the internal-force family needs a square invertible actuation S, "
                          "got S of size " + std::to_string(S.rows()) + " x " +
                          std::to_string(S.cols()));
  if (limits) {
    if (!if_frame_ok_) bimanual::internalForceFrame(system_->taskSpace(), system_->object());
    makeLimits();
  }
}

void Controller::setObject(const ObjectModel& object) {
  object.validate();
  // The internal-force axes of the new grasp placements, before anything changes.
  InternalForceFrame frame;
  bool frame_ok = false;
  try {
    frame = bimanual::internalForceFrame(system_->taskSpace(), object);
    frame_ok = true;
  } catch (const InvalidArgument&) {
    if (settings_.squeeze_des.size() > 0 || settings_.limits.any()) throw;
  }
  system_->setObject(object);  // fixed-size copy
  if_frame_ = frame;
  if_frame_ok_ = frame_ok;
  // Everything formed with the old object: the grasp map and the terms after the robot's (which
  // do not depend on it), the inspection terms, the family of the last step.
  terms_ready_ = grasp_ready_ = inspection_ready_ = false;
  step_ok_ = family_ready_ = false;
}

bool Controller::checkState(const Eigen::Ref<const Eigen::VectorXd>& q,
                            const Eigen::Ref<const Eigen::VectorXd>& v, StepReport& r) const {
  const SystemModel& s = *system_;
  return detail::tryCheckVector(q, s.nq(), "q", "model.nq", r) &&
         detail::tryCheckVector(v, s.nv(), "v", "model.nv", r);
}

bool Controller::tryCheckReference(const ObjectReference& ref, StepReport& r) const {
  const int k = system_->k();
  return detail::tryCheckVector(ref.position, 3, "reference.position", "3-D position", r) &&
         detail::tryCheckRotation(ref.rotation, "reference.rotation", r) &&
         detail::tryCheckVector(ref.velocity, k, "reference.velocity", "task dimension k", r) &&
         detail::tryCheckVector(ref.acceleration, k, "reference.acceleration",
                                "task dimension k", r);
}

bool Controller::tryCheckInputs(const Eigen::Ref<const Eigen::VectorXd>& q,
                                const Eigen::Ref<const Eigen::VectorXd>& v,
                                const ObjectReference& reference, StepReport& r) const {
  return checkState(q, v, r) && tryCheckReference(reference, r);
}

bool Controller::tryCheckClosure(StepReport& r) { return checkClosure(ws_.task.a_des, r); }

void Controller::checkReference(const ObjectReference& reference) const {
  StepReport r;
  if (!tryCheckReference(reference, r)) throwIfFailed(r);
}

void Controller::robotTerms(const Eigen::Ref<const Eigen::VectorXd>& q,
                            const Eigen::Ref<const Eigen::VectorXd>& v) {
  robot_terms_ready_ = terms_ready_ = grasp_ready_ = inspection_ready_ = false;
  step_ok_ = family_ready_ = false;  // the family is of the last step's terms, now replaced
  q_ = q;
  v_ = v;
  bimanual::computeRobotTerms(*system_, ws_.robot, q, v);
  robot_terms_ready_ = true;
}

void Controller::computeRobotTerms(const Eigen::Ref<const Eigen::VectorXd>& q,
                                   const Eigen::Ref<const Eigen::VectorXd>& v) {
  report_ = StepReport{};
  if (!checkState(q, v, report_)) throwIfFailed(report_);
  robotTerms(q, v);
}

bool Controller::termsFromRobotTerms(StepReport& r) {
  const SystemModel& s = *system_;
  terms_ready_ = inspection_ready_ = false;
  computeGraspMap(s, ws_.robot, ws_.grasp);
  computeGraspJacobian(s, ws_.robot, ws_.grasp, ws_.grasp_jacobian);
  grasp_ready_ = true;
  int rank = 0;
  double pivot = 0;
  bool ok = false;
  if (structured()) {
    // M_o, h_o of eq. (2) only: M_hat and h_hat are never formed (structured_route.hpp). The QR
    // of K^T = [J_g; J_ob]^T holds J_g's (eq. 11) in its first k columns.
    objectDynamics(s, s.object(), ws_.grasp.R_o, ws_.grasp.v_o, ws_.dynamics.M_o,
                   ws_.dynamics.h_o);
    StructuredRoute& sr = ws_.structured;
    ok = factorTaskMatrix(ws_.grasp_jacobian.J_g, ws_.grasp_jacobian.J_ob,
                          settings_.rank_tolerance, sr);
    rank = sr.Jg_rank;
    pivot = sr.Jg_min_abs_diag_R;
  } else {
    computeCombinedDynamics(s, ws_.robot, ws_.grasp, ws_.grasp_jacobian, ws_.dynamics);
    Projector& p = ws_.projector;
    ok = tryComputeProjector(ws_.grasp_jacobian.J_g, settings_.rank_tolerance, p);
    rank = p.rank;
    pivot = p.min_abs_diag_R;
  }
  r.pivot = pivot;
  if (!ok) {
    r.status = Status::Singular;
    r.check = Check::GraspJacobianRank;
    r.what = "J_g (eq. 7)";
    r.expected = s.k();
    r.received = rank;
    r.value = pivot;
    r.bound = settings_.rank_tolerance;
    return false;
  }
  terms_ready_ = true;
  return true;
}

void Controller::computeTermsFromRobotTerms() {
  report_ = StepReport{};
  if (!termsFromRobotTerms(report_)) throwIfFailed(report_);
}

void Controller::computeTerms(const Eigen::Ref<const Eigen::VectorXd>& q,
                              const Eigen::Ref<const Eigen::VectorXd>& v) {
  computeRobotTerms(q, v);
  computeTermsFromRobotTerms();
}

bool Controller::desiredAcceleration(const ObjectReference& reference, StepReport& r) {
  ObjectTask& task = ws_.task;
  bool ok = false;
  double jg_pivot = 0;
  if (structured()) {
    const StructuredRoute& sr = ws_.structured;
    ok = tryComputeObjectTaskFactored(*system_, ws_.grasp_jacobian, ws_.grasp, reference,
                                      settings_.gains, q_, v_, sr.KT, sr.KT_hcoeffs, sr.K_rank,
                                      sr.K_min_abs_diag_R, sr.K_max_abs_diag_R, task);
    jg_pivot = sr.Jg_min_abs_diag_R;
  } else {
    ok = tryComputeObjectTask(*system_, ws_.grasp, ws_.grasp_jacobian, reference,
                              settings_.gains, q_, v_, settings_.rank_tolerance, task);
    jg_pivot = ws_.projector.min_abs_diag_R;
  }
  r.pivot = std::min(jg_pivot, task.min_abs_diag_R);
  if (!ok) {
    r.status = Status::Singular;
    r.check = Check::TaskRank;
    r.what = "K = [J_g; J_ob] (eq. 21)";
    r.expected = 2 * system_->k();
    r.received = task.rank;
    r.value = task.min_abs_diag_R;
    r.bound = settings_.rank_tolerance;
    return false;
  }
  return true;
}

const Eigen::VectorXd& Controller::computeDesiredAcceleration(const ObjectReference& reference) {
  if (!terms_ready_)
    throw CallOrderError(
        "desired acceleration: call computeTerms(q, v) (Python: compute_terms) first");
  report_ = StepReport{};
  if (!tryCheckReference(reference, report_) || !desiredAcceleration(reference, report_))
    throwIfFailed(report_);
  return ws_.task.a_des;
}

bool Controller::torque(StepReport& r) {
  inspection_ready_ = false;
  family_ready_ = false;
  if (!(structured() ? structuredTorque(r) : paperTorque(r))) return false;
  if (uses_family_ && !internalForceStage(r)) return false;
  if (lim_ && !limitStage(r)) return false;
  computeForceDecomposition(ws_.grasp.G_o, ws_.contact.lambda, ws_.split);
  const bool tau_ok = ws_.inverse_dynamics.tau.allFinite();
  if (!tau_ok || !ws_.contact.lambda.allFinite()) {
    r.status = Status::NonFinite;
    r.check = Check::NonFiniteResult;
    r.what = tau_ok ? "lambda" : "tau";
    if (r.pivot == 0)
      r.pivot = structured() ? ws_.structured.Jg_min_abs_diag_R : ws_.projector.min_abs_diag_R;
    return false;
  }
  return true;
}

bool Controller::structuredTorque(StepReport& r) {
  const SystemModel& s = *system_;
  const RobotTerms& rt = ws_.robot;
  const GraspMap& g = ws_.grasp;
  const GraspJacobian& gj = ws_.grasp_jacobian;
  const CombinedDynamics& cd = ws_.dynamics;
  const StructuredSetup& setup = structured_setup_;
  StructuredRoute& sr = ws_.structured;
  ContactForce& cf = ws_.contact;
  const double tol = settings_.rank_tolerance;
  // b = M_hat a + h_hat = M a + h + J_ob^T w_o, w_o = M_o (J_ob a + Jdot_ob v) + h_o (eq. 8).
  sr.Ma.noalias() = rt.M * a_des_;
  cf.vdot_o = gj.Jdot_ob_v;
  cf.vdot_o.noalias() += gj.J_ob * a_des_;
  sr.w_o = cd.h_o;
  sr.w_o.noalias() += cd.M_o * cf.vdot_o;
  sr.b = sr.Ma + rt.h;
  sr.b.noalias() += gj.J_ob.transpose() * sr.w_o;
  Eigen::VectorXd& tau = ws_.inverse_dynamics.tau;
  if (settings_.cost == CostKind::ContactForce) {
    // Eq. (14) on the family: lambda = E lambda_a + f, a k-dimensional least squares.
    if (!contactForceCostOnFamily(setup, gj.G_ab, g.G_ob_inv, sr.w_o, tol, sr, cf.lambda_a)) {
      r.status = Status::Singular;
      r.check = Check::NotConvex;
      r.what = "W_lambda^(1/2) [I; -G_ab^T] (eq. 14)";
      r.expected = s.k();
      r.received = sr.E_rank;
      r.value = sr.E_min_abs_diag_R;
      r.bound = tol;
      return false;
    }
    sr.u = sr.b;
    sr.u.noalias() -= gj.J_g.transpose() * cf.lambda_a;
    applyInverseActuation(setup, sr.u, tau);
  } else {
    // Eq. (13) on the family: lambda_a by the QR of W'^(1/2) J_g^T.
    if (!factorWeightedGraspJacobian(setup, gj.J_g, tol, sr)) {
      r.status = Status::Singular;
      r.check = Check::GraspJacobianRank;
      r.what = "W^(1/2) J_g^T (eq. 13)";
      r.expected = s.k();
      r.received = sr.B_rank;
      r.value = sr.B_min_abs_diag_R;
      r.bound = tol;
      return false;
    }
    const int k = s.k();
    if (setup.weight_kind == WeightKind::Identity)
      torqueCostOnFamily(setup, sr.KT.leftCols(k), sr.KT_hcoeffs.head(k), gj.J_g, sr.b, true,
                         sr.c, cf.lambda_a, sr.u, tau);
    else
      torqueCostOnFamily(setup, sr.B, sr.B_hcoeffs, gj.J_g, sr.b, true, sr.c, cf.lambda_a, sr.u,
                         tau);
  }
  // Eq. (2): lambda_b = -G_ob^-T (G_oa^T lambda_a + M_o vdot_o + h_o).
  cf.w = sr.w_o;
  cf.w.noalias() += g.G_oa.transpose() * cf.lambda_a;
  cf.lambda_b.noalias() = -g.G_ob_inv.transpose() * cf.w;
  cf.lambda.head(s.k()) = cf.lambda_a;
  cf.lambda.tail(s.k()) = cf.lambda_b;
  return true;
}

bool Controller::paperTorque(StepReport& r) {
  const SystemModel& s = *system_;
  const Eigen::MatrixXd& S = s.actuation();
  InverseDynamics& id = ws_.inverse_dynamics;
  const Eigen::VectorXd* tau0 = &ws_.tau0;
  if (settings_.cost == CostKind::ContactForce) {
    // Eq. (15): the contact-force cost as a torque cost with a state-dependent weight.
    // W_c = C^T W_lambda C, C = R^-1 Q^T, has the squared condition number of J: J's pivots are
    // held to the square root of the tolerance, so that kappa(W_c) stays below 1 /
    // rank_tolerance and the Cholesky below cannot fail by rounding (a monotone test).
    HandJacobianQR& f = ws_.hand_qr;
    const double hand_tolerance = std::sqrt(settings_.rank_tolerance);
    if (!tryComputeHandJacobianQR(ws_.robot.J, hand_tolerance, f)) {
      r.status = Status::Singular;
      r.check = Check::HandJacobianConditioning;
      r.what = "J = [J_a; J_b] (eq. 15)";
      r.expected = 2 * s.k();
      r.received = f.rank;
      r.value = f.min_abs_diag_R;
      r.bound = hand_tolerance;
      return false;
    }
    actuatedProjector(ws_.projector.P, S, id.A);
    computeContactForceCost(f, settings_.W_lambda, S, ws_.robot.M, ws_.robot.h, a_des_, id.A,
                            ws_.contact_cost);
    id.W_llt.compute(ws_.contact_cost.W_tau);
    if (id.W_llt.info() != Eigen::Success) {
      r.status = Status::Singular;
      r.check = Check::NotConvex;
      r.what = "W_lambda (eq. 15)";
      return false;
    }
    tau0 = &ws_.contact_cost.tau0;
  }
  if (!tryFactorizeWeightedInverse(ws_.projector.P, S, settings_.rank_tolerance, id)) {
    r.status = Status::Singular;
    r.check = Check::ActuationRank;
    r.what = "P S^T (eq. 10)";
    r.expected = static_cast<int>(id.A.rows());
    r.received = id.rank;
    r.value = id.min_pivot;
    r.bound = settings_.rank_tolerance;
    return false;
  }
  bimanual::computeTorque(ws_.projector.P, ws_.dynamics.M_hat, ws_.dynamics.h_hat, a_des_, *tau0,
                          id);
  const GraspMap& g = ws_.grasp;
  const GraspJacobian& gj = ws_.grasp_jacobian;
  computeContactForce(ws_.projector, ws_.dynamics.M_hat, ws_.dynamics.h_hat, S, a_des_, id.tau,
                      g.G_oa, g.G_ob_inv, ws_.dynamics.M_o, ws_.dynamics.h_o, gj.J_ob,
                      gj.Jdot_ob_v, ws_.contact);
  return true;
}

const Eigen::VectorXd& Controller::computeTorque(const Eigen::Ref<const Eigen::VectorXd>& a_des) {
  if (!terms_ready_)
    throw CallOrderError("torque: call computeTerms(q, v) (Python: compute_terms) first");
  report_ = StepReport{};
  report_.pivot =
      structured() ? ws_.structured.Jg_min_abs_diag_R : ws_.projector.min_abs_diag_R;
  if (!detail::tryCheckVector(a_des, system_->nv(), "a_des", "model.nv", report_))
    throwIfFailed(report_);
  // The caller's a_des must satisfy the closure too: eq. (10) gives a torque for it either way,
  // one that would not realise it on the closed chain. Checked before it replaces the last one.
  if (!checkClosure(a_des, report_)) {
    if (report_.check == Check::Closure) {  // a finite a_des off the constraint: a bad argument
      report_.status = Status::InvalidInput;
      report_.what = "a_des";
    }
    throwIfFailed(report_);
  }
  a_des_ = a_des;
  step_ok_ = false;
  if (!torque(report_)) throwIfFailed(report_);
  step_ok_ = true;
  return ws_.inverse_dynamics.tau;
}

bool Controller::checkClosure(const Eigen::Ref<const Eigen::VectorXd>& a, StepReport& r) {
  const GraspJacobian& gj = ws_.grasp_jacobian;
  // O(nk): r = J_g a + Jdot_g v, scale = |J_g|_inf (|a|_inf + 1) + |Jdot_g v|_inf. The floor of
  // 1 (m/s^2 or rad/s^2) in the scale keeps rounding from being a violation where a and Jdot_g v
  // vanish (at rest, Jdot_g v is rounding of the order of eps |g|): a residual below
  // closure_tolerance * |J_g| is far below any acceleration a robot resolves.
  closure_ = gj.Jdot_g_v;
  closure_.noalias() += gj.J_g * a;
  closure_residual_ = closure_.cwiseAbs().maxCoeff();
  const double scale =
      gj.J_g.cwiseAbs().rowwise().sum().maxCoeff() * (a.cwiseAbs().maxCoeff() + 1.0) +
      gj.Jdot_g_v.cwiseAbs().maxCoeff();
  const double bound = settings_.closure_tolerance * scale;
  if (closure_residual_ <= bound) return true;  // false for NaN
  const bool finite = std::isfinite(closure_residual_) && std::isfinite(scale);
  r.status = finite ? Status::Singular : Status::NonFinite;
  r.check = finite ? Check::Closure : Check::NonFiniteResult;
  r.what = finite ? "a_des (J_g a_des + Jdot_g v = 0)" : "a_des";
  r.value = closure_residual_;
  r.bound = bound;
  return false;
}

bool Controller::formFamily(StepReport& r) const {
  const SystemModel& s = *system_;
  const int k = s.k(), nu = s.nu();
  ForceFamily& f = family_;
  internalForceMap(s.taskSpace(), if_frame_, ws_.grasp.R_o, f.Z);
  if (!internalForceBasis(ws_.grasp_jacobian.G_ab, settings_.rank_tolerance, f)) {
    r.status = Status::Singular;
    r.check = Check::InternalForces;
    r.what = "Z E (internal-force coordinates)";
    r.value = 0;
    r.bound = settings_.rank_tolerance;
    return false;
  }
  // T = -S^-T J_g^T V_a
  auto JtV = f.WT.topRows(nu);
  JtV.noalias() = -ws_.grasp_jacobian.J_g.transpose() * f.V.topRows(k);
  if (S_inv_T_.size() == 0)
    f.T = JtV;
  else
    f.T.noalias() = S_inv_T_ * JtV;
  // Hessian of the cost in z
  if (settings_.cost == CostKind::ContactForce) {
    auto WV = f.WT.topRows(2 * k);
    WV.noalias() = settings_.W_lambda * f.V;
    f.H.noalias() = f.V.transpose() * WV;
  } else {
    auto WT = f.WT.topRows(nu);
    WT.noalias() = settings_.W_tau * f.T;
    f.H.noalias() = f.T.transpose() * WT;
  }
  const Eigen::VectorXd& lambda = ws_.contact.lambda;
  const Eigen::VectorXd& tau = ws_.inverse_dynamics.tau;
  f.z_opt.noalias() = f.Z * lambda;
  f.z = f.z_opt;
  f.lambda_0 = lambda;
  f.lambda_0.noalias() -= f.V * f.z_opt;
  f.tau_0 = tau;
  f.tau_0.noalias() -= f.T * f.z_opt;
  family_ready_ = true;
  return true;
}

bool Controller::internalForceStage(StepReport& r) {
  if (!formFamily(r)) return false;
  ForceFamily& f = family_;
  if (settings_.squeeze_des.size() > 0 && !internalForceSetpoint(settings_.squeeze_des, f)) {
    r.status = Status::Singular;
    r.check = Check::InternalForces;
    r.what = "squeeze_des (the cost's Hessian over the free internal-force coordinates)";
    r.bound = settings_.rank_tolerance;
    return false;
  }
  // tau and lambda at the chosen z: the optimum plus the family's change from z*
  const int k = system_->k();
  f.kv = f.z - f.z_opt;
  ContactForce& cf = ws_.contact;
  cf.lambda.noalias() += f.V * f.kv;
  ws_.inverse_dynamics.tau.noalias() += f.T * f.kv;
  cf.lambda_a = cf.lambda.head(k);
  cf.lambda_b = cf.lambda.tail(k);
  return true;
}

const InternalForceFrame& Controller::internalForceFrame() const {
  if (!if_frame_ok_)  // rethrows the reason
    bimanual::internalForceFrame(system_->taskSpace(), system_->object());
  return if_frame_;
}

const ForceFamily& Controller::forceFamily() const {
  if (!family_capable_)
    throw InvalidArgument("forceFamily: the internal-force family needs a square invertible "
                          "actuation S, got S of size " +
                          std::to_string(system_->actuation().rows()) + " x " +
                          std::to_string(system_->actuation().cols()));
  internalForceFrame();
  if (!step_ok_)
    throw CallOrderError("forceFamily: needs a successful step first (step or try_step)");
  if (!family_ready_) {
    StepReport r;
    if (!formFamily(r)) throwIfFailed(r);
  }
  return family_;
}

const Eigen::VectorXd& Controller::internalForces() const { return forceFamily().z; }

Status Controller::fail(StepReport& r) {
  step_ok_ = false;
  family_ready_ = false;
  const double nan = std::numeric_limits<double>::quiet_NaN();
  ws_.inverse_dynamics.tau.setConstant(nan);
  ws_.contact.lambda.setConstant(nan);
  ws_.contact.lambda_a.setConstant(nan);
  ws_.contact.lambda_b.setConstant(nan);
  ws_.split.lambda_m.setConstant(nan);
  ws_.split.lambda_s.setConstant(nan);
  ws_.task.a_des.setConstant(nan);
  a_des_.setConstant(nan);
  return r.status;
}

Status Controller::stepFromRobotTermsNoThrow(const ObjectReference& reference,
                                             bool reference_checked) {
  if (!(reference_checked || tryCheckReference(reference, report_)) ||
      !termsFromRobotTerms(report_) || !desiredAcceleration(reference, report_))
    return fail(report_);
  a_des_ = ws_.task.a_des;
  if (!checkClosure(ws_.task.a_des, report_) || !torque(report_)) return fail(report_);
  step_ok_ = true;
  return report_.status;
}

const Eigen::VectorXd& Controller::stepFromRobotTerms(const ObjectReference& reference) {
  if (!robot_terms_ready_)
    throw CallOrderError(
        "stepFromRobotTerms: call computeRobotTerms(q, v) (Python: compute_robot_terms) first");
  report_ = StepReport{};
  if (!succeeded(stepFromRobotTermsNoThrow(reference, false))) throwIfFailed(report_);
  return ws_.inverse_dynamics.tau;
}

Status Controller::tryStep(const Eigen::Ref<const Eigen::VectorXd>& q,
                           const Eigen::Ref<const Eigen::VectorXd>& v,
                           const ObjectReference& reference) {
  report_ = StepReport{};
  // Validation before any Pinocchio or Eigen call.
  if (!checkState(q, v, report_) || !tryCheckReference(reference, report_)) return fail(report_);
  robotTerms(q, v);
  return stepFromRobotTermsNoThrow(reference, /*reference_checked=*/true);
}

const Eigen::VectorXd& Controller::step(const Eigen::Ref<const Eigen::VectorXd>& q,
                                        const Eigen::Ref<const Eigen::VectorXd>& v,
                                        const ObjectReference& reference) {
  if (!succeeded(tryStep(q, v, reference))) throwIfFailed(report_);
  return ws_.inverse_dynamics.tau;
}

const Workspace& Controller::workspace() const {
  formInspectionTerms();
  return ws_;
}

void Controller::formInspectionTerms() const {
  if (!structured() || inspection_ready_ || !grasp_ready_) return;
  // The paper's terms at the last state: eq. (8), eq. (11), K of eq. (21), and for the
  // contact-force cost the weight of eq. (15) at the last a_des (see costs.hpp).
  const SystemModel& s = *system_;
  const int k = s.k();
  computeCombinedDynamics(s, ws_.robot, ws_.grasp, ws_.grasp_jacobian, ws_.dynamics);
  ws_.task.K.topRows(k) = ws_.grasp_jacobian.J_g;
  ws_.task.K.bottomRows(k) = ws_.grasp_jacobian.J_ob;
  const bool projector_ok =
      tryComputeProjector(ws_.grasp_jacobian.J_g, settings_.rank_tolerance, ws_.projector);
  if (settings_.cost == CostKind::ContactForce && projector_ok && a_des_.allFinite() &&
      tryComputeHandJacobianQR(ws_.robot.J, std::sqrt(settings_.rank_tolerance), ws_.hand_qr)) {
    InverseDynamics& id = ws_.inverse_dynamics;
    actuatedProjector(ws_.projector.P, s.actuation(), id.A);
    computeContactForceCost(ws_.hand_qr, settings_.W_lambda, s.actuation(), ws_.robot.M,
                            ws_.robot.h, a_des_, id.A, ws_.contact_cost);
  }
  inspection_ready_ = true;
}

const Eigen::MatrixXd& Controller::weight() const {
  if (settings_.cost != CostKind::ContactForce) return settings_.W_tau;
  formInspectionTerms();
  return ws_.contact_cost.W_tau;
}

const Eigen::VectorXd& Controller::tau0() const {
  if (settings_.cost != CostKind::ContactForce) return ws_.tau0;
  formInspectionTerms();
  return ws_.contact_cost.tau0;
}

}  // namespace bimanual
