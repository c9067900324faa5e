// The only translation unit that includes eiquadprog (see small_qp.hpp).
#include "bimanual/small_qp.hpp"

#include "bimanual/errors.hpp"

#include <eiquadprog/eiquadprog-fast.hpp>

#include <Eigen/Cholesky>
#include <Eigen/QR>

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

namespace bimanual {

namespace eq = eiquadprog::solvers;

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

bool allFinite(const Eigen::Ref<const Eigen::MatrixXd>& X) {
  for (Eigen::Index j = 0; j < X.cols(); ++j)
    for (Eigen::Index i = 0; i < X.rows(); ++i)
      if (!std::isfinite(X(i, j))) return false;
  return true;
}

}  // namespace

struct SmallQp::Impl {
  Impl(int n_, int n_in_) {
    resize(n_, n_in_);
    resizePattern(0, 2 * n_in_);
    solver.reset(n_, 0, 2 * n_in_);
  }

  /// Buffers of the problem's sizes (allocates).
  void resize(int n_, int n_in_) {
    n = n_;
    n_in = n_in_;
    H.resize(n, n);
    g.resize(n);
    x_solver.resize(n);
    Hx.resize(n);
    r.resize(n);
    x = Eigen::VectorXd::Constant(n, kNaN);
    z = Eigen::VectorXd::Zero(n_in);
    Cx.resize(n_in);
    row_norm.resize(n_in);
    lo.resize(n_in);
    hi.resize(n_in);
    skip.resize(n_in);
    llt = Eigen::LLT<Eigen::MatrixXd>(n);
  }

  /// Buffers of the solver's rows: n_eq equalities, n_ci one-sided inequalities (allocates).
  void resizePattern(int n_eq_, int n_ci_) {
    n_eq = n_eq_;
    n_ci = n_ci_;
    CE.resize(n_eq, n);
    ce0.resize(n_eq);
    ce_row.resize(n_eq);
    CI.resize(n_ci, n);
    ci0.resize(n_ci);
    ci_row.resize(n_ci);
    ci_sign.resize(n_ci);
  }

  int n = 0, n_in = 0, n_eq = 0, n_ci = 0;
  eq::EiquadprogFast solver;
  // The problem as handed to eiquadprog: min 1/2 x^T H x + g^T x, CE x + ce0 = 0, CI x + ci0 >= 0,
  // H and g scaled by n / trace(H), every row divided by |C_i|.
  Eigen::MatrixXd H, CE, CI;
  Eigen::VectorXd g, ce0, ci0, x_solver;
  Eigen::VectorXi ce_row, ci_row;  ///< the row of C behind each solver row
  Eigen::VectorXd ci_sign;         ///< +1: C_i x >= l_i, -1: C_i x <= u_i
  Eigen::VectorXd row_norm;        ///< (n_in) |C_i|
  /// (n_in) each row's bounds after merging the rows parallel to it (skip: merged into an
  /// earlier row, or zero), so that the solver never sees two rows that can both be active
  /// along one direction (eiquadprog's active set must stay linearly independent: a dependent
  /// pair, or more than n equalities, overflows its buffers)
  Eigen::VectorXd lo, hi;
  Eigen::VectorXi skip;
  Eigen::MatrixXd CE_all;          ///< the equality rows before the rank test
  Eigen::VectorXd ce0_all;
  Eigen::VectorXi ce_row_all;
  Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr_eq;  ///< rank test of the equality rows
  Eigen::LLT<Eigen::MatrixXd> llt; ///< positive-definiteness test of H
  Eigen::VectorXd x, z;            ///< (n), (n_in) the result
  Eigen::VectorXd Cx, Hx, r;       ///< residual scratch
  double eps = 1e-9;
  int max_iterations = 1000;
  int iterations = 0;
  double primal_residual = 0, dual_residual = 0;
};

SmallQp::SmallQp(int n, int n_in) {
  if (n <= 0 || n_in < 0) {
    std::ostringstream msg;
    msg << "SmallQp: expected n > 0 variables and n_in >= 0 rows, got n = " << n
        << ", n_in = " << n_in;
    throw InvalidArgument(msg.str());
  }
  impl_ = std::make_unique<Impl>(n, n_in);
}

SmallQp::~SmallQp() = default;
SmallQp::SmallQp(SmallQp&&) noexcept = default;
SmallQp& SmallQp::operator=(SmallQp&&) noexcept = default;

SmallQp::Result SmallQp::solve(const Eigen::Ref<const Eigen::MatrixXd>& H,
                               const Eigen::Ref<const Eigen::VectorXd>& g,
                               const Eigen::Ref<const Eigen::MatrixXd>& C,
                               const Eigen::Ref<const Eigen::VectorXd>& l,
                               const Eigen::Ref<const Eigen::VectorXd>& u) {
  Impl& s = *impl_;
  const Eigen::Index n = H.rows(), n_in = C.rows();
  if (n == 0 || H.cols() != n || g.size() != n || C.cols() != n || l.size() != n_in ||
      u.size() != n_in) {
    std::ostringstream msg;
    msg << "SmallQp::solve: expected H (n x n), g (n), C (n_in x n), l and u (n_in) with n > 0, "
        << "got H " << H.rows() << "x" << H.cols() << ", g " << g.size() << ", C " << C.rows()
        << "x" << C.cols() << ", l " << l.size() << ", u " << u.size();
    throw InvalidArgument(msg.str());
  }
  if (n != s.n || n_in != s.n_in) s.resize(int(n), int(n_in));

  s.iterations = 0;
  s.primal_residual = 0;
  s.dual_residual = 0;
  s.x.setConstant(kNaN);
  s.z.setZero();
  if (!allFinite(H) || !allFinite(g) || !allFinite(C)) return Result::Failed;

  // The rows' bounds; rows that no x can satisfy are found here.
  for (Eigen::Index i = 0; i < n_in; ++i) {
    const double lo = l(i), hi = u(i);
    if (std::isnan(lo) || std::isnan(hi) || lo == kInf || hi == -kInf) return Result::Failed;
    if (lo > hi) {
      s.primal_residual = 0.5 * (lo - hi);  // the least violation of this row by any x
      return Result::PrimalInfeasible;
    }
    s.row_norm(i) = C.row(i).norm();
    s.lo(i) = lo;
    s.hi(i) = hi;
    s.skip(i) = 0;
    if (s.row_norm(i) == 0) {  // 0 <= ... <= 0: holds for every x, or for none
      if (lo > 0 || hi < 0) {
        s.primal_residual = lo > 0 ? lo : -hi;
        return Result::PrimalInfeasible;
      }
      s.skip(i) = 1;
    }
  }
  // Rows parallel to an earlier one (the two sides of a friction pyramid with mu = 0, a normal
  // force with f_min = f_max) become bounds of that row.
  constexpr double kParallel = 1e-12;
  for (Eigen::Index i = 0; i < n_in; ++i) {
    if (s.skip(i)) continue;
    for (Eigen::Index j = i + 1; j < n_in; ++j) {
      if (s.skip(j)) continue;
      const double cosine = C.row(i).dot(C.row(j)) / (s.row_norm(i) * s.row_norm(j));
      if (std::abs(cosine) < 1.0 - kParallel) continue;
      const double ratio = s.row_norm(i) / s.row_norm(j);  // C_j = +-C_i / ratio
      const double lo_j = cosine > 0 ? s.lo(j) * ratio : -s.hi(j) * ratio;
      const double hi_j = cosine > 0 ? s.hi(j) * ratio : -s.lo(j) * ratio;
      s.lo(i) = std::max(s.lo(i), lo_j);
      s.hi(i) = std::min(s.hi(i), hi_j);
      s.skip(j) = 1;
      if (s.lo(i) > s.hi(i)) {
        s.primal_residual = 0.5 * (s.lo(i) - s.hi(i)) / s.row_norm(i);
        return Result::PrimalInfeasible;
      }
    }
    // an interval narrower than rounding is an equality
    const double width_tol = 1e-12 * std::max({1.0, std::abs(s.lo(i)), std::abs(s.hi(i))});
    if (std::isfinite(s.lo(i)) && std::isfinite(s.hi(i)) && s.hi(i) - s.lo(i) <= width_tol)
      s.lo(i) = s.hi(i) = 0.5 * (s.lo(i) + s.hi(i));
  }
  int n_eq = 0, n_ci = 0;
  for (Eigen::Index i = 0; i < n_in; ++i) {
    if (s.skip(i)) continue;
    if (s.lo(i) == s.hi(i))
      ++n_eq;
    else
      n_ci += int(std::isfinite(s.lo(i))) + int(std::isfinite(s.hi(i)));
  }

  const double trace = H.trace();
  if (!(trace > 0)) return Result::Failed;
  const double scale = double(n) / trace;  // objective scaling: mean diagonal of H -> 1
  s.H = scale * H;
  s.g = scale * g;
  s.llt.compute(s.H);
  if (s.llt.info() != Eigen::Success) return Result::Failed;

  // The equalities: at most n independent ones reach the solver; dependent ones must agree
  // with the others (else no x satisfies them all).
  if (s.CE_all.rows() != n_eq || s.CE_all.cols() != n) {
    s.CE_all.resize(n_eq, n);
    s.ce0_all.resize(n_eq);
    s.ce_row_all.resize(n_eq);
  }
  int e = 0;
  for (Eigen::Index i = 0; i < n_in; ++i) {
    if (s.skip(i) || s.lo(i) != s.hi(i)) continue;
    s.CE_all.row(e) = C.row(i) / s.row_norm(i);  // C_i x / |C_i| - l_i / |C_i| = 0
    s.ce0_all(e) = -s.lo(i) / s.row_norm(i);
    s.ce_row_all(e++) = int(i);
  }
  int n_eq_kept = n_eq;
  if (n_eq > 0) {
    s.qr_eq.setThreshold(1e-10);
    s.qr_eq.compute(s.CE_all.transpose());
    const int rank = int(s.qr_eq.rank());
    if (rank < n_eq) {  // rare: consistent dependent rows are dropped (allocates)
      const Eigen::VectorXd x_ls = s.CE_all.colPivHouseholderQr().solve(-s.ce0_all);
      const double residual = (s.CE_all * x_ls + s.ce0_all).lpNorm<Eigen::Infinity>();
      if (!(residual <= 1e-9)) {
        s.primal_residual = residual;
        return Result::PrimalInfeasible;
      }
      n_eq_kept = rank;
    }
  }
  if (n_eq_kept != s.n_eq || n_ci != s.n_ci) s.resizePattern(n_eq_kept, n_ci);
  for (int j = 0; j < n_eq_kept; ++j) {
    const int r = n_eq_kept == n_eq ? j : int(s.qr_eq.colsPermutation().indices()(j));
    s.CE.row(j) = s.CE_all.row(r);
    s.ce0(j) = s.ce0_all(r);
    s.ce_row(j) = s.ce_row_all(r);
  }
  int c = 0;
  for (Eigen::Index i = 0; i < n_in; ++i) {
    if (s.skip(i) || s.lo(i) == s.hi(i)) continue;
    const double norm = s.row_norm(i), lo = s.lo(i), hi = s.hi(i);
    if (std::isfinite(lo)) {  // C_i x / |C_i| - l_i / |C_i| >= 0
      s.CI.row(c) = C.row(i) / norm;
      s.ci0(c) = -lo / norm;
      s.ci_sign(c) = 1.0;
      s.ci_row(c++) = int(i);
    }
    if (std::isfinite(hi)) {  // -C_i x / |C_i| + u_i / |C_i| >= 0
      s.CI.row(c) = -C.row(i) / norm;
      s.ci0(c) = hi / norm;
      s.ci_sign(c) = -1.0;
      s.ci_row(c++) = int(i);
    }
  }

  s.solver.setMaxIter(s.max_iterations);
  const eq::EiquadprogFast_status status =
      s.solver.solve_quadprog(s.H, s.g, s.CE, s.ce0, s.CI, s.ci0, s.x_solver);
  s.iterations = s.solver.getIteratios();
  s.x = s.x_solver;

  Result result = Result::Failed;
  switch (status) {
    case eq::EIQUADPROG_FAST_OPTIMAL: {
      // eiquadprog: H x + g = sum over the active rows of u_j n_j (u_j >= 0 for inequalities).
      // A solver row n_j = sign C_i / |C_i| of the scaled objective gives
      // z_i = -u_j sign / (scale |C_i|) in H x + g + C^T z = 0.
      const Eigen::VectorXi& active = s.solver.getActiveSet();
      const Eigen::VectorXd& mult = s.solver.getLagrangeMultipliers();
      const int q = int(s.solver.getActiveSetSize());
      for (int j = 0; j < q; ++j) {
        const int a = active(j);
        if (a < 0) {
          const int i = s.ce_row(-a - 1);
          s.z(i) -= mult(j) / (scale * s.row_norm(i));
        } else {
          const int i = s.ci_row(a);
          s.z(i) -= mult(j) * s.ci_sign(a) / (scale * s.row_norm(i));
        }
      }
      result = Result::Solved;
      break;
    }
    case eq::EIQUADPROG_FAST_INFEASIBLE:
    case eq::EIQUADPROG_FAST_UNBOUNDED:  // the dual is unbounded: no primal x is feasible
      result = Result::PrimalInfeasible;
      break;
    case eq::EIQUADPROG_FAST_MAX_ITER_REACHED:
      result = Result::MaxIterations;
      break;
    case eq::EIQUADPROG_FAST_REDUNDANT_EQUALITIES:
    default:
      result = Result::Failed;
      break;
  }

  // Residuals at (x, z), and the acceptance test of a solution.
  if (!allFinite(s.x)) return Result::Failed;
  s.Cx.noalias() = C * s.x;
  double primal = 0;
  for (Eigen::Index i = 0; i < n_in; ++i)
    primal = std::max(primal, std::max(l(i) - s.Cx(i), s.Cx(i) - u(i)));
  s.Hx.noalias() = H * s.x;
  s.r = s.Hx + g;
  s.r.noalias() += C.transpose() * s.z;
  s.primal_residual = primal;
  s.dual_residual = s.r.lpNorm<Eigen::Infinity>();
  if (result == Result::Solved) {
    const double cx_norm = n_in > 0 ? s.Cx.lpNorm<Eigen::Infinity>() : 0.0;
    const bool ok =
        s.primal_residual <= s.eps * (1.0 + cx_norm) &&
        s.dual_residual <=
            s.eps * (1.0 + g.lpNorm<Eigen::Infinity>() + s.Hx.lpNorm<Eigen::Infinity>()) &&
        allFinite(s.z);
    if (!ok) result = Result::Failed;
  }
  if (result != Result::Solved) s.z.setZero();
  return result;
}

const Eigen::VectorXd& SmallQp::x() const { return impl_->x; }
const Eigen::VectorXd& SmallQp::multipliers() const { return impl_->z; }
int SmallQp::iterations() const { return impl_->iterations; }
double SmallQp::primalResidual() const { return impl_->primal_residual; }
double SmallQp::dualResidual() const { return impl_->dual_residual; }

void SmallQp::setTolerance(double eps) {
  if (!std::isfinite(eps) || !(eps > 0)) {
    std::ostringstream msg;
    msg << "eps: expected a finite value > 0, got " << detail::fmt(eps);
    throw InvalidArgument(msg.str());
  }
  impl_->eps = eps;
}

void SmallQp::setMaxIterations(int max_iterations) {
  if (max_iterations <= 0) {
    std::ostringstream msg;
    msg << "max_iterations: expected a value > 0, got " << max_iterations;
    throw InvalidArgument(msg.str());
  }
  impl_->max_iterations = max_iterations;
}

const char* toString(SmallQp::Result result) {
  switch (result) {
    case SmallQp::Result::Solved: return "Solved";
    case SmallQp::Result::PrimalInfeasible: return "PrimalInfeasible";
    case SmallQp::Result::MaxIterations: return "MaxIterations";
    case SmallQp::Result::Failed: return "Failed";
  }
  return "Failed";
}

}  // namespace bimanual
