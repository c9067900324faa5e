#include "bimanual/force_decomposition.hpp"

#include "bimanual/structured_route.hpp"

#include <limits>

namespace bimanual {

ForceDecomposition::ForceDecomposition(int k) : GtG_llt(k) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  lambda_m.setConstant(2 * k, nan);
  lambda_s.setConstant(2 * k, nan);
  GtG.setConstant(k, k, nan);
  net.setConstant(k, nan);
  y.setConstant(k, nan);
}

namespace {
/// Eq. (16) with the task dimension K known at compile time (3 planar, 6 spatial): the k x k
/// Gram matrix and its Cholesky in fixed-size storage.
template <int K>
void decomposeFixed(const Eigen::Ref<const Eigen::MatrixXd>& G_o,
                    const Eigen::Ref<const Eigen::VectorXd>& lambda, ForceDecomposition& fd) {
  using MatG = Eigen::Matrix<double, 2 * K, K>;
  using VecK = Eigen::Matrix<double, K, 1>;
  const MatG G = G_o;
  const Eigen::Matrix<double, 2 * K, 1> l = lambda;
  const Eigen::Matrix<double, K, K> GtG = G.transpose().lazyProduct(G);  // no GEMM kernel
  const VecK net = G.transpose() * l;
  Eigen::Matrix<double, K, K> R = GtG;
  choleskyUpperInPlace(R);  // G_o^T G_o = R^T R (positive definite, see below)
  VecK y = net;
  R.template triangularView<Eigen::Upper>().transpose().solveInPlace(y);
  R.template triangularView<Eigen::Upper>().solveInPlace(y);
  fd.GtG = GtG;
  fd.net = net;
  fd.y = y;
  fd.lambda_m.noalias() = G * y;
  fd.lambda_s = lambda - fd.lambda_m;
}
}  // namespace

void computeForceDecomposition(const Eigen::Ref<const Eigen::MatrixXd>& G_o,
                               const Eigen::Ref<const Eigen::VectorXd>& lambda,
                               ForceDecomposition& fd) {
  // G_o = [G_oa; G_ob] with unit-triangular blocks: G_o^T G_o is always positive definite.
  if (G_o.cols() == 6) return decomposeFixed<6>(G_o, lambda, fd);
  if (G_o.cols() == 3) return decomposeFixed<3>(G_o, lambda, fd);
  fd.GtG.noalias() = G_o.transpose() * G_o;
  fd.GtG_llt.compute(fd.GtG);
  fd.net.noalias() = G_o.transpose() * lambda;
  fd.y = fd.net;
  fd.GtG_llt.solveInPlace(fd.y);
  fd.lambda_m.noalias() = G_o * fd.y;
  fd.lambda_s = lambda - fd.lambda_m;
}

}  // namespace bimanual
