#pragma once
/// Costs that resolve the torque redundancy, [Shahbazi] section III-B.
///  - Torque cost (13), Theorem 1: min 1/2 tau^T W_tau tau + b_tau^T tau  <=>  W = W_tau,
///    tau0 = -b_tau in eq. (10).
///  - Contact-force cost: min 1/2 lambda^T W_lambda lambda with lambda = C (M a + h - S^T tau),
///    eq. (14), is the torque cost (15) with W_tau = S W_c S^T, b_tau = -S W_c (M a + h),
///    W_c = C^T W_lambda C.
/// W_c has rank 2k, so S W_c S^T is singular when nv > 2k (the paper's case nv = 2k is regular).
/// On the feasible set A tau = d of eq. (9) (A = P S^T), 1/2 tau^T (alpha A^T A) tau is the
/// constant alpha/2 |d|^2, so W = S W_c S^T + alpha A^T A has the same minimiser and is positive
/// definite whenever the cost is strictly convex on that set; we always add it (alpha =
/// trace(S W_c S^T) / nu). The minimiser is exactly the paper's where the paper's W is regular.

#include "bimanual/contact_force.hpp"

#include <Eigen/Core>

namespace bimanual {

enum class CostKind {
  Torque,        ///< 1/2 tau^T W_tau tau + b_tau^T tau, eq. (13)
  ContactForce,  ///< 1/2 lambda^T W_lambda lambda, eqs. (14)-(15)
};

struct ContactForceCost {
  ContactForceCost(int nv, int k, int nu);
  Eigen::MatrixXd W_c;     ///< (nv, nv) C^T W_lambda C
  Eigen::MatrixXd W_tau;   ///< (nu, nu) S W_c S^T + alpha A^T A
  Eigen::VectorXd b_tau;   ///< (nu) -S W_c (M a + h)
  Eigen::VectorXd tau0;    ///< (nu) -b_tau
  Eigen::MatrixXd WlC;     ///< (2k, nv) scratch W_lambda C
  Eigen::MatrixXd SWc;     ///< (nu, nv) scratch S W_c
  Eigen::VectorXd c;       ///< (nv) scratch M a + h
  double alpha = 0;
};

/// Eq. (15) plus the regularising alpha A^T A (A = P S^T (nv - k, nu)). Allocates nothing.
void computeContactForceCost(const HandJacobianQR& f,
                             const Eigen::Ref<const Eigen::MatrixXd>& W_lambda,
                             const Eigen::Ref<const Eigen::MatrixXd>& S,
                             const Eigen::Ref<const Eigen::MatrixXd>& M,
                             const Eigen::Ref<const Eigen::VectorXd>& h,
                             const Eigen::Ref<const Eigen::VectorXd>& a,
                             const Eigen::Ref<const Eigen::MatrixXd>& A, ContactForceCost& cost);

}  // namespace bimanual
