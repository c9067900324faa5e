#include "bimanual/costs.hpp"

#include <limits>

namespace bimanual {

ContactForceCost::ContactForceCost(int nv, int k, int nu) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  W_c.setConstant(nv, nv, nan);
  W_tau.setConstant(nu, nu, nan);
  b_tau.setConstant(nu, nan);
  tau0.setConstant(nu, nan);
  WlC.setConstant(2 * k, nv, nan);
  SWc.setConstant(nu, nv, nan);
  c.setConstant(nv, nan);
}

void computeContactForceCost(const HandJacobianQR& f,
                             const Eigen::Ref<const Eigen::MatrixXd>& W_lambda,
                             const Eigen::Ref<const Eigen::MatrixXd>& S,
                             const Eigen::Ref<const Eigen::MatrixXd>& M,
                             const Eigen::Ref<const Eigen::VectorXd>& h,
                             const Eigen::Ref<const Eigen::VectorXd>& a,
                             const Eigen::Ref<const Eigen::MatrixXd>& A, ContactForceCost& cost) {
  // W_lambda = I and S = I (the common cases) skip their products; the result is the same.
  if (W_lambda.isIdentity(0.0))
    cost.W_c.noalias() = f.C.transpose() * f.C;
  else {
    cost.WlC.noalias() = W_lambda * f.C;
    cost.W_c.noalias() = f.C.transpose() * cost.WlC;
  }
  if (S.rows() == S.cols() && S.isIdentity(0.0)) {
    cost.SWc = cost.W_c;
    cost.W_tau = cost.W_c;
  } else {
    cost.SWc.noalias() = S * cost.W_c;
    cost.W_tau.noalias() = cost.SWc * S.transpose();
  }
  cost.alpha = std::max(cost.W_tau.trace() / static_cast<double>(cost.W_tau.rows()), 1e-12);
  cost.W_tau.noalias() += cost.alpha * (A.transpose() * A);
  cost.c = h;
  cost.c.noalias() += M * a;
  cost.b_tau.noalias() = -cost.SWc * cost.c;
  cost.tau0 = -cost.b_tau;
}

}  // namespace bimanual
