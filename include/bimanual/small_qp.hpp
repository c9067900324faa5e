#pragma once
/// A small dense strictly convex QP,
///   min_x 1/2 x^T H x + g^T x   s.t.   l <= C x <= u,
/// x (n), H (n x n, symmetric positive definite), C (n_in x n). There is no separate equality
/// block: an equality is a row with l_i = u_i. A bound may be -inf / +inf (the row is then
/// one-sided, or free).
///
/// Solver: the dual active-set method of Goldfarb and Idnani as implemented by eiquadprog
/// (EiquadprogFast, PyPI wheel `eiquadprog`; docs/references.md: [Goldfarb 1983]). It starts from
/// the unconstrained minimiser -H^-1 g and adds violated rows one at a time (dropping rows whose
/// multiplier would turn negative): finitely many iterations, in practice a few per active row
/// (setMaxIterations caps them); an exact active set (an inactive row has a multiplier of exactly
/// 0, which a report of the binding constraints reads); primal infeasibility found when the dual
/// is unbounded. It has no warm start and needs none.
///
/// Chosen over ProxSuite's dense ProxQP (0.8.0) by measurement, n = 6 with 40 two-sided rows, one
/// core of a 2-core Xeon: about 5 us per SmallQp::solve (3 us of it in eiquadprog) against 11-27
/// us for ProxQP warm-started from the previous solution and about 100 us cold; no heap allocation
/// in a repeated solve, where ProxQP's update() allocates 18-24 times per solve (it copies g, l, u
/// through .eval() and converts column-major matrices to its row-major Ref) unless its model is
/// written directly; and ProxQP's dense solver did not report primal infeasibility even for
/// x <= 0, x >= 1 (it stops at its 10,000-iteration limit). eiquadprog is a private dependency:
/// small_qp.cpp alone includes it (pimpl).
///
/// The rows are handed to it as: an equality for l_i = u_i, one inequality per finite bound
/// otherwise (none for a free row), each divided by |C_i| (eiquadprog's zero tests are absolute,
/// so the rows are normalised and the objective is scaled by n / trace(H); the multipliers are
/// scaled back). eiquadprog's active set must stay linearly independent with at most n rows: a
/// dependent set overflows its buffers (heap corruption, not an error). So first, rows parallel
/// to an earlier row (|cos| >= 1 - 1e-12, e.g. the two sides of a friction pyramid with mu = 0,
/// or the normal-force bounds of a pad with f_min = f_max) are merged into that row's interval
/// (their multiplier is reported on it); an interval narrower than 1e-12 relative becomes an
/// equality; and the equalities are tested for rank (column-pivoted QR, 1e-10): dependent ones
/// that agree with the others are dropped, and ones that do not make the problem
/// PrimalInfeasible. Dependence among inequality rows that are not parallel is left to the
/// solver's own test (its partial step).
///
/// Every returned solution is checked: the primal residual max_i dist(C_i x, [l_i, u_i]) must be
/// <= eps (1 + |C x|_inf) and the dual residual |H x + g + C^T z|_inf <= eps (1 + |g|_inf +
/// |H x|_inf), eps = setTolerance's value (default 1e-9); otherwise the result is Failed (e.g.
/// the active set method stopped on degenerate, linearly dependent active rows).
///
/// Multipliers: z (n_in) with the stationarity H x + g + C^T z = 0, z_i > 0 where the upper bound
/// u_i is active, z_i < 0 where the lower bound l_i is active (either sign for an equality row),
/// z_i = 0 for an inactive row.
///
/// Allocation: a solve whose sizes and row pattern (how many equality rows and finite one-sided
/// bounds) are those of the previous solve allocates no heap memory (tests/cpp/test_small_qp.cpp
/// counts it); a new pattern resizes the buffers once.

#include <Eigen/Core>

#include <memory>

namespace bimanual {

class SmallQp {
 public:
  /// The sizes of the expected problem: n variables (> 0) and n_in rows (>= 0), all rows taken as
  /// two-sided for the buffers. Throws InvalidArgument otherwise. Allocates.
  SmallQp(int n, int n_in);
  ~SmallQp();
  SmallQp(SmallQp&&) noexcept;
  SmallQp& operator=(SmallQp&&) noexcept;
  SmallQp(const SmallQp&) = delete;
  SmallQp& operator=(const SmallQp&) = delete;

  enum class Result {
    Solved,            ///< optimal; residuals within the tolerance
    PrimalInfeasible,  ///< no x satisfies l <= C x <= u (the dual is unbounded, or some l_i > u_i)
    MaxIterations,     ///< the active-set iteration limit was reached first
    /// Non-finite input, l_i = +inf or u_i = -inf, H not positive definite, linearly dependent
    /// equality rows, or a solution whose residuals exceed the tolerance.
    Failed,
  };

  /// Solves the QP above. H (n x n; the full symmetric matrix is read), g (n), C (n_in x n), l and
  /// u (n_in); the sizes may differ from the constructor's (the buffers are then resized:
  /// allocates). Throws InvalidArgument only when the sizes disagree with each other; bad values
  /// give Failed or PrimalInfeasible (l_i > u_i, or a zero row C_i whose bounds exclude 0) without
  /// calling the solver. After a result other than Solved, x() holds the solver's last iterate (or
  /// NaN when it was not called) and multipliers() zeros.
  Result solve(const Eigen::Ref<const Eigen::MatrixXd>& H,
               const Eigen::Ref<const Eigen::VectorXd>& g,
               const Eigen::Ref<const Eigen::MatrixXd>& C,
               const Eigen::Ref<const Eigen::VectorXd>& l,
               const Eigen::Ref<const Eigen::VectorXd>& u);

  /// (n) the solution of the last solve.
  const Eigen::VectorXd& x() const;
  /// (n_in) the multipliers z of the rows (sign convention above).
  const Eigen::VectorXd& multipliers() const;
  /// Active-set iterations of the last solve (0 when the solver was not called).
  int iterations() const;
  /// max_i dist(C_i x, [l_i, u_i]) at x() (0 when the solver was not called).
  double primalResidual() const;
  /// |H x + g + C^T z|_inf at x() (0 when the solver was not called).
  double dualResidual() const;
  /// The relative tolerance of the residual check above (finite, > 0; default 1e-9). Throws
  /// InvalidArgument otherwise.
  void setTolerance(double eps);
  /// The active-set iteration limit (> 0; default 1000). Throws InvalidArgument otherwise.
  void setMaxIterations(int max_iterations);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// "Solved", "PrimalInfeasible", "MaxIterations", "Failed".
const char* toString(SmallQp::Result result);

}  // namespace bimanual
