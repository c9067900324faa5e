#pragma once
/// Motion-inducing and internal (squeeze) parts of the contact force, [Shahbazi] eq. (16):
/// lambda_m = (G_o^T)^# G_o^T lambda, lambda_s = (I - (G_o^T)^# G_o^T) lambda,
/// with the unweighted pseudo-inverse (G_o^T)^+ = G_o (G_o^T G_o)^-1. G_o^T lambda_s = 0:
/// the squeeze force produces no net wrench on the object.

#include <Eigen/Cholesky>
#include <Eigen/Core>

namespace bimanual {

struct ForceDecomposition {
  explicit ForceDecomposition(int k);
  Eigen::VectorXd lambda_m;  ///< (2k) motion-inducing part
  Eigen::VectorXd lambda_s;  ///< (2k) squeeze part
  Eigen::MatrixXd GtG;       ///< (k, k) G_o^T G_o
  Eigen::LLT<Eigen::MatrixXd> GtG_llt;  ///< its Cholesky (k other than 3 and 6 only)
  Eigen::VectorXd net;       ///< (k) G_o^T lambda (minus the wrench the hands apply on the object)
  Eigen::VectorXd y;         ///< (k) scratch
};

/// Eq. (16). Allocates nothing.
void computeForceDecomposition(const Eigen::Ref<const Eigen::MatrixXd>& G_o,
                               const Eigen::Ref<const Eigen::VectorXd>& lambda,
                               ForceDecomposition& fd);

}  // namespace bimanual
