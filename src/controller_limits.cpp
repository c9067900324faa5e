// The limits stage of a controller step (force_limits.hpp): the analytic optimum checked against
// the torque limits and the contact models, the QP over the internal forces z when a limit
// breaks, and the relaxation of a_des when no z meets them.
#include "bimanual/controller.hpp"
#include "bimanual/errors.hpp"
#include "bimanual/small_qp.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace bimanual {

namespace {
constexpr double kInf = std::numeric_limits<double>::infinity();
// Weights of the relaxation: the change of the object's acceleration costs w_o times the
// posture's, and the force cost (scaled to a unit Hessian) eps: lexicographic in effect, while
// the QP's Hessian keeps a condition number the solver's absolute stopping test can meet.
constexpr double kObjectWeight = 1e2;  // w_o
constexpr double kCostWeight = 1e-3;   // eps
constexpr double kBindingSlack = 1e-6; // relative slack below which a row counts as binding
}  // namespace

struct Controller::LimitWorkspace {
  LimitWorkspace(const SystemModel& s, const ControllerSettings& c)
      : k(s.k()),
        nu(s.nu()),
        nv(s.nv()),
        n_tau(c.limits.hasTorqueLimits() ? s.nu() : 0),
        n_a(c.limits.contact_a.model == ContactModel::Surface
                ? surfaceContactRowCount(s.taskSpace(), c.limits.contact_a.surface)
                : 0),
        n_b(c.limits.contact_b.model == ContactModel::Surface
                ? surfaceContactRowCount(s.taskSpace(), c.limits.contact_b.surface)
                : 0),
        n_sp(static_cast<int>(c.squeeze_des.size())),
        tau_min(Eigen::VectorXd::Constant(s.nu(), -kInf)),
        tau_max(Eigen::VectorXd::Constant(s.nu(), kInf)),
        A_a(n_a, k), A_b(n_b, k), b_a(n_a), b_b(n_b),
        P_a(Eigen::MatrixXd::Zero(k, k)), P_b(Eigen::MatrixXd::Zero(k, k)),
        AP_a(n_a, k), AP_b(n_b, k),
        C(rows(true), k), l(rows(true)), u(rows(true)), g(k),
        qp_sp(k, rows(true)), qp(k, rows(false)),
        N(nv, nv - k), Y(k, nv - k), Ty(nu, nv - k), Ly(2 * k, nv - k), U(2 * k, k),
        Zb_Gobinv(k, k), Mn(nv, nv - k), KT(nv, 2 * k), KT_h(2 * k), col(nv),
        Cr(rows(false) + k, nv), Hr(Eigen::MatrixXd::Zero(nv, nv)), gr(nv), lr(rows(false) + k),
        ur(rows(false) + k), qp_relax_posture(nv, rows(false) + k),
        qp_relax(nv, rows(false) + k),
        tau(nu), lambda(2 * k), x(nv) {
    if (c.limits.tau_min.size() > 0) tau_min = c.limits.tau_min;
    if (c.limits.tau_max.size() > 0) tau_max = c.limits.tau_max;
    // The QP's torque bounds sit half the feasibility tolerance inside the limits, so that the
    // solver's own stopping slack cannot leave a solution outside them.
    tau_min_qp = tau_min;
    tau_max_qp = tau_max;
    const double tol = c.limits.feasibility_tolerance;
    for (int i = 0; i < nu; ++i) {
      const double lo_margin = 0.5 * tol * std::max(1.0, std::abs(tau_min[i]));
      const double hi_margin = 0.5 * tol * std::max(1.0, std::abs(tau_max[i]));
      if (tau_max[i] - tau_min[i] > 2.0 * (lo_margin + hi_margin)) {
        if (std::isfinite(tau_min[i])) tau_min_qp[i] += lo_margin;
        if (std::isfinite(tau_max[i])) tau_max_qp[i] -= hi_margin;
      }
    }
    if (n_a > 0) surfaceContactInequalities(s.taskSpace(), c.limits.contact_a.surface, A_a, b_a);
    if (n_b > 0) surfaceContactInequalities(s.taskSpace(), c.limits.contact_b.surface, A_b, b_b);
    report.binding.reserve(static_cast<std::size_t>(rows(true)) + 1);
  }
  int rows(bool with_setpoint) const { return n_tau + n_a + n_b + (with_setpoint ? n_sp : 0); }

  /// The rows of the limits over x = (z, y) (y: the relaxation's change of a_des, ny = 0 for the
  /// QP over z alone): torques tau_0 + T z + Ty y within [tau_min, tau_max], and each pad's rows
  /// A P (-(lambda_0,i + V_i z + Ly_i y)) <= b. Writes the first rows(false) rows of C, l, u.
  void limitRows(const ForceFamily& f, int ny, Eigen::Ref<Eigen::MatrixXd> C,
                 Eigen::Ref<Eigen::VectorXd> l, Eigen::Ref<Eigen::VectorXd> u) const {
    int at = 0;
    if (n_tau > 0) {
      C.block(at, 0, nu, k) = f.T;
      if (ny > 0) C.block(at, k, nu, ny) = Ty;
      l.segment(at, nu) = tau_min_qp - f.tau_0;
      u.segment(at, nu) = tau_max_qp - f.tau_0;
      at += nu;
    }
    for (int hand = 0; hand < 2; ++hand) {
      const int n = hand == 0 ? n_a : n_b;
      if (n == 0) continue;
      const Eigen::MatrixXd& AP = hand == 0 ? AP_a : AP_b;
      C.block(at, 0, n, k).noalias() = -AP * f.V.middleRows(hand * k, k);
      if (ny > 0) C.block(at, k, n, ny).noalias() = -AP * Ly.middleRows(hand * k, k);
      u.segment(at, n) = hand == 0 ? b_a : b_b;
      u.segment(at, n).noalias() += AP * f.lambda_0.segment(hand * k, k);
      l.segment(at, n).setConstant(-kInf);
      at += n;
    }
  }

  const int k, nu, nv, n_tau, n_a, n_b, n_sp;
  Eigen::VectorXd tau_min, tau_max;
  Eigen::VectorXd tau_min_qp, tau_max_qp;  ///< the bounds handed to the QPs (see above)
  Eigen::MatrixXd A_a, A_b;  ///< pad rows, in the pad frame (constant)
  Eigen::VectorXd b_a, b_b;
  Eigen::MatrixXd P_a, P_b;    ///< (k, k) world wrench on the object -> pad frame, this step
  Eigen::MatrixXd AP_a, AP_b;  ///< A_i P_i
  // the QP over z
  Eigen::MatrixXd C;
  Eigen::VectorXd l, u, g;
  SmallQp qp_sp, qp;  ///< with and without the setpoint rows (each keeps its row pattern)
  // the relaxation over x = (z, y), delta a = N y
  Eigen::MatrixXd N, Y, Ty, Ly, U, Zb_Gobinv, Mn, KT;
  Eigen::VectorXd KT_h, col;
  Eigen::MatrixXd Cr, Hr;
  Eigen::VectorXd gr, lr, ur;
  /// the two stages (y_o fixed, then free): one solver each, so that each keeps its pattern of
  /// equality rows and neither resizes its buffers from step to step
  SmallQp qp_relax_posture, qp_relax;
  Eigen::VectorXd tau, lambda, x;
  LimitReport report;
};

Controller::~Controller() = default;

void Controller::LimitWorkspaceDelete::operator()(LimitWorkspace* p) const { delete p; }

void Controller::makeLimits() { lim_.reset(new LimitWorkspace(*system_, settings_)); }

const LimitReport& Controller::limitReport() const {
  static const LimitReport kNone;
  return lim_ ? lim_->report : kNone;
}

namespace {

/// (k, k) map of the world wrench on the object at grasp point i to the pad frame of grasp i:
/// pad a has the axes (e1, e2, e), pad b (e1, -e2, -e) (world: R_o times the object's axes).
/// The moment is taken about the pad's face centre, `offset` along the normal n from the grasp
/// point: m_c = m - offset n x f.
void padFrame(TaskSpace space, const InternalForceFrame& f, const Eigen::Matrix3d& R_o, bool b,
              double offset, Eigen::Ref<Eigen::MatrixXd> P) {
  const double sign = b ? -1.0 : 1.0;
  const Eigen::Vector3d e = sign * (R_o * f.e), e1 = R_o * f.e1, e2 = sign * (R_o * f.e2);
  P.setZero();
  if (space == TaskSpace::Planar) {  // (f_t, f_n, m): tangent e1, normal +-e
    P(0, 0) = e1.x(), P(0, 1) = e1.y();
    P(1, 0) = e.x(), P(1, 1) = e.y();
    P(2, 0) = offset * e.y(), P(2, 1) = -offset * e.x();
    P(2, 2) = 1.0;
    return;
  }
  Eigen::Matrix3d R, n_cross;
  R.col(0) = e1, R.col(1) = e2, R.col(2) = e;
  n_cross << 0, -e.z(), e.y(), e.z(), 0, -e.x(), -e.y(), e.x(), 0;
  P.topLeftCorner<3, 3>() = R.transpose();
  P.bottomLeftCorner<3, 3>().noalias() = -offset * R.transpose() * n_cross;
  P.bottomRightCorner<3, 3>() = R.transpose();
}

double relative(double value, double bound) { return value / std::max(1.0, std::abs(bound)); }

}  // namespace

double Controller::limitViolation(const Eigen::VectorXd& tau, const Eigen::VectorXd& lambda,
                                  bool record, bool name_worst) {
  LimitWorkspace& L = *lim_;
  LimitReport& rep = L.report;
  const int k = L.k;
  double worst = -kInf;
  auto row = [&](double value, double bound, const char* limit, const char* name, int index) {
    const double v = relative(value - bound, bound);
    if (v > worst) {
      worst = v;
      if (name_worst) rep.worst = limit, rep.worst_index = index;
    }
    if (record && v >= -kBindingSlack && rep.binding.size() < rep.binding.capacity())
      rep.binding.push_back(BindingLimit{limit, name, index, bound - value});
  };
  if (L.n_tau > 0) {
    for (int i = 0; i < L.nu; ++i) {
      if (std::isfinite(L.tau_max[i])) row(tau[i], L.tau_max[i], "tau_max", "", i);
      if (std::isfinite(L.tau_min[i])) row(-tau[i], -L.tau_min[i], "tau_min", "", i);
    }
  }
  const TaskSpace space = system_->taskSpace();
  for (int hand = 0; hand < 2; ++hand) {
    const int n = hand == 0 ? L.n_a : L.n_b;
    if (n == 0) continue;
    const Eigen::MatrixXd& AP = hand == 0 ? L.AP_a : L.AP_b;
    const Eigen::VectorXd& b = hand == 0 ? L.b_a : L.b_b;
    for (int r = 0; r < n; ++r) {  // the pad's wrench on the object is -lambda_i
      const double value = -AP.row(r).dot(lambda.segment(hand * k, k));
      row(value, b[r], hand == 0 ? "grasp_a" : "grasp_b", surfaceContactRowName(space, r), r);
    }
  }
  return std::max(worst, 0.0);
}

bool Controller::limitStage(StepReport& r) {
  LimitWorkspace& L = *lim_;
  LimitReport& rep = L.report;
  rep.status = Status::Ok;
  rep.binding.clear();
  rep.qp_solves = rep.qp_iterations = 0;
  rep.max_violation = 0;
  rep.worst = "";
  rep.worst_index = -1;
  rep.relax_posture = rep.relax_object = 0;
  rep.max_ratio = 0;
  rep.setpoint_dropped = false;
  const TaskSpace space = system_->taskSpace();
  if (L.n_a > 0) {
    padFrame(space, if_frame_, ws_.grasp.R_o, false, settings_.limits.contact_a.offset, L.P_a);
    L.AP_a.noalias() = L.A_a * L.P_a;
  }
  if (L.n_b > 0) {
    padFrame(space, if_frame_, ws_.grasp.R_o, true, settings_.limits.contact_b.offset, L.P_b);
    L.AP_b.noalias() = L.A_b * L.P_b;
  }
  const double tol = settings_.limits.feasibility_tolerance;
  rep.max_violation =
      limitViolation(ws_.inverse_dynamics.tau, ws_.contact.lambda, false, /*name_worst=*/true);
  if (rep.max_violation > tol) {
    if (!family_ready_ && !formFamily(r)) return false;
    bool solved = limitsQp(r, L.n_sp > 0);
    if (!solved && L.n_sp > 0) {
      rep.setpoint_dropped = true;
      solved = limitsQp(r, false);
    }
    if (solved) {
      rep.status = Status::Constrained;
    } else if (settings_.limits.relax && limitsRelax(r)) {
      // a change of a_des below rounding is no relaxation: the QP over z was at its edge
      const double a_scale = 1.0 + a_des_.lpNorm<Eigen::Infinity>();
      rep.status = rep.relax_posture + rep.relax_object <= 1e-12 * a_scale ? Status::Constrained
                                                                             : Status::Relaxed;
    } else {
      // the report names the limit most violated at the last attempt
      rep.status = Status::Infeasible;
      r.status = Status::Infeasible;
      r.check = Check::Limits;
      r.what = rep.worst;  // the limit the analytic optimum broke most
      r.index = rep.worst_index;
      r.value = rep.max_violation;
      r.bound = tol;
      r.expected_words = settings_.limits.relax
                             ? "no internal force meets them at a_des, nor at a_des relaxed"
                             : "no internal force meets them at a_des (relaxation off)";
      return false;
    }
  }
  // the binding rows at the solution, and the setpoint if it was dropped
  limitViolation(ws_.inverse_dynamics.tau, ws_.contact.lambda, true, false);
  if (rep.setpoint_dropped && rep.binding.size() < rep.binding.capacity())
    rep.binding.push_back(BindingLimit{"squeeze_des", "", 0, 0.0});
  rep.max_ratio = 0;
  for (int i = 0; i < L.n_tau; ++i) {
    const double t = ws_.inverse_dynamics.tau[i];
    const double bound = t >= 0 ? L.tau_max[i] : -L.tau_min[i];
    if (std::isfinite(bound) && bound > 0) rep.max_ratio = std::max(rep.max_ratio, std::abs(t) / bound);
  }
  r.status = rep.status;
  return true;
}

bool Controller::limitsQp(StepReport& r, bool with_setpoint) {
  LimitWorkspace& L = *lim_;
  const ForceFamily& f = family_;
  const int k = L.k, rows = L.rows(with_setpoint);
  auto C = L.C.topRows(rows);
  auto l = L.l.head(rows), u = L.u.head(rows);
  L.limitRows(f, 0, C, l, u);
  const int at = L.rows(false);
  if (with_setpoint) {
    C.middleRows(at, L.n_sp).setZero();
    C.middleRows(at, L.n_sp).leftCols(L.n_sp).setIdentity();
    l.segment(at, L.n_sp) = settings_.squeeze_des;
    u.segment(at, L.n_sp) = settings_.squeeze_des;
  }
  L.g.noalias() = -f.H * f.z_opt;
  SmallQp& qp = with_setpoint ? L.qp_sp : L.qp;
  const SmallQp::Result result = qp.solve(f.H, L.g, C, l, u);
  L.report.qp_solves += 1;
  L.report.qp_iterations += qp.iterations();
  // the candidate, checked against every row before it replaces the analytic solution
  L.tau = f.tau_0;
  L.tau.noalias() += f.T * qp.x();
  L.lambda = f.lambda_0;
  L.lambda.noalias() += f.V * qp.x();
  if (result != SmallQp::Result::Solved) return false;
  if (limitViolation(L.tau, L.lambda, false, false) > settings_.limits.feasibility_tolerance)
    return false;
  family_.z = qp.x();
  ws_.inverse_dynamics.tau = L.tau;
  ws_.contact.lambda = L.lambda;
  ws_.contact.lambda_a = L.lambda.head(k);
  ws_.contact.lambda_b = L.lambda.tail(k);
  (void)r;
  return true;
}

bool Controller::limitsRelax(StepReport& r) {
  LimitWorkspace& L = *lim_;
  const ForceFamily& f = family_;
  const SystemModel& s = *system_;
  const int k = L.k, nv = L.nv, ny = nv - k, np = nv - 2 * k;
  const GraspJacobian& gj = ws_.grasp_jacobian;
  // N = [N_o, N_p]: columns k.. of Q of the QR of K^T = [J_g^T, J_ob^T]
  const Eigen::MatrixXd* KT = &ws_.structured.KT;
  const Eigen::VectorXd* KT_h = &ws_.structured.KT_hcoeffs;
  if (!structured()) {
    L.KT.leftCols(k) = gj.J_g.transpose();
    L.KT.rightCols(k) = gj.J_ob.transpose();
    householderQrInPlace(L.KT, L.KT_h);
    KT = &L.KT;
    KT_h = &L.KT_h;
  }
  for (int j = 0; j < ny; ++j) {
    L.col.setZero();
    L.col[k + j] = 1.0;
    applyQ(*KT, *KT_h, 2 * k, L.col);
    L.N.col(j) = L.col;
  }
  // delta w_o = M_o J_ob N y; U = U_p - V (Z U_p), U_p = [0; G_ob^-T]: lambda_0 = -U w_o
  L.Ly.topRows(k).noalias() = gj.J_ob * L.N;  // scratch
  L.Y.noalias() = ws_.dynamics.M_o * L.Ly.topRows(k);
  L.Zb_Gobinv.noalias() = f.Z.rightCols(k) * ws_.grasp.G_ob_inv.transpose();
  L.U.topRows(k).noalias() = -f.V.topRows(k) * L.Zb_Gobinv;
  L.U.bottomRows(k) = ws_.grasp.G_ob_inv.transpose();
  L.U.bottomRows(k).noalias() -= f.V.bottomRows(k) * L.Zb_Gobinv;
  L.Ly.noalias() = -L.U * L.Y;
  // S^T delta tau = M N y + J_ob^T Y y + J_g^T U_a Y y
  L.Mn.noalias() = ws_.robot.M * L.N;
  L.Mn.noalias() += gj.J_ob.transpose() * L.Y;
  L.Mn.noalias() -= gj.J_g.transpose() * L.Ly.topRows(k);  // Ly_a = -U_a Y
  if (S_inv_T_.size() == 0)
    L.Ty = L.Mn;
  else
    L.Ty.noalias() = S_inv_T_ * L.Mn;
  // rows over x = (z, y): the limits, then y_o (k rows: fixed to 0 in the posture stage)
  const int rows = L.rows(false);
  L.Cr.setZero();
  L.limitRows(f, ny, L.Cr, L.lr, L.ur);
  L.Cr.block(rows, k, k, k).setIdentity();
  // objective: eps * H / max|H| on z (about z*), w_o on y_o, 1 on y_p
  const double h_scale = std::max(f.H.cwiseAbs().maxCoeff(), 1e-300);
  L.Hr.setZero();
  L.Hr.topLeftCorner(k, k) = (kCostWeight / h_scale) * f.H;
  L.Hr.block(k, k, k, k).diagonal().setConstant(kObjectWeight);
  if (np > 0) L.Hr.bottomRightCorner(np, np).diagonal().setConstant(1.0);
  L.gr.setZero();
  L.gr.head(k).noalias() = -L.Hr.topLeftCorner(k, k) * f.z_opt;
  const double tol = settings_.limits.feasibility_tolerance;
  bool solved = false;
  const SmallQp* solved_qp = nullptr;
  for (int stage = (np > 0 ? 0 : 1); stage < 2 && !solved; ++stage) {
    const double bound = stage == 0 ? 0.0 : kInf;  // y_o fixed, then free
    L.lr.segment(rows, k).setConstant(-bound);
    L.ur.segment(rows, k).setConstant(bound);
    SmallQp& qp = stage == 0 ? L.qp_relax_posture : L.qp_relax;
    const SmallQp::Result result = qp.solve(L.Hr, L.gr, L.Cr, L.lr, L.ur);
    L.report.qp_solves += 1;
    L.report.qp_iterations += qp.iterations();
    solved_qp = &qp;
    const Eigen::VectorXd& x = qp.x();
    L.tau = f.tau_0;
    L.tau.noalias() += f.T * x.head(k);
    L.tau.noalias() += L.Ty * x.tail(ny);
    L.lambda = f.lambda_0;
    L.lambda.noalias() += f.V * x.head(k);
    L.lambda.noalias() += L.Ly * x.tail(ny);
    solved = result == SmallQp::Result::Solved &&
             limitViolation(L.tau, L.lambda, false, false) <= tol;
  }
  if (!solved) return false;
  const Eigen::VectorXd& x = solved_qp->x();
  family_.z = x.head(k);
  L.col.noalias() = L.N * x.tail(ny);
  a_des_ += L.col;
  ws_.task.a_des = a_des_;
  L.col.noalias() = L.N.leftCols(k) * x.segment(k, k);
  L.report.relax_object = L.col.norm();
  L.report.relax_posture = 0;
  if (np > 0) {
    L.col.noalias() = L.N.rightCols(np) * x.tail(np);
    L.report.relax_posture = L.col.norm();
  }
  ws_.inverse_dynamics.tau = L.tau;
  ws_.contact.lambda = L.lambda;
  ws_.contact.lambda_a = L.lambda.head(k);
  ws_.contact.lambda_b = L.lambda.tail(k);
  // after the change of a_des the family no longer describes the step
  family_ready_ = false;
  (void)s;
  (void)r;
  return true;
}

}  // namespace bimanual
