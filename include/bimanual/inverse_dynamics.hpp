#pragma once
/// The analytic inverse-dynamics torque of [Shahbazi] eq. (10):
/// tau(W, tau0) = (P S^T)^# P (M_hat a_des + h_hat) + (I - (P S^T)^# P S^T) W^-1 tau0,
/// computed as tau = W^-1 tau0 + A^# (d - A W^-1 tau0), A = P S^T, d = P (M_hat a_des + h_hat),
/// A^# = W^-1 A^T (A W^-1 A^T)^-1 (A has full row rank nv - k).

#include <Eigen/Cholesky>
#include <Eigen/Core>

namespace bimanual {

struct InverseDynamics {
  InverseDynamics(int nv, int k, int nu);

  Eigen::LLT<Eigen::MatrixXd> W_llt;     ///< Cholesky of the weight W (nu, nu)
  Eigen::MatrixXd A;                     ///< (nv - k, nu) P S^T
  Eigen::VectorXd d;                     ///< (nv - k) P (M_hat a_des + h_hat)
  Eigen::MatrixXd Winv_At;               ///< (nu, nv - k) W^-1 A^T
  Eigen::MatrixXd gram;                  ///< (nv - k, nv - k) A W^-1 A^T
  Eigen::LLT<Eigen::MatrixXd> gram_llt;  ///< its Cholesky
  Eigen::VectorXd Winv_tau0;             ///< (nu) W^-1 tau0
  Eigen::VectorXd tau;                   ///< (nu) the torque of eq. (10)
  Eigen::VectorXd rhs;                   ///< (nv) scratch: M_hat a_des + h_hat
  Eigen::VectorXd r;                     ///< (nv - k) scratch
  /// Smallest and largest pivot of the last factorizeWeightedInverse: min L_ii^2, max gram_ii.
  double min_pivot = 0, max_pivot = 0;
};

/// A = P S^T (nv - k, nu); a copy of P when S is the identity. Allocates nothing.
void actuatedProjector(const Eigen::Ref<const Eigen::MatrixXd>& P,
                       const Eigen::Ref<const Eigen::MatrixXd>& S, Eigen::Ref<Eigen::MatrixXd> A);

/// Factorises A W^-1 A^T for the current P, S and the weight already in `id.W_llt`.
/// Throws SingularConfiguration if P S^T has rank below nv - k (the actuation cannot produce
/// every constraint-consistent motion). Allocates nothing on success.
void factorizeWeightedInverse(const Eigen::Ref<const Eigen::MatrixXd>& P,
                              const Eigen::Ref<const Eigen::MatrixXd>& S, double rank_tolerance,
                              InverseDynamics& id);
/// The same without exceptions: returns false when P S^T has rank below nv - k (pivots in
/// id.min_pivot, id.max_pivot). Allocates nothing.
bool tryFactorizeWeightedInverse(const Eigen::Ref<const Eigen::MatrixXd>& P,
                                 const Eigen::Ref<const Eigen::MatrixXd>& S,
                                 double rank_tolerance, InverseDynamics& id);

/// out = A^# y (nu) for y (nv - k), with the factorisation of factorizeWeightedInverse.
void applyWeightedInverse(InverseDynamics& id, const Eigen::Ref<const Eigen::VectorXd>& y,
                          Eigen::Ref<Eigen::VectorXd> out);

/// Eq. (10) into id.tau. Call factorizeWeightedInverse first. Allocates nothing.
void computeTorque(const Eigen::Ref<const Eigen::MatrixXd>& P,
                   const Eigen::Ref<const Eigen::MatrixXd>& M_hat,
                   const Eigen::Ref<const Eigen::VectorXd>& h_hat,
                   const Eigen::Ref<const Eigen::VectorXd>& a_des,
                   const Eigen::Ref<const Eigen::VectorXd>& tau0, InverseDynamics& id);

}  // namespace bimanual
