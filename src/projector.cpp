#include "bimanual/projector.hpp"

#include "bimanual/errors.hpp"

#include <Eigen/Cholesky>

#include <limits>
#include <sstream>

namespace bimanual {

Projector::Projector(int nv, int k) : qr(nv, k) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  Q_hat.setConstant(nv, nv, nan);
  R_hat.setConstant(k, k, nan);
  P.setConstant(nv - k, nv, nan);
  householder_workspace.setZero(nv);
}

int qrDiagonalRank(const Eigen::Ref<const Eigen::MatrixXd>& QR, double rank_tolerance,
                   double& dmin, double& dmax) {
  const auto d = QR.diagonal().cwiseAbs();
  dmin = d.minCoeff();
  dmax = d.maxCoeff();
  const double threshold = rank_tolerance * std::max(1.0, dmax);
  int rank = 0;
  for (Eigen::Index i = 0; i < d.size(); ++i) rank += d[i] > threshold;  // NaN: not counted
  return rank;
}

bool tryComputeProjector(const Eigen::Ref<const Eigen::MatrixXd>& J_g, double rank_tolerance,
                         Projector& p) {
  const Eigen::Index k = J_g.rows();
  p.qr.compute(J_g.transpose());
  p.qr.householderQ().evalTo(p.Q_hat, p.householder_workspace);
  p.R_hat = p.qr.matrixQR().topRows(k).triangularView<Eigen::Upper>();
  p.rank = qrDiagonalRank(p.qr.matrixQR(), rank_tolerance, p.min_abs_diag_R,
                          p.max_abs_diag_R);
  if (p.rank < k) return false;
  p.P = p.Q_hat.rightCols(p.Q_hat.cols() - k).transpose();
  return true;
}

void computeProjector(const Eigen::Ref<const Eigen::MatrixXd>& J_g, double rank_tolerance,
                      Projector& p) {
  if (!tryComputeProjector(J_g, rank_tolerance, p)) {
    std::ostringstream msg;
    msg << "grasp Jacobian: smallest |diag(R)| = " << detail::fmt(p.min_abs_diag_R)
        << " <= rank_tolerance = " << detail::fmt(rank_tolerance) << " (J_g rank " << p.rank
        << " of " << J_g.rows()
        << "): the arms are at a singular configuration (stretched or aligned)";
    throw SingularConfiguration(msg.str());
  }
}

Eigen::MatrixXd projectorPseudoInverse(const Eigen::Ref<const Eigen::MatrixXd>& J_g) {
  const Eigen::Index nv = J_g.cols();
  const Eigen::MatrixXd pinv = J_g.completeOrthogonalDecomposition().pseudoInverse();
  return Eigen::MatrixXd::Identity(nv, nv) - pinv * J_g;
}

Eigen::MatrixXd projectorDynamicallyConsistent(const Eigen::Ref<const Eigen::MatrixXd>& J_g,
                                               const Eigen::Ref<const Eigen::MatrixXd>& M_hat) {
  const Eigen::Index nv = J_g.cols();
  const Eigen::LLT<Eigen::MatrixXd> M_llt(M_hat);
  const Eigen::MatrixXd Minv_JgT = M_llt.solve(J_g.transpose());            // (nv, k)
  const Eigen::MatrixXd Lambda_inv = J_g * Minv_JgT;                        // (k, k)
  const Eigen::MatrixXd JgMinv = Minv_JgT.transpose();                      // J_g M^-1 (k, nv)
  return Eigen::MatrixXd::Identity(nv, nv) - J_g.transpose() * Lambda_inv.llt().solve(JgMinv);
}

}  // namespace bimanual
