#include "bimanual/structured_route.hpp"

#include "bimanual/projector.hpp"

#include <Eigen/Cholesky>
#include <Eigen/QR>

#include <cmath>
#include <limits>

namespace bimanual {

const char* toString(Route route) {
  return route == Route::Structured ? "Structured" : "Paper";
}

// --- Householder kernels ------------------------------------------------------------------------


namespace {
/// x <- H x for H = I - tau [1; v] [1; v]^T, v of length m, x of length m + 1 (raw storage).
inline void applyReflector(const double* v, Eigen::Index m, double tau, double* x) {
  if (tau == 0) return;
  double s0 = x[0], s1 = 0;
  Eigen::Index i = 0;
  for (; i + 1 < m; i += 2) {
    s0 += v[i] * x[i + 1];
    s1 += v[i + 1] * x[i + 2];
  }
  if (i < m) s0 += v[i] * x[i + 1];
  const double s = tau * (s0 + s1);
  x[0] -= s;
  for (i = 0; i < m; ++i) x[i + 1] -= s * v[i];
}
}  // namespace

void householderQrInPlace(Eigen::Ref<Eigen::MatrixXd> A, Eigen::Ref<Eigen::VectorXd> hcoeffs) {
  // Column j: x = A(j:, j) -> beta e_1 by H_j = I - tau v v^T, v = [1; x_tail / (x_0 - beta)],
  // beta = -sign(x_0) |x|, tau = (beta - x_0) / beta (Eigen's makeHouseholder), then H_j applied
  // to the columns right of j. Flops: 2 rows cols^2 - 2 cols^3 / 3.
  const Eigen::Index rows = A.rows(), cols = hcoeffs.size();
  for (Eigen::Index j = 0; j < cols; ++j) {
    const Eigen::Index m = rows - j - 1;
    auto tail = A.col(j).tail(m);
    const double x0 = A(j, j);
    const double tail_sq = tail.squaredNorm();
    double beta = x0, tau = 0;
    if (tail_sq <= std::numeric_limits<double>::min()) {
      tail.setZero();
    } else {
      beta = std::sqrt(x0 * x0 + tail_sq);
      if (x0 >= 0) beta = -beta;
      tail *= 1.0 / (x0 - beta);  // one division, not one per entry
      tau = (beta - x0) / beta;
    }
    A(j, j) = beta;
    hcoeffs[j] = tau;
    if (tau == 0) continue;
    // H_j on the columns right of j, column by column on raw storage (the sizes are small:
    // the per-call overhead of an expression is of the order of the arithmetic).
    const Eigen::Index stride = A.outerStride();
    for (Eigen::Index l = j + 1; l < cols; ++l)
      applyReflector(tail.data(), m, tau, A.data() + l * stride + j);
  }
}

void applyQTranspose(const Eigen::Ref<const Eigen::MatrixXd>& QR,
                     const Eigen::Ref<const Eigen::VectorXd>& hcoeffs, int count,
                     Eigen::Ref<Eigen::VectorXd> x) {
  const Eigen::Index rows = QR.rows(), stride = QR.outerStride();
  for (int j = 0; j < count; ++j)  // Q^T = H_{count-1} ... H_0
    applyReflector(QR.data() + j * stride + j + 1, rows - j - 1, hcoeffs[j], x.data() + j);
}

void applyQ(const Eigen::Ref<const Eigen::MatrixXd>& QR,
            const Eigen::Ref<const Eigen::VectorXd>& hcoeffs, int count,
            Eigen::Ref<Eigen::VectorXd> x) {
  const Eigen::Index rows = QR.rows(), stride = QR.outerStride();
  for (int j = count - 1; j >= 0; --j)
    applyReflector(QR.data() + j * stride + j + 1, rows - j - 1, hcoeffs[j], x.data() + j);
}

namespace {
/// Up to this order the solves take the reciprocals of the diagonal first: independent
/// divisions pipeline, while a division inside the substitution's dependency chain stalls it.
constexpr int kSmallSolve = 64;
}  // namespace

void solveUpperInPlace(const Eigen::Ref<const Eigen::MatrixXd>& QR, int n,
                       Eigen::Ref<Eigen::VectorXd> x) {
  const double* R = QR.data();
  const Eigen::Index ld = QR.outerStride();
  double* y = x.data();
  double inv[kSmallSolve];
  const bool small = n <= kSmallSolve;
  if (small)
    for (int i = 0; i < n; ++i) inv[i] = 1.0 / R[i + i * ld];
  for (int i = n - 1; i >= 0; --i) {
    const double yi = small ? y[i] * inv[i] : y[i] / R[i + i * ld];
    y[i] = yi;
    const double* col = R + i * ld;
    for (int r = 0; r < i; ++r) y[r] -= col[r] * yi;
  }
}

void solveUpperTransposeInPlace(const Eigen::Ref<const Eigen::MatrixXd>& QR, int n,
                                Eigen::Ref<Eigen::VectorXd> x) {
  const double* R = QR.data();
  const Eigen::Index ld = QR.outerStride();
  double* y = x.data();
  double inv[kSmallSolve];
  const bool small = n <= kSmallSolve;
  if (small)
    for (int i = 0; i < n; ++i) inv[i] = 1.0 / R[i + i * ld];
  for (int i = 0; i < n; ++i) {  // R^T is lower triangular: row i of R^T = column i of R
    const double* col = R + i * ld;
    double s = y[i];
    for (int r = 0; r < i; ++r) s -= col[r] * y[r];
    y[i] = small ? s * inv[i] : s / col[i];
  }
}

bool choleskyUpperInPlace(Eigen::Ref<Eigen::MatrixXd> A) {
  const Eigen::Index n = A.rows(), ld = A.outerStride();
  double* a = A.data();
  for (Eigen::Index j = 0; j < n; ++j) {
    double* cj = a + j * ld;  // column j: R(0:j, j) above the diagonal
    double d = cj[j];
    for (Eigen::Index i = 0; i < j; ++i) d -= cj[i] * cj[i];
    if (!(d > 0)) return false;
    const double rjj = std::sqrt(d), inv = 1.0 / rjj;
    cj[j] = rjj;
    for (Eigen::Index l = j + 1; l < n; ++l) {
      double* cl = a + l * ld;
      double s = cl[j];
      for (Eigen::Index i = 0; i < j; ++i) s -= cj[i] * cl[i];
      cl[j] = s * inv;
    }
  }
  return true;
}

// --- construction -------------------------------------------------------------------------------

bool makeStructuredSetup(const Eigen::Ref<const Eigen::MatrixXd>& S,
                         const Eigen::Ref<const Eigen::MatrixXd>& W_tau,
                         const Eigen::Ref<const Eigen::VectorXd>& tau0,
                         const Eigen::Ref<const Eigen::MatrixXd>& W_lambda, int k,
                         double rank_tolerance, StructuredSetup& setup) {
  setup = StructuredSetup{};
  const Eigen::Index nv = S.cols();
  if (S.rows() != nv) return false;
  // W' = S^-1 W S^-T and tau0' = S^-1 tau0: the torque cost in u = S^T tau.
  Eigen::MatrixXd Wp;
  Eigen::VectorXd tau0p;
  setup.S_identity = S.isIdentity(0.0);
  if (setup.S_identity) {
    Wp = W_tau;
    tau0p = tau0;
  } else {
    const Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(S);
    double dmin = 0, dmax = 0;
    if (qrDiagonalRank(qr.matrixQR(), rank_tolerance, dmin, dmax) < nv) return false;
    const Eigen::MatrixXd S_inv = qr.inverse();
    setup.S_inv_T = S_inv.transpose();
    Wp = S_inv * W_tau * setup.S_inv_T;
    Wp = 0.5 * (Wp + Wp.transpose()).eval();
    tau0p = S_inv * tau0;
  }
  if (Wp.isIdentity(0.0)) {
    setup.weight_kind = WeightKind::Identity;
    setup.t = tau0p;
  } else if (Wp.isDiagonal(0.0)) {
    if (!(Wp.diagonal().array() > 0).all()) return false;
    setup.weight_kind = WeightKind::Diagonal;
    setup.L_diag = Wp.diagonal().cwiseSqrt();
    setup.t = tau0p.cwiseQuotient(setup.L_diag);
  } else {
    const Eigen::LLT<Eigen::MatrixXd> llt(Wp);
    if (llt.info() != Eigen::Success) return false;
    setup.weight_kind = WeightKind::Full;
    setup.L_T = llt.matrixU();
    setup.t = llt.matrixL().solve(tau0p);
  }
  setup.tau0_zero = setup.t.isZero(0.0);
  setup.W_lambda_identity = W_lambda.isIdentity(0.0);
  if (!setup.W_lambda_identity) {
    const Eigen::LLT<Eigen::MatrixXd> llt(W_lambda);
    if (llt.info() != Eigen::Success) return false;
    setup.L_lambda_T = llt.matrixU();
  }
  (void)k;
  return true;
}

StructuredRoute::StructuredRoute(int nv, int k) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  KT.setConstant(nv, 2 * k, nan);
  KT_hcoeffs.setConstant(2 * k, nan);
  B.setConstant(nv, k, nan);
  B_hcoeffs.setConstant(k, nan);
  E.setConstant(2 * k, k, nan);
  E_hcoeffs.setConstant(k, nan);
  f.setConstant(2 * k, nan);
  Ma.setConstant(nv, nan);
  b.setConstant(nv, nan);
  w_o.setConstant(k, nan);
  c.setConstant(nv, nan);
  u.setConstant(nv, nan);
  kv.setConstant(k, nan);
  k2v.setConstant(2 * k, nan);
}

// --- the step -----------------------------------------------------------------------------------

bool factorTaskMatrix(const Eigen::Ref<const Eigen::MatrixXd>& J_g,
                      const Eigen::Ref<const Eigen::MatrixXd>& J_ob, double rank_tolerance,
                      StructuredRoute& r) {
  const Eigen::Index k = J_g.rows();
  r.KT.leftCols(k) = J_g.transpose();
  r.KT.rightCols(k) = J_ob.transpose();
  householderQrInPlace(r.KT, r.KT_hcoeffs);
  // Householder QR works column by column: its first k columns are the QR of J_g^T alone.
  r.Jg_rank = qrDiagonalRank(r.KT.topLeftCorner(k, k), rank_tolerance, r.Jg_min_abs_diag_R,
                             r.Jg_max_abs_diag_R);
  r.K_rank = qrDiagonalRank(r.KT, rank_tolerance, r.K_min_abs_diag_R, r.K_max_abs_diag_R);
  return r.Jg_rank == k;
}

bool factorWeightedGraspJacobian(const StructuredSetup& setup,
                                 const Eigen::Ref<const Eigen::MatrixXd>& J_g,
                                 double rank_tolerance, StructuredRoute& r) {
  const Eigen::Index k = J_g.rows();
  switch (setup.weight_kind) {
    case WeightKind::Identity:
      return r.Jg_rank == k;
    case WeightKind::Diagonal:
      r.B.noalias() = setup.L_diag.asDiagonal() * J_g.transpose();
      break;
    case WeightKind::Full:
      r.B.noalias() = setup.L_T * J_g.transpose();
      break;
  }
  householderQrInPlace(r.B, r.B_hcoeffs);
  r.B_rank = qrDiagonalRank(r.B, rank_tolerance, r.B_min_abs_diag_R, r.B_max_abs_diag_R);
  return r.B_rank == k;
}

void applyInverseActuation(const StructuredSetup& setup,
                           const Eigen::Ref<const Eigen::VectorXd>& u,
                           Eigen::Ref<Eigen::VectorXd> tau) {
  if (setup.S_identity)
    tau = u;
  else
    tau.noalias() = setup.S_inv_T * u;
}

void torqueCostOnFamily(const StructuredSetup& setup, const Eigen::Ref<const Eigen::MatrixXd>& QR,
                        const Eigen::Ref<const Eigen::VectorXd>& hcoeffs,
                        const Eigen::Ref<const Eigen::MatrixXd>& J_g,
                        const Eigen::Ref<const Eigen::VectorXd>& x, bool with_tau0,
                        Eigen::Ref<Eigen::VectorXd> c, Eigen::Ref<Eigen::VectorXd> lambda,
                        Eigen::Ref<Eigen::VectorXd> u, Eigen::Ref<Eigen::VectorXd> tau) {
  const int k = static_cast<int>(J_g.rows());
  // c = L'^T x - L'^-1 tau0': the right-hand side of the least squares (eq. 13 in u = S^T tau).
  switch (setup.weight_kind) {
    case WeightKind::Identity:
      c = x;
      break;
    case WeightKind::Diagonal:
      c = setup.L_diag.cwiseProduct(x);
      break;
    case WeightKind::Full:
      c.noalias() = setup.L_T.triangularView<Eigen::Upper>() * x;
      break;
  }
  if (with_tau0 && !setup.tau0_zero) c -= setup.t;
  // lambda = R^-1 (Q^T c)_(0:k).
  applyQTranspose(QR, hcoeffs, k, c);
  lambda = c.head(k);
  solveUpperInPlace(QR, k, lambda);
  // Eq. (8): S^T tau = x - J_g^T lambda.
  u = x;
  u.noalias() -= J_g.transpose() * lambda;
  applyInverseActuation(setup, u, tau);
}

namespace {
/// W_lambda = I with k known at compile time: the normal equations of the least squares,
/// (I + G_ab G_ab^T) lambda_a = G_ab g. E = [I; -G_ab^T] has singular values in
/// [1, (1 + |G_ab|^2)^(1/2)], so E^T E = I + G_ab G_ab^T has condition number at most
/// 1 + |G_ab|^2 (about 3 for grasp points 1 m apart), whatever the arms' configuration: its
/// Cholesky loses nothing to the squaring, unlike J_g W J_g^T. The "R" of the record is the
/// Cholesky factor (E^T E = R^T R, R upper), so the rank test reads the same diagonal.
template <int K>
bool contactForceNormalEquations(const Eigen::Ref<const Eigen::MatrixXd>& G_ab,
                                 const Eigen::Ref<const Eigen::MatrixXd>& G_ob_inv,
                                 const Eigen::Ref<const Eigen::VectorXd>& w_o,
                                 double rank_tolerance, StructuredRoute& r,
                                 Eigen::Ref<Eigen::VectorXd> lambda_a) {
  using MatK = Eigen::Matrix<double, K, K>;
  using VecK = Eigen::Matrix<double, K, 1>;
  const MatK Gab = G_ab, Gobi = G_ob_inv;
  const VecK g = -(Gobi.transpose() * VecK(w_o));  // lambda_b = -G_ab^T lambda_a + g, eq. (2)
  MatK N = Gab.lazyProduct(Gab.transpose());
  N.diagonal().array() += 1.0;
  const bool positive = choleskyUpperInPlace(N);
  r.E.topRows(K) = N.template triangularView<Eigen::Upper>();
  r.E.bottomRows(K).setZero();
  r.E_rank =
      positive ? qrDiagonalRank(r.E, rank_tolerance, r.E_min_abs_diag_R, r.E_max_abs_diag_R) : 0;
  if (r.E_rank < K) return false;
  lambda_a = Gab * g;
  solveUpperTransposeInPlace(r.E, K, lambda_a);
  solveUpperInPlace(r.E, K, lambda_a);
  return true;
}
}  // namespace

bool contactForceCostOnFamily(const StructuredSetup& setup,
                              const Eigen::Ref<const Eigen::MatrixXd>& G_ab,
                              const Eigen::Ref<const Eigen::MatrixXd>& G_ob_inv,
                              const Eigen::Ref<const Eigen::VectorXd>& w_o, double rank_tolerance,
                              StructuredRoute& r, Eigen::Ref<Eigen::VectorXd> lambda_a) {
  const Eigen::Index k = G_ab.rows();
  if (setup.W_lambda_identity && k == 6)
    return contactForceNormalEquations<6>(G_ab, G_ob_inv, w_o, rank_tolerance, r, lambda_a);
  if (setup.W_lambda_identity && k == 3)
    return contactForceNormalEquations<3>(G_ab, G_ob_inv, w_o, rank_tolerance, r, lambda_a);
  // g = -G_ob^-T w_o: lambda_b = -G_ab^T lambda_a + g, the object's eq. (2).
  r.kv.noalias() = -G_ob_inv.transpose() * w_o;
  if (setup.W_lambda_identity) {
    r.E.topRows(k).setIdentity();
    r.E.bottomRows(k) = -G_ab.transpose();
    r.f.head(k).setZero();
    r.f.tail(k) = r.kv;
  } else {
    // L^T E = L^T_(:, 0:k) - L^T_(:, k:2k) G_ab^T, L^T f = L^T_(:, k:2k) g.
    const Eigen::MatrixXd& LT = setup.L_lambda_T;
    r.E = LT.leftCols(k);
    r.E.noalias() -= LT.rightCols(k) * G_ab.transpose();
    r.f.noalias() = LT.rightCols(k) * r.kv;
  }
  householderQrInPlace(r.E, r.E_hcoeffs);
  r.E_rank = qrDiagonalRank(r.E, rank_tolerance, r.E_min_abs_diag_R, r.E_max_abs_diag_R);
  if (r.E_rank < k) return false;
  // min |E lambda + f|: lambda = -R^-1 (Q^T f)_(0:k).
  applyQTranspose(r.E, r.E_hcoeffs, static_cast<int>(k), r.f);
  lambda_a = -r.f.head(k);
  r.E.topLeftCorner(k, k).triangularView<Eigen::Upper>().solveInPlace(lambda_a);
  return true;
}

void contactForceFromTaskQr(const StructuredRoute& r, const Eigen::Ref<const Eigen::MatrixXd>& G_ab,
                            const Eigen::Ref<const Eigen::MatrixXd>& G_ob_inv,
                            Eigen::Ref<Eigen::VectorXd> y, Eigen::Ref<Eigen::VectorXd> lambda) {
  const Eigen::Index k = G_ab.rows(), k2 = 2 * k;
  applyQTranspose(r.KT, r.KT_hcoeffs, static_cast<int>(k2), y);
  auto mu = y.head(k2);
  solveUpperInPlace(r.KT, static_cast<int>(k2), y);
  lambda.head(k) = mu.head(k);
  lambda.tail(k).noalias() = G_ob_inv.transpose() * mu.tail(k);
  lambda.tail(k).noalias() -= G_ab.transpose() * mu.head(k);
}

}  // namespace bimanual
