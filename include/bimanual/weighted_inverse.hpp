#pragma once
/// The W-weighted generalised inverse of [Shahbazi] eq. (10):
/// A^# = W^-1/2 (A W^-1/2)^+, with W symmetric positive definite.
/// For A of full row rank it equals W^-1 A^T (A W^-1 A^T)^-1, which the real-time path uses.

#include <Eigen/Core>

namespace bimanual {

/// Reference implementation, literally W^-1/2 (A W^-1/2)^+ with the symmetric square root and a
/// rank-revealing pseudo-inverse; valid for any A. Allocates (not for the control loop).
Eigen::MatrixXd weightedPseudoInverse(const Eigen::Ref<const Eigen::MatrixXd>& A,
                                      const Eigen::Ref<const Eigen::MatrixXd>& W);

/// Eq. (10) for any projector P (e.g. P_J or P_M of the footnote), through the reference
/// weighted inverse: tau = (P S^T)^# P (M_hat a + h_hat) + (I - (P S^T)^# P S^T) W^-1 tau0.
Eigen::VectorXd torqueWithProjector(const Eigen::Ref<const Eigen::MatrixXd>& P,
                                    const Eigen::Ref<const Eigen::MatrixXd>& S,
                                    const Eigen::Ref<const Eigen::MatrixXd>& M_hat,
                                    const Eigen::Ref<const Eigen::VectorXd>& h_hat,
                                    const Eigen::Ref<const Eigen::VectorXd>& a,
                                    const Eigen::Ref<const Eigen::MatrixXd>& W,
                                    const Eigen::Ref<const Eigen::VectorXd>& tau0);

}  // namespace bimanual
