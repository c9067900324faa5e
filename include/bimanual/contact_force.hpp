#pragma once
/// The contact forces that the object applies on the hands, computed analytically: a virtual
/// force sensor. [Shahbazi] eq. (12) for lambda_a, eq. (2) for lambda_b, and eq. (14) for the
/// stacked lambda from the arms' dynamics alone.

#include "bimanual/projector.hpp"

#include <Eigen/Core>
#include <Eigen/QR>

namespace bimanual {

/// QR of the stacked hand Jacobian, J^T = Q [R; 0] (nv x 2k), and C = R^-1 S_c Q^T (2k x nv):
/// lambda = C (M a + h - S^T tau), eq. (14).
struct HandJacobianQR {
  HandJacobianQR(int nv, int k);
  Eigen::HouseholderQR<Eigen::MatrixXd> qr;
  Eigen::MatrixXd Q;  ///< (nv, nv)
  Eigen::MatrixXd C;  ///< (2k, nv) R^-1 S_c Q^T
  Eigen::VectorXd householder_workspace;
  double min_abs_diag_R = 0, max_abs_diag_R = 0;  ///< of R in J^T = Q [R; 0]
  int rank = 0;  ///< numerical rank of J by qrDiagonalRank (2k on success)
};

/// Factorises J^T. Throws SingularConfiguration if J has rank below 2k (needs nv >= 2k).
void computeHandJacobianQR(const Eigen::Ref<const Eigen::MatrixXd>& J, double rank_tolerance,
                           HandJacobianQR& f);
/// The same without exceptions: returns false (C left unset) if nv < 2k or J has rank below 2k
/// by the test of qrDiagonalRank. Allocates nothing.
bool tryComputeHandJacobianQR(const Eigen::Ref<const Eigen::MatrixXd>& J, double rank_tolerance,
                              HandJacobianQR& f);

struct ContactForce {
  ContactForce(int nv, int k);
  Eigen::VectorXd lambda_a;  ///< (k) force and moment of the object on hand a, eq. (12)
  Eigen::VectorXd lambda_b;  ///< (k) on hand b, from eq. (2)
  Eigen::VectorXd lambda;    ///< (2k) [lambda_a; lambda_b]
  Eigen::VectorXd vdot_o;    ///< (k) object acceleration J_ob a + Jdot_ob v, eq. (5)
  Eigen::VectorXd residual;  ///< (nv) scratch: M_hat a + h_hat - S^T tau
  Eigen::VectorXd w;         ///< (k) scratch
};

/// Eq. (12): lambda_a = R_hat^-1 S_c Q_hat^T (M_hat a + h_hat - S^T tau), then eq. (2):
/// lambda_b = -G_ob^-T (G_oa^T lambda_a + M_o vdot_o + h_o). Allocates nothing.
void computeContactForce(const Projector& p, const Eigen::Ref<const Eigen::MatrixXd>& M_hat,
                         const Eigen::Ref<const Eigen::VectorXd>& h_hat,
                         const Eigen::Ref<const Eigen::MatrixXd>& S,
                         const Eigen::Ref<const Eigen::VectorXd>& a,
                         const Eigen::Ref<const Eigen::VectorXd>& tau,
                         const Eigen::Ref<const Eigen::MatrixXd>& G_oa,
                         const Eigen::Ref<const Eigen::MatrixXd>& G_ob_inv,
                         const Eigen::Ref<const Eigen::MatrixXd>& M_o,
                         const Eigen::Ref<const Eigen::VectorXd>& h_o,
                         const Eigen::Ref<const Eigen::MatrixXd>& J_ob,
                         const Eigen::Ref<const Eigen::VectorXd>& Jdot_ob_v, ContactForce& cf);

/// Eq. (14): lambda = C (M a + h - S^T tau), from the arms' own M, h and J: no object model.
/// Writes into `lambda` (2k); `scratch` is an nv vector.
void computeContactForceFromArms(const HandJacobianQR& f,
                                 const Eigen::Ref<const Eigen::MatrixXd>& M,
                                 const Eigen::Ref<const Eigen::VectorXd>& h,
                                 const Eigen::Ref<const Eigen::MatrixXd>& S,
                                 const Eigen::Ref<const Eigen::VectorXd>& a,
                                 const Eigen::Ref<const Eigen::VectorXd>& tau,
                                 Eigen::Ref<Eigen::VectorXd> scratch,
                                 Eigen::Ref<Eigen::VectorXd> lambda);

}  // namespace bimanual
