#pragma once
/// The analytic inverse-dynamics torque of [Shahbazi] eq. (10):
/// tau(W, tau0) = (P S^T)^# P (M_hat a_des + h_hat) + (I - (P S^T)^# P S^T) W^-1 tau0,
/// computed as tau = W^-1 tau0 + A^# (d - A W^-1 tau0), A = P S^T, d = P (M_hat a_des + h_hat),
/// A^# = W^-1 A^T (A W^-1 A^T)^-1 (A has full row rank nv - k), A W^-1 A^T = R^T R from the QR
/// of L^-1 A^T (W = L L^T).

#include <Eigen/Cholesky>
#include <Eigen/Core>

namespace bimanual {

struct InverseDynamics {
  InverseDynamics(int nv, int k, int nu);

  Eigen::LLT<Eigen::MatrixXd> W_llt;     ///< Cholesky of the weight W = L L^T (nu, nu)
  Eigen::MatrixXd A;                     ///< (nv - k, nu) P S^T
  Eigen::VectorXd d;                     ///< (nv - k) P (M_hat a_des + h_hat)
  /// (nu, nv - k) L^-1 A^T, then its Householder QR in place: A W^-1 A^T = R^T R, so the rank
  /// test of P S^T is the diagonal of R (qrDiagonalRank) and no Gram matrix is factorised.
  Eigen::MatrixXd LinvAt;
  Eigen::VectorXd LinvAt_hcoeffs;        ///< (nv - k)
  Eigen::MatrixXd Winv_At;               ///< (nu, nv - k) W^-1 A^T
  Eigen::MatrixXd gram;                  ///< (nv - k, nv - k) A W^-1 A^T = R^T R (inspection)
  Eigen::VectorXd Winv_tau0;             ///< (nu) W^-1 tau0
  Eigen::VectorXd tau;                   ///< (nu) the torque of eq. (10)
  Eigen::VectorXd rhs;                   ///< (nv) scratch: M_hat a_des + h_hat
  Eigen::VectorXd r;                     ///< (nv - k) scratch
  /// Smallest and largest |diag(R)| of the QR of L^-1 A^T, and the numerical rank of P S^T
  /// (nv - k on success) by qrDiagonalRank.
  double min_pivot = 0, max_pivot = 0;
  int rank = 0;
};

/// (A W^-1 A^T)^-1 X in place, by the two triangular solves with R of id.LinvAt (R^T R X = X).
void solveGramInPlace(const InverseDynamics& id, Eigen::Ref<Eigen::MatrixXd> X);

/// A = P S^T (nv - k, nu); a copy of P when S is the identity. Allocates nothing.
void actuatedProjector(const Eigen::Ref<const Eigen::MatrixXd>& P,
                       const Eigen::Ref<const Eigen::MatrixXd>& S, Eigen::Ref<Eigen::MatrixXd> A);

/// Factorises A W^-1 A^T for the current P, S and the weight already in `id.W_llt`.
/// Throws SingularConfiguration if P S^T has rank below nv - k (the actuation cannot produce
/// every constraint-consistent motion). Allocates nothing on success.
void factorizeWeightedInverse(const Eigen::Ref<const Eigen::MatrixXd>& P,
                              const Eigen::Ref<const Eigen::MatrixXd>& S, double rank_tolerance,
                              InverseDynamics& id);
/// The same without exceptions: returns false when P S^T has rank below nv - k, by the diagonal
/// of the QR of L^-1 (P S^T)^T against the relative rank_tolerance (qrDiagonalRank; id.rank,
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
