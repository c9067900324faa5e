// The limits of WholeBodyController: the contact conditions of every surface and point world
// contact and the torque bounds, as linear rows in the free torque coordinates z of
// tau = tau* + N z (N spans the null space of P S^T: these torques realise the same a_des, eq. 10),
// and the QP of the torque cost over z (SmallQp, eiquadprog).
#include "whole_body_limits.hpp"

#include "bimanual/structured_route.hpp"

#include <cmath>
#include <limits>

namespace bimanual {

namespace {
constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kTol = 1e-9;  // relative slack of a met limit

}  // namespace

WholeBodyController::Limits::Limits(int nv, int nc, int nu, int rows)
    : f(nu - (nv - nc)), qp(std::max(nu - (nv - nc), 1), rows) {
  const int r = nv - nc;
  AT.setZero(nu, r);
  hh.setZero(r);
  N.setZero(nu, f);
  StN.setZero(nv, f);
  D.setZero(nc, f);
  WN.setZero(nu, f);
  H.setZero(f, f);
  g.setZero(f);
  C.setZero(rows, f);
  lo.setZero(rows);
  up.setZero(rows);
  tau_star.setZero(nu);
  lambda_star.setZero(nc);
}

void WholeBodyController::LimitsDelete::operator()(Limits* p) const { delete p; }

bool WholeBodyController::limitsEnabled() const { return static_cast<bool>(limits_); }

double WholeBodyController::limitViolation() {
  double worst = 0;
  if (settings_.contact_limits) {
    contactConditions();
    // the margin in N; a normal force below its minimum is a violation too
    for (std::size_t j = 0; j < ws_.contacts.size(); ++j) {
      const WorldContactSpec& spec = system_->worldContacts()[j];
      if (spec.type == ContactType::Rigid) continue;
      const Eigen::Vector3d f =
          ws_.contacts[j].R.transpose() * ws_.lambda_c.segment<3>(offsets_[j]);
      worst = std::max(worst, settings_.min_normal_force - f.z());
    }
    worst = std::max(worst, -margin_.margin);
  }
  if (settings_.tau_max.size() > 0)
    worst = std::max(worst, (ws_.inverse_dynamics.tau.cwiseAbs() - settings_.tau_max).maxCoeff());
  return worst;
}

bool WholeBodyController::limitsQp() {
  const SystemModel& s = *system_;
  Limits& L = *limits_;
  InverseDynamics& id = ws_.inverse_dynamics;
  const Projector& p = ws_.projector;
  const int nc = s.constraintDimension();
  L.tau_star = id.tau;
  L.lambda_star = ws_.lambda_c;
  if (L.f > 0) {
    // N: the last nu - (nv - n_c) columns of Q in (P S^T)^T = Q [R; 0].
    const int r = static_cast<int>(L.hh.size());
    L.AT = id.A.transpose();
    householderQrInPlace(L.AT, L.hh);
    L.N.setZero();
    for (int c = 0; c < L.f; ++c) {
      L.N(r + c, c) = 1.0;
      applyQ(L.AT, L.hh, r, L.N.col(c));
    }
    // lambda_c(z) = lambda* - D z, D = R_hat^-1 Q1^T S^T N (eq. 12 for tau* + N z).
    L.StN.noalias() = s.actuation().transpose() * L.N;
    L.D.noalias() = p.Q_hat.leftCols(nc).transpose() * L.StN;
    p.R_hat.triangularView<Eigen::Upper>().solveInPlace(L.D);
    // cost 1/2 tau^T W tau - tau0^T tau on tau = tau* + N z
    L.WN.noalias() = settings_.W_tau * L.N;
    L.H.noalias() = L.N.transpose() * L.WN;
    L.g.noalias() = L.WN.transpose() * L.tau_star;
    L.g.noalias() -= L.N.transpose() * ws_.tau0;
  }
  // The rows: g_i^T lambda_c(z) <= u_i, i.e. -g_i^T D z <= u_i - g_i^T lambda*.
  int row = 0;
  auto addRow = [&](const Eigen::Ref<const Eigen::VectorXd>& gvec, int off, double bound) {
    // gvec over lambda_c.segment(off, gvec.size())
    const int n = static_cast<int>(gvec.size());
    L.C.row(row).noalias() = -(gvec.transpose() * L.D.middleRows(off, n));
    L.lo[row] = -kInf;
    L.up[row] = bound - gvec.dot(L.lambda_star.segment(off, n));
    ++row;
  };
  if (settings_.contact_limits && s.taskSpace() == TaskSpace::Spatial) {
    Eigen::Matrix<double, 6, 1> gv;
    for (std::size_t j = 0; j < ws_.contacts.size(); ++j) {
      const WorldContactSpec& spec = s.worldContacts()[j];
      if (spec.type == ContactType::Rigid) continue;
      const Eigen::Matrix3d& R = ws_.contacts[j].R;
      const Eigen::Vector3d ex = R.col(0), ey = R.col(1), ez = R.col(2);
      const double mu = spec.friction / std::sqrt(2.0);
      const int off = offsets_[j];
      addRow(-ez, off, -settings_.min_normal_force);  // f_n >= f_min
      for (const Eigen::Vector3d& e : {ex, ey}) {
        addRow(e - mu * ez, off, 0.0);   //  f_t <= mu' f_n
        addRow(-e - mu * ez, off, 0.0);  // -f_t <= mu' f_n
      }
      if (spec.type == ContactType::Surface) {
        // centre of pressure: |m_y| <= hx f_n, |m_x| <= hy f_n
        const double hx = spec.half_length_x, hy = spec.half_length_y;
        for (const auto& [e, h] : {std::pair{ey, hx}, std::pair{ex, hy}}) {
          for (const double sgn : {1.0, -1.0}) {
            gv.head<3>() = -h * ez;
            gv.tail<3>() = sgn * e;
            addRow(gv, off, 0.0);
          }
        }
      }
    }
  }
  const int nu = s.nu();
  const bool torque = settings_.tau_max.size() > 0;
  auto Cq = L.C.topRows(row + (torque ? nu : 0));
  auto lo = L.lo.head(row + (torque ? nu : 0)), up = L.up.head(row + (torque ? nu : 0));
  if (torque) {
    Cq.bottomRows(nu) = L.N;
    lo.tail(nu) = -settings_.tau_max - L.tau_star;
    up.tail(nu) = settings_.tau_max - L.tau_star;
  }
  if (L.f == 0) {  // no free torque: the analytic tau is the only one
    return (lo.array() <= kTol * (1 + lo.cwiseAbs().array())).all() &&
           (up.array() >= -kTol * (1 + up.cwiseAbs().array())).all();
  }
  const SmallQp::Result res = L.qp.solve(L.H, L.g, Cq, lo, up);
  if (res != SmallQp::Result::Solved) return false;
  id.tau = L.tau_star;
  id.tau.noalias() += L.N * L.qp.x();
  return true;
}

}  // namespace bimanual
