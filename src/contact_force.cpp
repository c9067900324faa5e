#include "bimanual/contact_force.hpp"

#include "bimanual/errors.hpp"
#include "bimanual/projector.hpp"

#include <limits>
#include <sstream>

namespace bimanual {

HandJacobianQR::HandJacobianQR(int nv, int k) : qr(nv, 2 * k) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  Q.setConstant(nv, nv, nan);
  C.setConstant(2 * k, nv, nan);
  householder_workspace.setZero(nv);
}

bool tryComputeHandJacobianQR(const Eigen::Ref<const Eigen::MatrixXd>& J, double rank_tolerance,
                              HandJacobianQR& f) {
  const Eigen::Index k2 = J.rows();
  if (J.cols() < k2) {
    f.rank = static_cast<int>(J.cols());
    f.min_abs_diag_R = f.max_abs_diag_R = 0;
    return false;
  }
  f.qr.compute(J.transpose());
  f.rank = qrDiagonalRank(f.qr.matrixQR(), rank_tolerance, f.min_abs_diag_R, f.max_abs_diag_R);
  if (f.rank < k2) return false;
  const auto R = f.qr.matrixQR().topRows(k2).triangularView<Eigen::Upper>();
  f.qr.householderQ().evalTo(f.Q, f.householder_workspace);
  f.C = f.Q.leftCols(k2).transpose();
  R.solveInPlace(f.C);
  return true;
}

void computeHandJacobianQR(const Eigen::Ref<const Eigen::MatrixXd>& J, double rank_tolerance,
                           HandJacobianQR& f) {
  const Eigen::Index k2 = J.rows();
  if (J.cols() < k2) {
    std::ostringstream msg;
    msg << "J: eq. (14) needs nv >= 2k to solve the arms' dynamics for lambda; got nv = "
        << J.cols() << " < 2k = " << k2;
    throw SingularConfiguration(msg.str());
  }
  if (!tryComputeHandJacobianQR(J, rank_tolerance, f)) {
    std::ostringstream msg;
    msg << "hand Jacobian J = [J_a; J_b]: smallest |diag(R)| = " << detail::fmt(f.min_abs_diag_R)
        << " <= rank_tolerance = " << detail::fmt(rank_tolerance)
        << ": a hand is at a singular configuration, eq. (14) has no unique solution";
    throw SingularConfiguration(msg.str());
  }
}

ContactForce::ContactForce(int nv, int k) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  lambda_a.setConstant(k, nan);
  lambda_b.setConstant(k, nan);
  lambda.setConstant(2 * k, nan);
  vdot_o.setConstant(k, nan);
  residual.setConstant(nv, nan);
  w.setConstant(k, nan);
}

void computeContactForce(const Projector& p, const Eigen::Ref<const Eigen::MatrixXd>& M_hat,
                         const Eigen::Ref<const Eigen::VectorXd>& h_hat,
                         const Eigen::Ref<const Eigen::MatrixXd>& S,
                         const Eigen::Ref<const Eigen::VectorXd>& a,
                         const Eigen::Ref<const Eigen::VectorXd>& tau,
                         const Eigen::Ref<const Eigen::MatrixXd>& G_oa,
                         const Eigen::Ref<const Eigen::MatrixXd>& G_ob_inv,
                         const Eigen::Ref<const Eigen::MatrixXd>& M_o,
                         const Eigen::Ref<const Eigen::VectorXd>& h_o,
                         const Eigen::Ref<const Eigen::MatrixXd>& J_ob,
                         const Eigen::Ref<const Eigen::VectorXd>& Jdot_ob_v, ContactForce& cf) {
  const Eigen::Index k = cf.lambda_a.size();
  cf.residual = h_hat;
  cf.residual.noalias() += M_hat * a;
  cf.residual.noalias() -= S.transpose() * tau;
  // S_c Q_hat^T x = first k entries of Q_hat^T x.
  cf.lambda_a.noalias() = p.Q_hat.leftCols(k).transpose() * cf.residual;
  p.R_hat.triangularView<Eigen::Upper>().solveInPlace(cf.lambda_a);
  // Eq. (2) with eq. (5): the object's Newton-Euler equation gives lambda_b.
  cf.vdot_o = Jdot_ob_v;
  cf.vdot_o.noalias() += J_ob * a;
  cf.w = h_o;
  cf.w.noalias() += M_o * cf.vdot_o;
  cf.w.noalias() += G_oa.transpose() * cf.lambda_a;
  cf.lambda_b.noalias() = -G_ob_inv.transpose() * cf.w;
  cf.lambda.head(k) = cf.lambda_a;
  cf.lambda.tail(k) = cf.lambda_b;
}

void computeContactForceFromArms(const HandJacobianQR& f,
                                 const Eigen::Ref<const Eigen::MatrixXd>& M,
                                 const Eigen::Ref<const Eigen::VectorXd>& h,
                                 const Eigen::Ref<const Eigen::MatrixXd>& S,
                                 const Eigen::Ref<const Eigen::VectorXd>& a,
                                 const Eigen::Ref<const Eigen::VectorXd>& tau,
                                 Eigen::Ref<Eigen::VectorXd> scratch,
                                 Eigen::Ref<Eigen::VectorXd> lambda) {
  scratch = h;
  scratch.noalias() += M * a;
  scratch.noalias() -= S.transpose() * tau;
  lambda.noalias() = f.C * scratch;
}

}  // namespace bimanual
