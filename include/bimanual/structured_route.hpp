#pragma once
/// The k-dimensional ("structured") route to the torque of [Shahbazi] eqs. (10), (13)-(15), for a
/// square invertible actuation matrix S. It computes the same tau, lambda and a_des as the
/// paper's route (projector.hpp, inverse_dynamics.hpp, costs.hpp), with O(nv^2 + nv k^2) work
/// after the Pinocchio terms and no nv x nv matrix beyond Pinocchio's M.
///
/// Eq. (8), M_hat a + h_hat = S^T tau + J_g^T lambda_a, says that the torques realising a
/// constraint-consistent acceleration a are exactly
///   S^T tau = b - J_g^T lambda_a,   b = M_hat a + h_hat,   for any lambda_a in R^k,
/// and that lambda_a is then the contact force of eq. (12) (the paper's feasible set A tau = d,
/// A = P S^T, is this family: null(P) = range(J_g^T)). With u = S^T tau the torque cost (13)
/// reads 1/2 u^T W' u - tau0'^T u, W' = S^-1 W S^-T, tau0' = S^-1 tau0, and its minimiser is the
/// least-squares problem
///   lambda_a = argmin | L'^T J_g^T lambda - (L'^T b - L'^-1 tau0') |,   W' = L' L'^T,
/// solved through a Householder QR of L'^T J_g^T (of J_g^T when W' = I), not a Cholesky of
/// J_g W' J_g^T, which squares the condition number. The contact-force cost (14) needs no W_c:
/// on the family, eq. (14) gives lambda = [lambda_a; lambda_b] with the object's equation (2),
///   lambda_b = -G_ob^-T (G_oa^T lambda_a + w_o),   w_o = M_o (J_ob a + Jdot_ob v) + h_o,
/// so lambda is affine in lambda_a, lambda = E lambda_a + f, E = [I; -G_ab^T], f = [0; -G_ob^-T w_o],
/// and the optimum is the k-dimensional least squares min |L_lambda^T (E lambda_a + f)|,
/// W_lambda = L_lambda L_lambda^T (no alpha A^T A regularisation: E has full column rank). For
/// W_lambda = I it is solved by its normal equations (I + G_ab G_ab^T) lambda_a = G_ab g, whose
/// condition number is bounded by the grasp geometry alone (1 + |G_ab|^2); otherwise by a QR.
///
/// Eq. (21) factors K = [J_g; J_ob] (2k x nv) as K^T = Q [R; 0] (Householder vectors kept, Q never
/// formed); the first k columns of that QR are the QR of J_g^T, reused for the torque cost when
/// W' = I, and K = T J with T = [[I, -G_ab], [0, G_ob^-1]] makes the QR of K^T also solve eq. (14)
/// for the model-free controller. M_hat a and h_hat come from M a and k-sized products:
/// b = M a + h + J_ob^T w_o, since M_hat = M + J_ob^T M_o J_ob and
/// h_hat = h + J_ob^T (h_o + M_o Jdot_ob v) (eq. 8).
///
/// An underactuated S (nu < nv, e.g. a floating base) has no such family: the paper's route stays.

#include <Eigen/Core>

namespace bimanual {

/// Which route a controller computes eqs. (10)-(15) by.
enum class Route {
  Structured,  ///< the k-dimensional route of this file (S square and invertible)
  Paper,       ///< the paper's projector route, eqs. (10)-(12), (15): the reference
};

/// "Structured" or "Paper".
const char* toString(Route route);

/// Householder QR in place of the leading `cols` columns of A (rows >= cols), as
/// Eigen::HouseholderQR stores it: R on and above the diagonal, the essential parts of the
/// Householder vectors below it, their coefficients in `hcoeffs` (H_j = I - hcoeffs_j v_j v_j^T,
/// v_j = [1; A(j+1:, j)]). Allocates nothing.
void householderQrInPlace(Eigen::Ref<Eigen::MatrixXd> A, Eigen::Ref<Eigen::VectorXd> hcoeffs);
/// x <- Q^T x with the first `count` reflectors of such a QR (Q = H_0 ... H_{count-1}).
void applyQTranspose(const Eigen::Ref<const Eigen::MatrixXd>& QR,
                     const Eigen::Ref<const Eigen::VectorXd>& hcoeffs, int count,
                     Eigen::Ref<Eigen::VectorXd> x);
/// x <- Q x with the first `count` reflectors.
void applyQ(const Eigen::Ref<const Eigen::MatrixXd>& QR,
            const Eigen::Ref<const Eigen::VectorXd>& hcoeffs, int count,
            Eigen::Ref<Eigen::VectorXd> x);

/// x(0:n) <- R^-1 x(0:n) and x(0:n) <- R^-T x(0:n) for the upper triangle R of the leading n x n
/// block of `QR` (back and forward substitution on raw storage). Allocate nothing.
void solveUpperInPlace(const Eigen::Ref<const Eigen::MatrixXd>& QR, int n,
                       Eigen::Ref<Eigen::VectorXd> x);
void solveUpperTransposeInPlace(const Eigen::Ref<const Eigen::MatrixXd>& QR, int n,
                                Eigen::Ref<Eigen::VectorXd> x);

/// Cholesky A = R^T R of a small symmetric matrix in place: R in the upper triangle (the lower
/// one is left as it was). Returns false when a pivot is not positive (or NaN). On raw storage:
/// Eigen's LLT runs blocked dynamic-size kernels even on fixed-size matrices, slow at k = 6.
/// Allocates nothing.
bool choleskyUpperInPlace(Eigen::Ref<Eigen::MatrixXd> A);

/// How the torque weight of the structured route, W' = S^-1 W S^-T, is applied.
enum class WeightKind {
  Identity,  ///< W' = I: the QR of J_g^T inside the QR of K^T is reused
  Diagonal,  ///< W' diagonal: L'^T J_g^T is a row scaling, O(nv k)
  Full,      ///< a full SPD W': L'^T J_g^T costs nv^2 k / 2
};

/// The constant part of the structured route, set once at the controller's construction from
/// S, W_tau, b_tau (tau0 = -b_tau) and W_lambda.
struct StructuredSetup {
  bool S_identity = true;
  Eigen::MatrixXd S_inv_T;   ///< (nv, nv) S^-T (empty when S = I)
  WeightKind weight_kind = WeightKind::Identity;
  Eigen::VectorXd L_diag;    ///< (nv) diagonal of L' (WeightKind::Diagonal)
  Eigen::MatrixXd L_T;       ///< (nv, nv) L'^T, upper triangular (WeightKind::Full)
  /// (nv) L'^-1 tau0' (tau0' = S^-1 tau0): the constant part of the least-squares right-hand side.
  Eigen::VectorXd t;
  bool tau0_zero = true;
  bool W_lambda_identity = true;
  Eigen::MatrixXd L_lambda_T;  ///< (2k, 2k) L_lambda^T, upper triangular (W_lambda = L L^T)
};

/// Sets `setup` for S (nu x nv), W_tau (nu x nu, SPD), tau0 (nu) and W_lambda (2k x 2k, SPD).
/// Returns false, and leaves `setup` unusable, when S is not square or not invertible by the
/// library's rank test (qrDiagonalRank on a column-pivoted QR of S against rank_tolerance).
/// Allocates (construction time).
bool makeStructuredSetup(const Eigen::Ref<const Eigen::MatrixXd>& S,
                         const Eigen::Ref<const Eigen::MatrixXd>& W_tau,
                         const Eigen::Ref<const Eigen::VectorXd>& tau0,
                         const Eigen::Ref<const Eigen::MatrixXd>& W_lambda, int k,
                         double rank_tolerance, StructuredSetup& setup);

/// The per-step buffers of the structured route.
struct StructuredRoute {
  StructuredRoute(int nv, int k);
  /// (nv, 2k) K^T = [J_g^T, J_ob^T], then its Householder QR in place (eq. 21).
  Eigen::MatrixXd KT;
  Eigen::VectorXd KT_hcoeffs;  ///< (2k)
  /// Smallest and largest |diag(R)| of the first k columns (J_g^T, eq. 11) and of all 2k (K^T).
  double Jg_min_abs_diag_R = 0, Jg_max_abs_diag_R = 0;
  int Jg_rank = 0;
  double K_min_abs_diag_R = 0, K_max_abs_diag_R = 0;
  int K_rank = 0;
  /// (nv, k) QR of L'^T J_g^T (WeightKind Diagonal and Full), its coefficients and its rank test.
  Eigen::MatrixXd B;
  Eigen::VectorXd B_hcoeffs;
  double B_min_abs_diag_R = 0, B_max_abs_diag_R = 0;
  int B_rank = 0;
  /// (2k, k) QR of L_lambda^T E for the contact-force cost, its coefficients and rank test (for
  /// W_lambda = I and k = 3, 6: the Cholesky factor R of E^T E = R^T R on top, zeros below).
  Eigen::MatrixXd E;
  Eigen::VectorXd E_hcoeffs;
  double E_min_abs_diag_R = 0, E_max_abs_diag_R = 0;
  int E_rank = 0;
  Eigen::VectorXd f;         ///< (2k) L_lambda^T f, then the least-squares residual
  Eigen::VectorXd Ma;        ///< (nv) M a
  Eigen::VectorXd b;         ///< (nv) b = M_hat a + h_hat
  Eigen::VectorXd w_o;       ///< (k) M_o vdot_o + h_o: the object's inertial and bias wrench
  Eigen::VectorXd c;         ///< (nv) least-squares right-hand side, then Q^T of it
  Eigen::VectorXd u;         ///< (nv) S^T tau = b - J_g^T lambda_a
  Eigen::VectorXd kv;        ///< (k) scratch
  Eigen::VectorXd k2v;       ///< (2k) scratch
};

/// The QR of K^T = [J_g; J_ob]^T in route.KT, and the rank tests of its first k columns (J_g,
/// eq. 11) and of all 2k (K, eq. 21) by qrDiagonalRank. Returns true when J_g has rank k (the
/// rank of K is in route.K_rank, tested by the caller at eq. (21)). Allocates nothing.
bool factorTaskMatrix(const Eigen::Ref<const Eigen::MatrixXd>& J_g,
                      const Eigen::Ref<const Eigen::MatrixXd>& J_ob, double rank_tolerance,
                      StructuredRoute& route);

/// The weighted grasp factor of the torque cost for this step: nothing for WeightKind::Identity
/// (the first k columns of route.KT are the QR of J_g^T), else the QR of L'^T J_g^T into route.B.
/// Returns false when L'^T J_g^T has rank below k (route.B_rank). Allocates nothing.
bool factorWeightedGraspJacobian(const StructuredSetup& setup,
                                 const Eigen::Ref<const Eigen::MatrixXd>& J_g,
                                 double rank_tolerance, StructuredRoute& route);

/// The torque cost (13) on the family S^T tau = x - J_g^T lambda, for a given x (nv):
/// lambda = argmin |L'^T J_g^T lambda - (L'^T x - t)|, with t = setup.t when `with_tau0`, else 0;
/// then u = x - J_g^T lambda and tau = S^-T u. `factor` is the weighted grasp factor (of this or,
/// for the model-free estimate, the previous step): `QR` (nv x k) and `hcoeffs` (k), the first k
/// columns of route.KT for WeightKind::Identity, else route.B. `c` (nv) is scratch. Allocates
/// nothing.
void torqueCostOnFamily(const StructuredSetup& setup, const Eigen::Ref<const Eigen::MatrixXd>& QR,
                        const Eigen::Ref<const Eigen::VectorXd>& hcoeffs,
                        const Eigen::Ref<const Eigen::MatrixXd>& J_g,
                        const Eigen::Ref<const Eigen::VectorXd>& x, bool with_tau0,
                        Eigen::Ref<Eigen::VectorXd> c, Eigen::Ref<Eigen::VectorXd> lambda,
                        Eigen::Ref<Eigen::VectorXd> u, Eigen::Ref<Eigen::VectorXd> tau);

/// The contact-force cost (14) on the family: lambda_a = argmin |L_lambda^T (E lambda_a + f)|,
/// E = [I; -G_ab^T], f = [0; -G_ob^-T w_o], with G_ab = G_oa G_ob^-1. Returns false when the
/// least-squares matrix L_lambda^T E has rank below k (route.E_rank: W_lambda not positive
/// definite in effect). Allocates nothing.
bool contactForceCostOnFamily(const StructuredSetup& setup,
                              const Eigen::Ref<const Eigen::MatrixXd>& G_ab,
                              const Eigen::Ref<const Eigen::MatrixXd>& G_ob_inv,
                              const Eigen::Ref<const Eigen::VectorXd>& w_o, double rank_tolerance,
                              StructuredRoute& route, Eigen::Ref<Eigen::VectorXd> lambda_a);

/// tau = S^-T u (a copy when S = I). Allocates nothing.
void applyInverseActuation(const StructuredSetup& setup, const Eigen::Ref<const Eigen::VectorXd>& u,
                           Eigen::Ref<Eigen::VectorXd> tau);

/// Eq. (14) through the QR of K^T: the least-squares solution of J^T lambda = y is
/// lambda = T^T mu with mu = R_K^-1 (Q_K^T y)_(0:2k), T^T = [[I, 0], [-G_ab^T, G_ob^-T]]:
/// lambda_a = mu_a, lambda_b = -G_ab^T mu_a + G_ob^-T mu_b. `y` is overwritten. Allocates nothing.
void contactForceFromTaskQr(const StructuredRoute& route,
                            const Eigen::Ref<const Eigen::MatrixXd>& G_ab,
                            const Eigen::Ref<const Eigen::MatrixXd>& G_ob_inv,
                            Eigen::Ref<Eigen::VectorXd> y, Eigen::Ref<Eigen::VectorXd> lambda);

}  // namespace bimanual
