#include "bimanual/controller.hpp"

#include "bimanual/errors.hpp"

#include <Eigen/LU>

#include <limits>
#include <sstream>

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
      tau0(Eigen::VectorXd::Zero(s.nu())) {}

namespace {
ControllerSettings completeSettings(const SystemModel& s, ControllerSettings c) {
  const int k = s.k(), nu = s.nu();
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
  if (!(std::isfinite(c.gains.posture_kp) && c.gains.posture_kp >= 0))
    throw InvalidArgument("posture_kp: expected a finite number >= 0, got " +
                          detail::fmt(c.gains.posture_kp));
  if (!(std::isfinite(c.gains.posture_kd) && c.gains.posture_kd >= 0))
    throw InvalidArgument("posture_kd: expected a finite number >= 0, got " +
                          detail::fmt(c.gains.posture_kd));
  if (c.gains.posture_kp > 0 && s.nq() != s.nv())
    throw InvalidArgument("posture_kp: the posture task needs nq == nv, got nq = " +
                          std::to_string(s.nq()) + ", nv = " + std::to_string(s.nv()));
  if (!(std::isfinite(c.rank_tolerance) && c.rank_tolerance > 0 && c.rank_tolerance < 1))
    throw InvalidArgument("rank_tolerance: expected a number in (0, 1), got " +
                          detail::fmt(c.rank_tolerance));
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
    : system_(std::make_shared<const SystemModel>(system)),
      settings_(completeSettings(*system_, settings)),
      ws_(*system_),
      q_(system_->neutralConfiguration()),
      v_(Eigen::VectorXd::Zero(system_->nv())),
      a_des_(Eigen::VectorXd::Constant(system_->nv(), std::numeric_limits<double>::quiet_NaN())) {
  ws_.inverse_dynamics.W_llt.compute(settings_.W_tau);
  ws_.tau0 = -settings_.b_tau;
}

void Controller::computeRobotTerms(const Eigen::Ref<const Eigen::VectorXd>& q,
                                   const Eigen::Ref<const Eigen::VectorXd>& v) {
  const SystemModel& s = *system_;
  detail::checkVector(q, s.nq(), "q", "model.nq");
  detail::checkVector(v, s.nv(), "v", "model.nv");
  robot_terms_ready_ = terms_ready_ = false;
  q_ = q;
  v_ = v;
  bimanual::computeRobotTerms(s, ws_.robot, q, v);
  robot_terms_ready_ = true;
}

void Controller::computeTermsFromRobotTerms() {
  const SystemModel& s = *system_;
  terms_ready_ = false;
  computeGraspMap(s, ws_.robot, ws_.grasp);
  computeGraspJacobian(s, ws_.robot, ws_.grasp, ws_.grasp_jacobian);
  computeCombinedDynamics(s, ws_.robot, ws_.grasp, ws_.grasp_jacobian, ws_.dynamics);
  computeProjector(ws_.grasp_jacobian.J_g, settings_.rank_tolerance, ws_.projector);
  terms_ready_ = true;
}

void Controller::computeTerms(const Eigen::Ref<const Eigen::VectorXd>& q,
                              const Eigen::Ref<const Eigen::VectorXd>& v) {
  computeRobotTerms(q, v);
  computeTermsFromRobotTerms();
}

void Controller::checkReference(const ObjectReference& r) const {
  const int k = system_->k();
  detail::checkVector(r.position, 3, "reference.position", "3-D position");
  detail::checkRotation(r.rotation, "reference.rotation");
  detail::checkVector(r.velocity, k, "reference.velocity", "task dimension k");
  detail::checkVector(r.acceleration, k, "reference.acceleration", "task dimension k");
}

const Eigen::VectorXd& Controller::computeDesiredAcceleration(const ObjectReference& reference) {
  if (!terms_ready_)
    throw CallOrderError(
        "desired acceleration: call computeTerms(q, v) (Python: compute_terms) first");
  checkReference(reference);
  computeObjectTask(*system_, ws_.grasp, ws_.grasp_jacobian, reference, settings_.gains, q_, v_,
                    settings_.rank_tolerance, ws_.task);
  return ws_.task.a_des;
}

const Eigen::VectorXd& Controller::computeTorque(const Eigen::Ref<const Eigen::VectorXd>& a_des) {
  if (!terms_ready_)
    throw CallOrderError("torque: call computeTerms(q, v) (Python: compute_terms) first");
  const SystemModel& s = *system_;
  detail::checkVector(a_des, s.nv(), "a_des", "model.nv");
  a_des_ = a_des;
  const Eigen::MatrixXd& S = s.actuation();
  InverseDynamics& id = ws_.inverse_dynamics;
  const Eigen::VectorXd* tau0 = &ws_.tau0;
  if (settings_.cost == CostKind::ContactForce) {
    // Eq. (15): the contact-force cost as a torque cost with a state-dependent weight.
    computeHandJacobianQR(ws_.robot.J, settings_.rank_tolerance, ws_.hand_qr);
    actuatedProjector(ws_.projector.P, S, id.A);
    computeContactForceCost(ws_.hand_qr, settings_.W_lambda, S, ws_.robot.M, ws_.robot.h, a_des_,
                            id.A, ws_.contact_cost);
    id.W_llt.compute(ws_.contact_cost.W_tau);
    if (id.W_llt.info() != Eigen::Success)
      throw SingularConfiguration(
          "W_lambda: the contact-force cost is not strictly convex on the constraint-consistent "
          "torques here (S W_c S^T + alpha A^T A is not positive definite)");
    tau0 = &ws_.contact_cost.tau0;
  }
  factorizeWeightedInverse(ws_.projector.P, S, settings_.rank_tolerance, id);
  bimanual::computeTorque(ws_.projector.P, ws_.dynamics.M_hat, ws_.dynamics.h_hat, a_des_, *tau0,
                          id);
  const GraspMap& g = ws_.grasp;
  const GraspJacobian& gj = ws_.grasp_jacobian;
  computeContactForce(ws_.projector, ws_.dynamics.M_hat, ws_.dynamics.h_hat, S, a_des_, id.tau,
                      g.G_oa, g.G_ob_inv, ws_.dynamics.M_o, ws_.dynamics.h_o, gj.J_ob,
                      gj.Jdot_ob_v, ws_.contact);
  computeForceDecomposition(g.G_o, ws_.contact.lambda, ws_.split);
  if (!id.tau.allFinite() || !ws_.contact.lambda.allFinite())
    throw SingularConfiguration("tau: the computation gave non-finite values (ill-conditioned "
                                "configuration); smallest |diag(R_hat)| = " +
                                detail::fmt(ws_.projector.min_abs_diag_R));
  return id.tau;
}

const Eigen::VectorXd& Controller::stepFromRobotTerms(const ObjectReference& reference) {
  if (!robot_terms_ready_)
    throw CallOrderError(
        "stepFromRobotTerms: call computeRobotTerms(q, v) (Python: compute_robot_terms) first");
  computeTermsFromRobotTerms();
  computeDesiredAcceleration(reference);
  return computeTorque(ws_.task.a_des);
}

const Eigen::VectorXd& Controller::step(const Eigen::Ref<const Eigen::VectorXd>& q,
                                        const Eigen::Ref<const Eigen::VectorXd>& v,
                                        const ObjectReference& reference) {
  computeRobotTerms(q, v);
  return stepFromRobotTerms(reference);
}

const Eigen::MatrixXd& Controller::weight() const {
  return settings_.cost == CostKind::ContactForce ? ws_.contact_cost.W_tau : settings_.W_tau;
}

const Eigen::VectorXd& Controller::tau0() const {
  return settings_.cost == CostKind::ContactForce ? ws_.contact_cost.tau0 : ws_.tau0;
}

}  // namespace bimanual
