#include "bimanual/force_decomposition.hpp"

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

void computeForceDecomposition(const Eigen::Ref<const Eigen::MatrixXd>& G_o,
                               const Eigen::Ref<const Eigen::VectorXd>& lambda,
                               ForceDecomposition& fd) {
  // G_o = [G_oa; G_ob] with unit-triangular blocks: G_o^T G_o is always positive definite.
  fd.GtG.noalias() = G_o.transpose() * G_o;
  fd.GtG_llt.compute(fd.GtG);
  fd.net.noalias() = G_o.transpose() * lambda;
  fd.y = fd.net;
  fd.GtG_llt.solveInPlace(fd.y);
  fd.lambda_m.noalias() = G_o * fd.y;
  fd.lambda_s = lambda - fd.lambda_m;
}

}  // namespace bimanual
