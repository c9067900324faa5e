#include "bimanual/weighted_inverse.hpp"

#include <Eigen/Eigenvalues>
#include <Eigen/QR>

namespace bimanual {

Eigen::MatrixXd weightedPseudoInverse(const Eigen::Ref<const Eigen::MatrixXd>& A,
                                      const Eigen::Ref<const Eigen::MatrixXd>& W) {
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(W);
  const Eigen::MatrixXd W_inv_sqrt = es.operatorInverseSqrt();
  const Eigen::MatrixXd AW = A * W_inv_sqrt;
  // Rank decisions relative to the largest pivot. The threshold must be set before compute():
  // the decomposition fixes its rank there (Eigen's default, ~1e-15, keeps roundoff pivots of a
  // rank-deficient A such as P_J S^T and inverts them).
  Eigen::CompleteOrthogonalDecomposition<Eigen::MatrixXd> cod(AW.rows(), AW.cols());
  cod.setThreshold(1e-10);
  cod.compute(AW);
  return W_inv_sqrt * cod.pseudoInverse();
}

Eigen::VectorXd torqueWithProjector(const Eigen::Ref<const Eigen::MatrixXd>& P,
                                    const Eigen::Ref<const Eigen::MatrixXd>& S,
                                    const Eigen::Ref<const Eigen::MatrixXd>& M_hat,
                                    const Eigen::Ref<const Eigen::VectorXd>& h_hat,
                                    const Eigen::Ref<const Eigen::VectorXd>& a,
                                    const Eigen::Ref<const Eigen::MatrixXd>& W,
                                    const Eigen::Ref<const Eigen::VectorXd>& tau0) {
  const Eigen::MatrixXd PSt = P * S.transpose();
  const Eigen::MatrixXd PSt_sharp = weightedPseudoInverse(PSt, W);
  const Eigen::Index nu = S.rows();
  const Eigen::VectorXd Winv_tau0 = W.llt().solve(tau0);
  return PSt_sharp * (P * (M_hat * a + h_hat)) +
         (Eigen::MatrixXd::Identity(nu, nu) - PSt_sharp * PSt) * Winv_tau0;
}

}  // namespace bimanual
