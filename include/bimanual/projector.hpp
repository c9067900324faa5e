#pragma once
/// The projector onto the constraint-consistent sub-manifold, [Shahbazi] eq. (11):
/// J_g^T = Q_hat [R_hat; 0], P_QR = S_u Q_hat^T (the last nv - k rows of Q_hat^T).
/// P J_g^T = 0, so P removes the contact force from eq. (8), giving eq. (9).

#include <Eigen/Core>
#include <Eigen/QR>

namespace bimanual {

struct Projector {
  Projector(int nv, int k);

  Eigen::HouseholderQR<Eigen::MatrixXd> qr;  ///< QR of J_g^T (nv x k)
  Eigen::MatrixXd Q_hat;  ///< (nv, nv) orthogonal
  Eigen::MatrixXd R_hat;  ///< (k, k) upper triangular
  Eigen::MatrixXd P;      ///< (nv - k, nv) P_QR = S_u Q_hat^T, orthonormal rows
  /// Smallest and largest |diag(R_hat)|: J_g has rank k iff the ratio is above the tolerance.
  double min_abs_diag_R = 0, max_abs_diag_R = 0;
  /// Numerical rank of J_g: the number of |diag(R_hat)| above the threshold (k on success).
  int rank = 0;
  Eigen::VectorXd householder_workspace;  ///< (nv)
};

/// QR of J_g^T and P_QR, eq. (11). Throws SingularConfiguration when
/// min |diag(R_hat)| <= rank_tolerance * max(1, max |diag(R_hat)|) (J_g rank below k: arms
/// stretched or aligned). Allocates nothing on success.
void computeProjector(const Eigen::Ref<const Eigen::MatrixXd>& J_g, double rank_tolerance,
                      Projector& p);
/// The same without exceptions: returns false (P left unset) when the rank test fails. This is
/// the library's one rank test, also used for [J_g; J_ob] (eq. 21) and [J_a; J_b] (eq. 14).
/// Allocates nothing.
bool tryComputeProjector(const Eigen::Ref<const Eigen::MatrixXd>& J_g, double rank_tolerance,
                         Projector& p);

/// The rank test on the diagonal of a QR's R (the upper triangle of `QR`, e.g.
/// HouseholderQR::matrixQR()): with d_i = |R_ii|, i < min(rows, cols), counts
/// d_i > rank_tolerance * max(1, max d). Returns that numerical rank, and min / max d in `dmin`,
/// `dmax`. A NaN pivot counts as rank-deficient. Allocates nothing.
int qrDiagonalRank(const Eigen::Ref<const Eigen::MatrixXd>& QR, double rank_tolerance,
                   double& dmin, double& dmax);

/// Alternative projectors of the footnote of section III-A (reference implementations; they
/// allocate): P_J = I - J_g^+ J_g and P_M = I - J_g^T (J_g M_hat^-1 J_g^T)^-1 J_g M_hat^-1.
Eigen::MatrixXd projectorPseudoInverse(const Eigen::Ref<const Eigen::MatrixXd>& J_g);
Eigen::MatrixXd projectorDynamicallyConsistent(const Eigen::Ref<const Eigen::MatrixXd>& J_g,
                                               const Eigen::Ref<const Eigen::MatrixXd>& M_hat);

}  // namespace bimanual
