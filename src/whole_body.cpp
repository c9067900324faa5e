#include "bimanual/whole_body.hpp"

#include "whole_body_limits.hpp"

#include "bimanual/errors.hpp"
#include "bimanual/validation.hpp"

#include <Eigen/Cholesky>

#include <cmath>
#include <limits>
#include <sstream>

namespace bimanual {

namespace {
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

/// The linear rows of a k-vector of twist or force: planar (x, y), spatial (x, y, z).
Eigen::Vector3d linearPart(TaskSpace space, const Eigen::Ref<const Eigen::VectorXd>& x) {
  if (space == TaskSpace::Planar) return {x[0], x[1], 0.0};
  return x.head<3>();
}
}  // namespace

ContactFrameTerms::ContactFrameTerms(int k, int nv) {
  J.setConstant(k, nv, kNaN);
  Jdot_v.setConstant(k, kNaN);
  vel.setConstant(k, kNaN);
  p.setConstant(kNaN);
  R.setConstant(kNaN);
  G.setConstant(k, k, kNaN);
  Gdot.setConstant(k, k, kNaN);
  G_oi.setConstant(k, k, kNaN);
}

WholeBodyWorkspace::WholeBodyWorkspace(const SystemModel& s)
    : robot(s),
      grasp(s),
      grasp_jacobian(s),
      dynamics(s),
      projector(s.nv(), s.constraintDimension()),
      inverse_dynamics(s.nv(), s.constraintDimension(), s.nu()),
      object(s.nv(), s.k()) {
  const int k = s.k(), nv = s.nv(), nc = s.constraintDimension(), r = nv - nc, t2 = k + 3;
  grasps.assign(s.extraGrasps().size(), ContactFrameTerms(k, nv));
  contacts.assign(s.worldContacts().size(), ContactFrameTerms(k, nv));
  J_c.setConstant(nc, nv, kNaN);
  Jdot_c_v.setConstant(nc, kNaN);
  tau0.setZero(s.nu());
  J_com.setConstant(3, nv, kNaN);
  com.setConstant(kNaN);
  com_velocity.setConstant(kNaN);
  Jdot_com_v.setConstant(kNaN);
  a1.setConstant(nv, kNaN);
  T2.setConstant(t2, nv, kNaN);
  e2.setConstant(t2, kNaN);
  T2Z.setConstant(t2, r, kNaN);
  qr2 = Eigen::HouseholderQR<Eigen::MatrixXd>(r, t2);
  qr2_object = Eigen::HouseholderQR<Eigen::MatrixXd>(r, s.k());
  Q2.setConstant(r, r, kNaN);
  hh2.setZero(r);
  gram2.setConstant(t2, t2, kNaN);
  y.setConstant(r, kNaN);
  y2.setConstant(r, kNaN);
  yp.setConstant(r, kNaN);
  w2.setConstant(t2, kNaN);
  posture_error.setZero(nv);
  a_posture.setZero(nv);
  a_des.setConstant(nv, kNaN);
  closure.setConstant(nc, kNaN);
  residual.setConstant(nv, kNaN);
  lambda_c.setConstant(nc, kNaN);
  lambda_grasps.setConstant(k, s.graspCount(), kNaN);
  vdot_o.setConstant(k, kNaN);
  w.setConstant(k, kNaN);
}

namespace {
WholeBodySettings completeSettings(const SystemModel& s, WholeBodySettings c) {
  const int k = s.k(), nu = s.nu(), nv = s.nv(), nc = s.constraintDimension();
  if (nc > nv) {
    std::ostringstream msg;
    msg << "system: the contacts constrain n_c = " << nc << " directions, more than the nv = " << nv
        << " degrees of freedom (no motion is left)";
    throw InvalidArgument(msg.str());
  }
  if (nu < nv - nc) {
    std::ostringstream msg;
    msg << "S: expected at least nv - n_c = " << nv - nc
        << " actuators so that the torque can produce every constraint-consistent motion, got nu = "
        << nu;
    throw InvalidArgument(msg.str());
  }
  if (c.W_tau.size() == 0) c.W_tau = Eigen::MatrixXd::Identity(nu, nu);
  if (c.b_tau.size() == 0) c.b_tau = Eigen::VectorXd::Zero(nu);
  if (c.Kp.size() == 0) c.Kp = 100.0 * Eigen::MatrixXd::Identity(k, k);
  if (c.Kd.size() == 0) c.Kd = 20.0 * Eigen::MatrixXd::Identity(k, k);
  if (c.q_posture.size() == 0) c.q_posture = s.referenceConfiguration();
  detail::checkWeight(c.W_tau, nu, "W_tau");
  detail::checkVector(c.b_tau, nu, "b_tau", "number of actuators");
  detail::checkWeight(c.Kp, k, "kp");
  detail::checkWeight(c.Kd, k, "kd");
  detail::checkVector(c.q_posture, s.nq(), "q_posture", "model.nq");
  for (const auto& [gain, name] :
       {std::pair{c.com_kp, "com_kp"}, std::pair{c.com_kd, "com_kd"},
        std::pair{c.posture_kp, "posture_kp"}, std::pair{c.posture_kd, "posture_kd"}}) {
    if (!(std::isfinite(gain) && gain >= 0 && gain <= kInputBound))
      throw InvalidArgument(std::string(name) + ": expected a finite number in [0, " +
                            detail::fmt(kInputBound) + "], got " + detail::fmt(gain));
  }
  if (!(std::isfinite(c.min_normal_force) && c.min_normal_force >= 0 &&
        c.min_normal_force <= kInputBound))
    throw InvalidArgument("min_normal_force: expected a finite number >= 0 [N], got " +
                          detail::fmt(c.min_normal_force));
  if (c.tau_max.size() > 0) {
    detail::checkVector(c.tau_max, nu, "tau_max", "number of actuators");
    if ((c.tau_max.array() <= 0).any())
      throw InvalidArgument("tau_max: expected bounds > 0, got min " +
                            detail::fmt(c.tau_max.minCoeff()));
  }
  if (!(std::isfinite(c.rank_tolerance) && c.rank_tolerance > 0 && c.rank_tolerance < 1))
    throw InvalidArgument("rank_tolerance: expected a number in (0, 1), got " +
                          detail::fmt(c.rank_tolerance));
  // Below 1e-12 a tolerance is rounding: the closure residual of an exact step is ~1e-15 times
  // the terms' scale, and a damping that small leaves a rank-deficient level unregularised.
  for (const auto& [x, name] : {std::pair{c.task_damping, "task_damping"},
                                std::pair{c.closure_tolerance, "closure_tolerance"}}) {
    if (!(std::isfinite(x) && x >= 1e-12 && x < 1))
      throw InvalidArgument(std::string(name) + ": expected a number in [1e-12, 1), got " +
                            detail::fmt(x));
  }
  return c;
}
}  // namespace

WholeBodyController::WholeBodyController(const SystemModel& system,
                                         const WholeBodySettings& settings)
    : system_(std::make_shared<SystemModel>(system)),
      settings_(completeSettings(*system_, settings)),
      ws_(*system_) {
  ws_.inverse_dynamics.W_llt.compute(settings_.W_tau);
  ws_.tau0 = -settings_.b_tau;
  gains_.Kp = settings_.Kp;
  gains_.Kd = settings_.Kd;
  if (settings_.contact_limits || settings_.tau_max.size() > 0) {
    int rows = settings_.tau_max.size() > 0 ? system_->nu() : 0;
    if (settings_.contact_limits)
      for (const auto& c : system_->worldContacts()) rows += contactLimitRows(c.type);
    limits_.reset(new Limits(system_->nv(), system_->constraintDimension(), system_->nu(), rows));
  }
  const TaskSpace space = system_->taskSpace();
  int row = system_->k();
  for (const auto& g : system_->extraGrasps()) {
    grasp_offsets_.push_back(row);
    row += contactDimension(space, g.type);
  }
  for (const auto& c : system_->worldContacts()) {
    offsets_.push_back(row);
    row += contactDimension(space, c.type);
  }
}

WholeBodyController::~WholeBodyController() = default;

int WholeBodyController::contactOffset(int j) const {
  if (j < 0 || j >= static_cast<int>(offsets_.size()))
    throw InvalidArgument("contact: expected an index in [0, " + std::to_string(offsets_.size()) +
                          "), got " + std::to_string(j));
  return offsets_[j];
}

Eigen::VectorXd WholeBodyController::contactForce(int j) const {
  const int off = contactOffset(j);
  const int rows = contactDimension(system_->taskSpace(), system_->worldContacts()[j].type);
  return ws_.lambda_c.segment(off, rows);
}

Status WholeBodyController::fail() {
  ws_.inverse_dynamics.tau.setConstant(kNaN);
  ws_.lambda_c.setConstant(kNaN);
  ws_.lambda_grasps.setConstant(kNaN);
  ws_.a_des.setConstant(kNaN);
  margin_ = ContactMargin{};
  return report_.status;
}

bool WholeBodyController::terms(const Eigen::Ref<const Eigen::VectorXd>& q,
                                const Eigen::Ref<const Eigen::VectorXd>& v) {
  const SystemModel& s = *system_;
  const TaskSpace space = s.taskSpace();
  const int k = s.k();
  WholeBodyWorkspace& w = ws_;
  terms_ready_ = false;
  computeRobotTerms(s, w.robot, q, v);
  computeGraspMap(s, w.robot, w.grasp);
  computeGraspJacobian(s, w.robot, w.grasp, w.grasp_jacobian);
  computeCombinedDynamics(s, w.robot, w.grasp, w.grasp_jacobian, w.dynamics);

  // Grasp a against b: the paper's J_g, eq. (7).
  w.J_c.topRows(k) = w.grasp_jacobian.J_g;
  w.Jdot_c_v.head(k) = w.grasp_jacobian.Jdot_g_v;
  const Eigen::Vector3d vlin_b = linearPart(space, w.robot.v_b);
  for (std::size_t i = 0; i < w.grasps.size(); ++i) {
    const GraspSpec& spec = s.extraGrasps()[i];
    ContactFrameTerms& c = w.grasps[i];
    computeFrameTerms(s, w.robot, spec.frame_id, c.J, c.Jdot_v, c.vel, c.p, c.R);
    // G_ib = G_oi G_ob^-1 = [[I, [p_{o/i} - p_{o/b}]x], [0, I]], p_{o/i} - p_{o/b} = p_b - p_i.
    leverMap(space, w.robot.p_b - c.p, c.G);
    leverMapRate(space, vlin_b - linearPart(space, c.vel), c.Gdot);
    leverMap(space, w.grasp.p_o - c.p, c.G_oi);
    const int off = grasp_offsets_[i], rows = contactDimension(space, spec.type);
    // J_gi = J_i - G_ib J_b, drift Jdot_i v - Gdot_ib J_b v - G_ib Jdot_b v (as eq. 7 for a).
    auto J = w.J_c.middleRows(off, rows);
    J = c.J.topRows(rows);
    J.noalias() -= c.G.topRows(rows) * w.robot.J_b;
    auto drift = w.Jdot_c_v.segment(off, rows);
    drift = c.Jdot_v.head(rows);
    drift.noalias() -= c.Gdot.topRows(rows) * w.robot.v_b;
    drift.noalias() -= c.G.topRows(rows) * w.robot.Jdot_b_v;
  }
  for (std::size_t j = 0; j < w.contacts.size(); ++j) {
    const WorldContactSpec& spec = s.worldContacts()[j];
    ContactFrameTerms& c = w.contacts[j];
    computeFrameTerms(s, w.robot, spec.frame_id, c.J, c.Jdot_v, c.vel, c.p, c.R);
    const int off = offsets_[j], rows = contactDimension(space, spec.type);
    w.J_c.middleRows(off, rows) = c.J.topRows(rows);
    w.Jdot_c_v.segment(off, rows) = c.Jdot_v.head(rows);
  }

  // Eq. (11) for the whole constraint set: J_c^T = Q_hat [R_hat; 0], P = S_u Q_hat^T.
  if (!tryComputeProjector(w.J_c, settings_.rank_tolerance, w.projector)) {
    report_.status = Status::Singular;
    report_.check = Check::ConstraintRank;
    report_.what = "J_c (the stacked grasp and contact constraints)";
    report_.expected = s.constraintDimension();
    report_.received = w.projector.rank;
    report_.value = w.projector.min_abs_diag_R;
    report_.bound = settings_.rank_tolerance;
    return false;
  }
  report_.pivot = w.projector.min_abs_diag_R;
  terms_ready_ = true;
  return true;
}

bool WholeBodyController::desiredAcceleration(const Eigen::Ref<const Eigen::VectorXd>& q,
                                              const Eigen::Ref<const Eigen::VectorXd>& v,
                                              const WholeBodyReference& ref) {
  const SystemModel& s = *system_;
  const int k = s.k(), nv = s.nv(), nc = s.constraintDimension(), r = nv - nc;
  WholeBodyWorkspace& w = ws_;
  const auto Q1 = w.projector.Q_hat.leftCols(nc);
  const auto Z = w.projector.Q_hat.rightCols(r);

  // Level 1: J_c a = -Jdot_c v, J_c = R_hat^T Q1^T: minimum-norm a1 = Q1 R_hat^-T (-Jdot_c v);
  // every solution is a1 + Z y.
  w.closure = -w.Jdot_c_v;
  w.projector.R_hat.transpose().triangularView<Eigen::Lower>().solveInPlace(w.closure);
  w.a1.noalias() = Q1 * w.closure;

  // Level 2: the object (eq. 21's a_o) and the centre of mass.
  commandedObjectAcceleration(s, w.grasp, ref.object, gains_, w.object);
  const bool com = ref.com_task && relax_ < 2;  // relaxed twice: without the CoM
  const int t2 = com ? k + 3 : k;
  auto T2 = w.T2.topRows(t2);
  auto e2 = w.e2.head(t2);
  T2.topRows(k) = w.grasp_jacobian.J_ob;
  e2.head(k) = w.object.a_o - w.grasp_jacobian.Jdot_ob_v;
  if (com) {
    computeCenterOfMassTerms(s, w.robot, q, v, w.J_com, w.com, w.com_velocity, w.Jdot_com_v);
    const Eigen::Vector3d a_com = ref.com_acceleration +
                                  settings_.com_kd * (ref.com_velocity - w.com_velocity) +
                                  settings_.com_kp * (ref.com - w.com);
    T2.bottomRows(3) = w.J_com;
    e2.tail(3) = a_com - w.Jdot_com_v;
  }
  e2.noalias() -= T2 * w.a1;
  auto T2Z = w.T2Z.topRows(t2);
  T2Z.noalias() = T2 * Z;

  // Level 3: the posture, in the configuration space (none once relaxed).
  w.a_posture = -(relax_ >= 1 ? 0.0 : settings_.posture_kd) * v;
  if (settings_.posture_kp != 0.0 && relax_ == 0) {
    configurationDifference(s, q, settings_.q_posture, w.posture_error);
    w.a_posture += settings_.posture_kp * w.posture_error;
  }
  w.yp.noalias() = Z.transpose() * w.a_posture;

  // (T2 Z)^T = Q2 [R2; 0]: rank by the diagonal of R2, as for J_c.
  int rank2 = 0;
  double dmin = 0, dmax = 0;
  // One QR per size of level 2 (with and without the CoM), so that switching allocates nothing.
  Eigen::HouseholderQR<Eigen::MatrixXd>& qr2 =
      t2 == w.qr2.matrixQR().cols() ? w.qr2 : w.qr2_object;
  if (r >= t2) {
    qr2.compute(T2Z.transpose());
    rank2 = qrDiagonalRank(qr2.matrixQR(), settings_.rank_tolerance, dmin, dmax);
  }
  if (rank2 == t2) {
    // Exact: y2 = Q2_1 R2^-T e2, and the posture in the null space Q2_2.
    qr2.householderQ().evalTo(w.Q2, w.hh2);
    auto w2 = w.w2.head(t2);
    w2 = e2;
    qr2.matrixQR().topLeftCorner(t2, t2).triangularView<Eigen::Upper>().transpose().solveInPlace(
        w2);
    w.y.noalias() = w.Q2.leftCols(t2) * w2;
    const auto N2 = w.Q2.rightCols(r - t2);
    auto yn = w.y2.head(r - t2);  // the posture's coordinates in the null space
    yn.noalias() = N2.transpose() * w.yp;
    w.y.noalias() += N2 * yn;
  } else {
    // Relaxed: damped least squares, y = (T2Z)^T (T2Z (T2Z)^T + mu^2 I)^-1 (e2 - T2Z yp) + yp,
    // the posture projected by the damped null-space projector.
    report_.status = Status::Relaxed;
    report_.check = Check::TaskRank;
    report_.what = "[J_ob; J_com] in the null space of J_c";
    report_.expected = t2;
    report_.received = rank2;
    report_.value = dmin;
    report_.bound = settings_.rank_tolerance;
    auto gram = w.gram2.topLeftCorner(t2, t2);
    gram.noalias() = T2Z * T2Z.transpose();
    const double mu = settings_.task_damping * std::max(1.0, gram.diagonal().maxCoeff());
    gram.diagonal().array() += mu;
    auto w2 = w.w2.head(t2);
    w2 = e2;
    w2.noalias() -= T2Z * w.yp;
    Eigen::LLT<Eigen::Ref<Eigen::MatrixXd>> llt(gram);  // in place: no allocation
    llt.solveInPlace(w2);
    w.y = w.yp;
    w.y.noalias() += T2Z.transpose() * w2;
  }
  w.a_des = w.a1;
  w.a_des.noalias() += Z * w.y;
  return true;
}

bool WholeBodyController::torqueAndForces(const Eigen::Ref<const Eigen::VectorXd>& a) {
  const SystemModel& s = *system_;
  WholeBodyWorkspace& w = ws_;
  const Projector& p = w.projector;
  InverseDynamics& id = w.inverse_dynamics;
  // Eq. (10) with S: the base rows of a floating base are among P S^T tau = P (M_hat a + h_hat).
  if (!tryFactorizeWeightedInverse(p.P, s.actuation(), settings_.rank_tolerance, id)) {
    report_.status = Status::Singular;
    report_.check = Check::ActuationRank;
    report_.what = "P S^T (eq. 10)";
    report_.expected = static_cast<int>(id.A.rows());
    report_.received = id.rank;
    report_.value = id.min_pivot;
    report_.bound = settings_.rank_tolerance;
    return false;
  }
  computeTorque(p.P, w.dynamics.M_hat, w.dynamics.h_hat, a, w.tau0, id);
  return forces(a);
}

bool WholeBodyController::forces(const Eigen::Ref<const Eigen::VectorXd>& a) {
  const SystemModel& s = *system_;
  const TaskSpace space = s.taskSpace();
  const int k = s.k(), nc = s.constraintDimension();
  WholeBodyWorkspace& w = ws_;
  const Projector& p = w.projector;
  InverseDynamics& id = w.inverse_dynamics;
  // Eq. (12) for all constraints: lambda_c = R_hat^-1 Q1^T (M_hat a + h_hat - S^T tau).
  w.residual = w.dynamics.h_hat;
  w.residual.noalias() += w.dynamics.M_hat * a;
  w.residual.noalias() -= s.actuation().transpose() * id.tau;
  w.lambda_c.noalias() = p.Q_hat.leftCols(nc).transpose() * w.residual;
  p.R_hat.triangularView<Eigen::Upper>().solveInPlace(w.lambda_c);

  // Eq. (2): the object's Newton-Euler equation gives lambda_b,
  // M_o vdot_o + h_o = -sum_i G_oi^T lambda_i.
  const GraspJacobian& gj = w.grasp_jacobian;
  w.vdot_o = gj.Jdot_ob_v;
  w.vdot_o.noalias() += gj.J_ob * a;
  w.w = w.dynamics.h_o;
  w.w.noalias() += w.dynamics.M_o * w.vdot_o;
  w.w.noalias() += w.grasp.G_oa.transpose() * w.lambda_c.head(k);
  w.lambda_grasps.col(0) = w.lambda_c.head(k);
  for (std::size_t i = 0; i < w.grasps.size(); ++i) {
    const int off = grasp_offsets_[i], rows = contactDimension(space, s.extraGrasps()[i].type);
    const auto lambda_i = w.lambda_c.segment(off, rows);
    w.w.noalias() += w.grasps[i].G_oi.topRows(rows).transpose() * lambda_i;
    w.lambda_grasps.col(2 + i).setZero();
    w.lambda_grasps.col(2 + i).head(rows) = lambda_i;
  }
  w.lambda_grasps.col(1).noalias() = -w.grasp.G_ob_inv.transpose() * w.w;

  w.closure = w.Jdot_c_v;
  w.closure.noalias() += w.J_c * a;
  closure_residual_ = w.closure.cwiseAbs().maxCoeff();

  for (const auto& [x, name] : {std::pair{&id.tau, "tau"}, std::pair{&w.lambda_c, "lambda"}}) {
    for (Eigen::Index i = 0; i < x->size(); ++i) {
      if (!std::isfinite((*x)[i])) {
        report_.status = Status::NonFinite;
        report_.check = Check::NonFiniteResult;
        report_.what = name;
        report_.index = static_cast<int>(i);
        report_.value = (*x)[i];
        return false;
      }
    }
  }
  return true;
}

void WholeBodyController::contactConditions() {
  const SystemModel& s = *system_;
  margin_ = ContactMargin{};
  margin_.margin = std::numeric_limits<double>::infinity();
  if (s.taskSpace() != TaskSpace::Spatial) return;
  auto consider = [this](double m, int j, const char* what) {
    if (m < margin_.margin) {
      margin_.margin = m;
      margin_.contact = j;
      margin_.condition = what;
    }
  };
  for (std::size_t j = 0; j < ws_.contacts.size(); ++j) {
    const WorldContactSpec& spec = s.worldContacts()[j];
    if (spec.type == ContactType::Rigid) continue;
    const Eigen::Matrix3d& R = ws_.contacts[j].R;
    const int off = offsets_[j];
    const Eigen::Vector3d f = R.transpose() * ws_.lambda_c.segment<3>(off);
    const double fn = f.z(), ft = std::hypot(f.x(), f.y());
    const int jj = static_cast<int>(j);
    consider(fn, jj, "normal force");
    consider(spec.friction * fn - ft, jj, "friction");
    if (spec.type == ContactType::Surface) {
      // A pressure at (x, y) of the sole gives the moment (y f_n, -x f_n) about its origin.
      const Eigen::Vector3d m = R.transpose() * ws_.lambda_c.segment<3>(off + 3);
      consider(fn - std::abs(m.y()) / spec.half_length_x, jj, "centre of pressure x");
      consider(fn - std::abs(m.x()) / spec.half_length_y, jj, "centre of pressure y");
    }
  }
}

Status WholeBodyController::tryStep(const Eigen::Ref<const Eigen::VectorXd>& q,
                                    const Eigen::Ref<const Eigen::VectorXd>& v,
                                    const WholeBodyReference& ref) {
  const SystemModel& s = *system_;
  const int k = s.k();
  report_ = StepReport{};
  StepReport& r = report_;
  const bool inputs_ok =
      detail::tryCheckVector(q, s.nq(), "q", "model.nq", r) &&
      detail::tryCheckVector(v, s.nv(), "v", "model.nv", r) &&
      detail::tryCheckVector(ref.object.position, 3, "reference.position", "3-D position", r) &&
      detail::tryCheckRotation(ref.object.rotation, "reference.rotation", r) &&
      detail::tryCheckVector(ref.object.velocity, k, "reference.velocity", "task dimension k",
                             r) &&
      detail::tryCheckVector(ref.object.acceleration, k, "reference.acceleration",
                             "task dimension k", r) &&
      (!ref.com_task ||
       (detail::tryCheckVector(ref.com, 3, "reference.com", "3-D position", r) &&
        detail::tryCheckVector(ref.com_velocity, 3, "reference.com_velocity", "3-D vector", r) &&
        detail::tryCheckVector(ref.com_acceleration, 3, "reference.com_acceleration",
                               "3-D vector", r)));
  if (!inputs_ok) return fail();
  if (ref.com_task && s.taskSpace() != TaskSpace::Spatial) {
    r.status = Status::InvalidInput;
    r.check = Check::Size;
    r.what = "reference.com_task";
    r.expected_words = "a spatial task space (the CoM task is 3-D)";
    r.expected = 6;
    r.received = k;
    return fail();
  }
  if (s.hasFloatingBase()) {
    // The free flyer's quaternion (q[3:7], x y z w) must be a unit quaternion.
    const double norm = q.segment<4>(3).norm();
    if (std::abs(norm - 1.0) > 1e-6) {
      r.status = Status::InvalidInput;
      r.check = Check::NotRotation;
      r.what = "q[3:7] (the base quaternion)";
      r.value = std::abs(norm - 1.0);
      r.bound = 1e-6;
      return fail();
    }
  }
  if (!terms(q, v)) return fail();
  relax_ = 0;
  if (!desiredAcceleration(q, v, ref)) return fail();
  if (!torqueAndForces(ws_.a_des)) return fail();
  if (!closureHolds()) return fail();
  if (limitsEnabled() && !limitStage(q, v, ref)) return fail();
  contactConditions();
  return r.status;
}

bool WholeBodyController::closureHolds() {
  const double bound = settings_.closure_tolerance * (1.0 + ws_.Jdot_c_v.cwiseAbs().maxCoeff());
  if (closure_residual_ <= bound) return true;  // false for NaN
  const bool finite = std::isfinite(closure_residual_) && std::isfinite(bound);
  report_.status = finite ? Status::Singular : Status::NonFinite;
  report_.check = finite ? Check::Closure : Check::NonFiniteResult;
  report_.what = finite ? "a_des (J_c a_des + Jdot_c v = 0)" : "a_des";
  report_.value = closure_residual_;
  report_.bound = bound;
  return false;
}

bool WholeBodyController::limitStage(const Eigen::Ref<const Eigen::VectorXd>& q,
                                     const Eigen::Ref<const Eigen::VectorXd>& v,
                                     const WholeBodyReference& ref) {
  // A met limit keeps a slack of 1e-9 relative to the forces and torques.
  auto slack = [this] {
    return 1e-9 * (1.0 + std::max(ws_.lambda_c.cwiseAbs().maxCoeff(),
                                  ws_.inverse_dynamics.tau.cwiseAbs().maxCoeff()));
  };
  if (limitViolation() <= slack()) return true;  // the analytic optimum meets every limit
  for (relax_ = 0; relax_ <= 2; ++relax_) {
    if (relax_ > 0) {  // the tasks relaxed: the posture first, then the CoM
      const Status before = report_.status;
      if (!desiredAcceleration(q, v, ref) || !torqueAndForces(ws_.a_des) || !closureHolds())
        return false;
      report_.status = before;
      if (limitViolation() <= slack()) {
        report_.status = Status::Relaxed;
        return true;
      }
    }
    if (limitsQp()) {
      if (!forces(ws_.a_des)) return false;
      report_.status = relax_ > 0 ? Status::Relaxed : Status::Constrained;
      return true;
    }
  }
  report_.status = Status::Infeasible;
  report_.check = Check::Limits;
  report_.what = "world contact and torque limits";
  report_.value = limitViolation();
  report_.bound = slack();
  return false;
}

const Eigen::VectorXd& WholeBodyController::step(const Eigen::Ref<const Eigen::VectorXd>& q,
                                                 const Eigen::Ref<const Eigen::VectorXd>& v,
                                                 const WholeBodyReference& reference) {
  tryStep(q, v, reference);
  throwIfFailed(report_);
  return tau();
}

Status WholeBodyController::tryTorque(const Eigen::Ref<const Eigen::VectorXd>& a) {
  report_ = StepReport{};
  if (!terms_ready_) {
    report_.status = Status::InvalidInput;
    report_.check = Check::Size;
    report_.what = "tryTorque";
    report_.expected_words = "a step first (the terms of a state)";
    return fail();
  }
  if (!detail::tryCheckVector(a, system_->nv(), "a", "model.nv", report_)) return fail();
  if (!torqueAndForces(a)) return fail();
  ws_.a_des = a;
  contactConditions();
  return report_.status;
}

}  // namespace bimanual
