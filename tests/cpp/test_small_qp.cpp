// SmallQp (eiquadprog's Goldfarb-Idnani solver behind a pimpl): the KKT conditions at its solution
// on random strictly convex problems with active and inactive bounds, equality rows and infinite
// bounds, badly scaled and degenerate ones; the optimum against an enumeration of active sets;
// infeasible problems reported as such; the residual check; heap allocations of a repeated solve
// (this executable links alloc_counter.cpp).
#include "alloc_counter.hpp"

#include <bimanual/errors.hpp>
#include <bimanual/small_qp.hpp>

#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <Eigen/LU>

#include <cmath>
#include <limits>
#include <random>
#include <regex>
#include <string>

namespace bimanual::testing {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

struct Problem {
  Eigen::MatrixXd H, C;
  Eigen::VectorXd g, l, u;
};

/// A random strictly convex problem with n variables and n_in rows, feasible at a random x0:
/// rows of five kinds in turn: equality (l = u = C x0), two-sided around C x0, upper only, lower
/// only, free (both infinite). The unconstrained minimiser is far from x0, so that some bounds
/// bind and others do not.
Problem randomProblem(int n, int n_in, std::mt19937& rng) {
  std::uniform_real_distribution<double> U(-1.0, 1.0);
  std::uniform_real_distribution<double> gap(0.0, 0.5);
  auto rnd = [&](int r, int c) { return Eigen::MatrixXd(Eigen::MatrixXd::NullaryExpr(r, c, [&] { return U(rng); })); };
  Problem p;
  const Eigen::MatrixXd L = rnd(n, n);
  p.H = L * L.transpose() + 0.1 * Eigen::MatrixXd::Identity(n, n);
  p.g = 5.0 * Eigen::VectorXd(rnd(n, 1));
  p.C = rnd(n_in, n);
  const Eigen::VectorXd x0 = rnd(n, 1);
  const Eigen::VectorXd c0 = p.C * x0;
  p.l.resize(n_in);
  p.u.resize(n_in);
  for (int i = 0; i < n_in; ++i) {
    switch (i % 5) {
      case 0: p.l(i) = p.u(i) = c0(i); break;
      case 1: p.l(i) = c0(i) - gap(rng); p.u(i) = c0(i) + gap(rng); break;
      case 2: p.l(i) = -kInf; p.u(i) = c0(i) + gap(rng); break;
      case 3: p.l(i) = c0(i) - gap(rng); p.u(i) = kInf; break;
      default: p.l(i) = -kInf; p.u(i) = kInf; break;
    }
  }
  return p;
}

struct KktCount {
  int active = 0, inactive = 0;
};

/// The KKT conditions of min 1/2 x^T H x + g^T x s.t. l <= C x <= u at (x, z), to `tol`
/// (relative to the problem's scale): stationarity H x + g + C^T z = 0; primal feasibility;
/// dual feasibility (z_i >= 0 on an upper bound, <= 0 on a lower one, 0 where the bound is
/// infinite); complementarity z_i (C x - u)_i = 0 for z_i > 0, z_i (C x - l)_i = 0 for z_i < 0.
KktCount expectKkt(const Problem& p, const Eigen::VectorXd& x, const Eigen::VectorXd& z, double tol,
                   const std::string& what) {
  SCOPED_TRACE(what);
  KktCount count;
  const double scale = 1.0 + p.g.cwiseAbs().maxCoeff() + (p.H * x).cwiseAbs().maxCoeff();
  const Eigen::VectorXd stationarity = p.H * x + p.g + p.C.transpose() * z;
  EXPECT_LE(stationarity.cwiseAbs().maxCoeff(), tol * scale) << "stationarity";
  const Eigen::VectorXd Cx = p.C * x;
  for (Eigen::Index i = 0; i < Cx.size(); ++i) {
    SCOPED_TRACE("row " + std::to_string(i));
    EXPECT_GE(Cx(i), p.l(i) - tol * scale) << "primal feasibility, lower";
    EXPECT_LE(Cx(i), p.u(i) + tol * scale) << "primal feasibility, upper";
    if (std::isinf(p.u(i))) {
      EXPECT_LE(z(i), tol * scale) << "no upper bound: z_i <= 0";
    }
    if (std::isinf(p.l(i))) {
      EXPECT_GE(z(i), -tol * scale) << "no lower bound: z_i >= 0";
    }
    if (z(i) > 0 && std::isfinite(p.u(i))) {
      EXPECT_LE(z(i) * std::abs(Cx(i) - p.u(i)), tol * scale) << "complementarity, upper";
    }
    if (z(i) < 0 && std::isfinite(p.l(i))) {
      EXPECT_LE(-z(i) * std::abs(Cx(i) - p.l(i)), tol * scale) << "complementarity, lower";
    }
    const bool equality = p.l(i) == p.u(i);
    if (!equality) {
      if (std::abs(z(i)) > 1e-6)
        ++count.active;
      else if (Cx(i) > p.l(i) + 1e-6 && Cx(i) < p.u(i) - 1e-6)
        ++count.inactive;
    }
  }
  return count;
}

TEST(SmallQp, KktConditionsOnRandomProblems) {
  std::mt19937 rng(20250611);
  KktCount total;
  int problems = 0;
  for (int n : {2, 3, 6, 12}) {
    for (int rep = 0; rep < 10; ++rep) {
      const int n_in = (rep % 3 == 0) ? n : 2 * n + 3;  // from square to twice the variables
      const Problem p = randomProblem(n, std::min(n_in, 5 * n), rng);
      SmallQp qp(n, int(p.C.rows()));
      ASSERT_EQ(qp.solve(p.H, p.g, p.C, p.l, p.u), SmallQp::Result::Solved)
          << "n = " << n << ", rep " << rep;
      EXPECT_LE(qp.primalResidual(), 1e-9);
      EXPECT_LE(qp.dualResidual(), 1e-9);
      const KktCount c = expectKkt(p, qp.x(), qp.multipliers(), 1e-10,
                                   "n = " + std::to_string(n) + ", rep " + std::to_string(rep));
      total.active += c.active;
      total.inactive += c.inactive;
      ++problems;
    }
  }
  // The set exercises both kinds of inequality rows.
  EXPECT_GT(total.active, problems) << "active inequality rows";
  EXPECT_GT(total.inactive, problems) << "inactive inequality rows";
}

// The KKT conditions of a strictly convex QP have one solution: compare it with the optimum found
// by enumerating the active sets of a small problem (each a linear KKT system).
TEST(SmallQp, EqualsTheActiveSetEnumeration) {
  std::mt19937 rng(7);
  for (int rep = 0; rep < 20; ++rep) {
    const int n = 3, n_in = 5;
    Problem p = randomProblem(n, n_in, rng);
    SmallQp qp(n, n_in);
    ASSERT_EQ(qp.solve(p.H, p.g, p.C, p.l, p.u), SmallQp::Result::Solved);
    double best = kInf;
    Eigen::VectorXd x_best;
    // Each row: 0 inactive, 1 at its lower bound, 2 at its upper bound.
    for (int code = 0; code < 243; ++code) {
      int c = code, m = 0;
      Eigen::MatrixXd A(n_in, n);
      Eigen::VectorXd b(n_in);
      bool skip = false;
      for (int i = 0; i < n_in; ++i, c /= 3) {
        const int s = c % 3;
        if (s == 0) continue;
        const double bound = s == 1 ? p.l(i) : p.u(i);
        if (std::isinf(bound) || (s == 2 && p.l(i) == p.u(i))) {
          skip = true;
          break;
        }
        A.row(m) = p.C.row(i);
        b(m++) = bound;
      }
      if (skip || m > n) continue;
      Eigen::MatrixXd K = Eigen::MatrixXd::Zero(n + m, n + m);
      K.topLeftCorner(n, n) = p.H;
      K.topRightCorner(n, m) = A.topRows(m).transpose();
      K.bottomLeftCorner(m, n) = A.topRows(m);
      Eigen::VectorXd rhs(n + m);
      rhs << -p.g, b.head(m);
      Eigen::FullPivLU<Eigen::MatrixXd> lu(K);
      if (lu.rank() < n + m) continue;
      const Eigen::VectorXd x = lu.solve(rhs).head(n);
      const Eigen::VectorXd Cx = p.C * x;
      if (((Cx - p.l).array() < -1e-9).any() || ((Cx - p.u).array() > 1e-9).any()) continue;
      const double f = 0.5 * x.dot(p.H * x) + p.g.dot(x);
      if (f < best) {
        best = f;
        x_best = x;
      }
    }
    ASSERT_TRUE(std::isfinite(best));
    EXPECT_LE((qp.x() - x_best).cwiseAbs().maxCoeff(), 1e-7) << "rep " << rep;
  }
}

TEST(SmallQp, InfiniteBounds) {
  std::mt19937 rng(3);
  const int n = 4, n_in = 3;
  Problem p = randomProblem(n, n_in, rng);
  const Eigen::VectorXd x_free = -p.H.llt().solve(p.g);
  p.l.setConstant(-kInf);
  p.u.setConstant(kInf);
  SmallQp qp(n, n_in);
  ASSERT_EQ(qp.solve(p.H, p.g, p.C, p.l, p.u), SmallQp::Result::Solved);
  EXPECT_LE((qp.x() - x_free).cwiseAbs().maxCoeff(), 1e-9);
  EXPECT_EQ(qp.multipliers().cwiseAbs().maxCoeff(), 0.0);
  p.l.setConstant(-1e30);  // finite rows that never bind
  p.u.setConstant(1e25);
  ASSERT_EQ(qp.solve(p.H, p.g, p.C, p.l, p.u), SmallQp::Result::Solved);
  EXPECT_LE((qp.x() - x_free).cwiseAbs().maxCoeff(), 1e-9);
  // One-sided rows: x_0 <= x_free_0 - 1 binds, the lower bound of the same row is -inf.
  Eigen::MatrixXd C = Eigen::MatrixXd::Zero(1, n);
  C(0, 0) = 1.0;
  Eigen::VectorXd l(1), u(1);
  l << -kInf;
  u << x_free(0) - 1.0;
  ASSERT_EQ(qp.solve(p.H, p.g, C, l, u), SmallQp::Result::Solved);  // new sizes: resized
  EXPECT_NEAR(qp.x()(0), u(0), 1e-9);
  EXPECT_GT(qp.multipliers()(0), 0.0) << "upper bound active: z > 0";
  l << x_free(0) + 1.0;
  u << kInf;
  ASSERT_EQ(qp.solve(p.H, p.g, C, l, u), SmallQp::Result::Solved);
  EXPECT_NEAR(qp.x()(0), l(0), 1e-9);
  EXPECT_LT(qp.multipliers()(0), 0.0) << "lower bound active: z < 0";
}

TEST(SmallQp, NoRows) {
  const Eigen::MatrixXd H = Eigen::Vector2d(2.0, 4.0).asDiagonal();
  const Eigen::VectorXd g = Eigen::Vector2d(-2.0, 4.0);
  SmallQp qp(2, 0);
  ASSERT_EQ(qp.solve(H, g, Eigen::MatrixXd(0, 2), Eigen::VectorXd(0), Eigen::VectorXd(0)),
            SmallQp::Result::Solved);
  EXPECT_NEAR(qp.x()(0), 1.0, 1e-9);
  EXPECT_NEAR(qp.x()(1), -1.0, 1e-9);
}

TEST(SmallQp, PrimalInfeasibleIsReported) {
  const int n = 2;
  const Eigen::MatrixXd H = Eigen::MatrixXd::Identity(n, n);
  const Eigen::VectorXd g = Eigen::VectorXd::Zero(n);
  // x0 + x1 >= 2, x0 <= 0, x1 <= 0: no row alone is empty, together they are.
  Eigen::MatrixXd C(3, n);
  C << 1, 1, 1, 0, 0, 1;
  Eigen::VectorXd l(3), u(3);
  l << 2, -kInf, -kInf;
  u << kInf, 0, 0;
  SmallQp qp(n, 3);
  EXPECT_EQ(qp.solve(H, g, C, l, u), SmallQp::Result::PrimalInfeasible);
  EXPECT_GT(qp.iterations(), 0) << "found by the solver";
  // An empty row is found without the solver.
  Eigen::VectorXd l2(3), u2(3);
  l2 << -kInf, 1, -kInf;
  u2 << kInf, 0, kInf;
  EXPECT_EQ(qp.solve(H, g, C, l2, u2), SmallQp::Result::PrimalInfeasible);
  EXPECT_EQ(qp.iterations(), 0);
  // The next feasible problem is solved.
  l << 1, -kInf, -kInf;
  u << kInf, 0.5, 0.5;
  ASSERT_EQ(qp.solve(H, g, C, l, u), SmallQp::Result::Solved);
  EXPECT_NEAR(qp.x()(0), 0.5, 1e-8);
  EXPECT_NEAR(qp.x()(1), 0.5, 1e-8);
}

TEST(SmallQp, BadValuesFailAndBadSizesThrow) {
  const Eigen::MatrixXd H = Eigen::MatrixXd::Identity(2, 2);
  const Eigen::VectorXd g = Eigen::VectorXd::Ones(2);
  const Eigen::MatrixXd C = Eigen::MatrixXd::Identity(2, 2);
  const Eigen::VectorXd l = -Eigen::VectorXd::Ones(2), u = Eigen::VectorXd::Ones(2);
  SmallQp qp(2, 2);
  Eigen::MatrixXd H_nan = H;
  H_nan(1, 0) = kNaN;
  EXPECT_EQ(qp.solve(H_nan, g, C, l, u), SmallQp::Result::Failed);
  Eigen::VectorXd l_bad = l;
  l_bad(0) = kInf;
  EXPECT_EQ(qp.solve(H, g, C, l_bad, u), SmallQp::Result::Failed) << "l_i = +inf";
  l_bad(0) = kNaN;
  EXPECT_EQ(qp.solve(H, g, C, l_bad, u), SmallQp::Result::Failed) << "l_i = NaN";
  EXPECT_EQ(qp.solve(H, g, C, l, u), SmallQp::Result::Solved);
  auto expectThrow = [](auto&& f, const std::string& pattern) {
    try {
      f();
      ADD_FAILURE() << "expected InvalidArgument matching /" << pattern << "/";
    } catch (const InvalidArgument& e) {
      EXPECT_TRUE(std::regex_search(e.what(), std::regex(pattern))) << e.what();
    }
  };
  expectThrow([&] { qp.solve(H, Eigen::VectorXd::Ones(3), C, l, u); }, R"(got H 2x2, g 3,)");
  expectThrow([&] { qp.solve(H, g, C, l, Eigen::VectorXd::Ones(3)); }, R"(l 2, u 3$)");
  expectThrow([] { SmallQp bad(0, 1); }, R"(^SmallQp: expected n > 0 .* got n = 0, n_in = 1$)");
  expectThrow([&] { qp.setTolerance(0.0); }, R"(^eps: expected a finite value > 0, got 0$)");
  expectThrow([&] { qp.setTolerance(kNaN); }, R"(^eps: expected a finite value > 0, got nan$)");
  expectThrow([&] { qp.setMaxIterations(0); }, R"(^max_iterations: expected a value > 0, got 0$)");
}

// The residual check: a tolerance below rounding turns the same solution into Failed.
TEST(SmallQp, ResidualCheckUsesTheTolerance) {
  std::mt19937 rng(11);
  const Problem p = randomProblem(6, 15, rng);
  SmallQp qp(6, 15);
  ASSERT_EQ(qp.solve(p.H, p.g, p.C, p.l, p.u), SmallQp::Result::Solved);
  const double residual = std::max(qp.primalResidual(), qp.dualResidual());
  EXPECT_LE(residual, 1e-12) << "an active-set solution is exact to rounding";
  qp.setTolerance(1e-30);
  EXPECT_EQ(qp.solve(p.H, p.g, p.C, p.l, p.u), SmallQp::Result::Failed);
  EXPECT_EQ(qp.multipliers().cwiseAbs().maxCoeff(), 0.0);
  qp.setTolerance(1e-9);
  EXPECT_EQ(qp.solve(p.H, p.g, p.C, p.l, p.u), SmallQp::Result::Solved);
}

// Rows and objective far from unit scale: the rows are normalised and the objective scaled before
// the solver sees them.
TEST(SmallQp, BadlyScaledProblems) {
  std::mt19937 rng(13);
  for (double h_scale : {1e-6, 1.0, 1e6})
    for (double c_scale : {1e-4, 1.0, 1e4}) {
      Problem p = randomProblem(6, 20, rng);
      p.H *= h_scale;
      p.g *= h_scale;
      p.C *= c_scale;
      p.l *= c_scale;
      p.u *= c_scale;
      SmallQp qp(6, 20);
      ASSERT_EQ(qp.solve(p.H, p.g, p.C, p.l, p.u), SmallQp::Result::Solved)
          << "H x " << h_scale << ", C x " << c_scale;
      expectKkt(p, qp.x(), qp.multipliers(), 1e-9,
                "H x " + std::to_string(h_scale) + ", C x " + std::to_string(c_scale));
    }
}

// Degenerate active sets: more active rows than variables at a vertex, duplicated rows.
TEST(SmallQp, DegenerateActiveSets) {
  const int n = 2;
  const Eigen::MatrixXd H = Eigen::MatrixXd::Identity(n, n);
  const Eigen::VectorXd g = Eigen::Vector2d(-3.0, -3.0);  // unconstrained optimum (3, 3)
  // x0 <= 1, x1 <= 1, x0 + x1 <= 2 (through the vertex (1, 1)), and x0 <= 1 again.
  Eigen::MatrixXd C(4, n);
  C << 1, 0, 0, 1, 1, 1, 1, 0;
  Eigen::VectorXd l = Eigen::VectorXd::Constant(4, -kInf), u(4);
  u << 1, 1, 2, 1;
  SmallQp qp(n, 4);
  ASSERT_EQ(qp.solve(H, g, C, l, u), SmallQp::Result::Solved);
  EXPECT_NEAR(qp.x()(0), 1.0, 1e-12);
  EXPECT_NEAR(qp.x()(1), 1.0, 1e-12);
  expectKkt({H, C, g, l, u}, qp.x(), qp.multipliers(), 1e-12, "vertex with 4 active rows");
  // An equality row given twice (consistently): one of them reaches the solver.
  Eigen::MatrixXd Ce(2, n);
  Ce << 1, 1, 2, 2;
  Eigen::VectorXd le(2);
  le << 1, 2;
  ASSERT_EQ(qp.solve(H, g, Ce, le, le), SmallQp::Result::Solved);
  EXPECT_NEAR(qp.x()(0), 0.5, 1e-12);
  EXPECT_NEAR(qp.x()(1), 0.5, 1e-12);
  expectKkt({H, Ce, g, le, le}, qp.x(), qp.multipliers(), 1e-12, "a repeated equality");
  // ... and inconsistently: no x.
  le << 1, 3;
  EXPECT_EQ(qp.solve(H, g, Ce, le, le), SmallQp::Result::PrimalInfeasible);
}

// Row sets that overflow a dual active-set solver's buffers if handed to it as they are (more
// equalities than variables, two opposite rows that meet, as a friction pyramid with mu = 0 or
// a normal force with f_min = f_max gives): reduced before the solve, answered correctly.
TEST(SmallQp, RowsThatWouldOverflowTheActiveSet) {
  const int n = 3;
  const Eigen::MatrixXd H = Eigen::MatrixXd::Identity(n, n);
  const Eigen::VectorXd g = Eigen::Vector3d(-1.0, -2.0, -3.0);
  // 5 consistent equalities on 3 variables: x = (1, 1, 1)
  Eigen::MatrixXd C(5, n);
  C << 1, 0, 0, 0, 1, 0, 0, 0, 1, 1, 1, 0, 0, 1, 1;
  Eigen::VectorXd b(5);
  b << 1, 1, 1, 2, 2;
  SmallQp qp(n, 5);
  ASSERT_EQ(qp.solve(H, g, C, b, b), SmallQp::Result::Solved);
  EXPECT_LE((qp.x() - Eigen::Vector3d::Ones()).cwiseAbs().maxCoeff(), 1e-12);
  b(4) = 3;  // now inconsistent
  EXPECT_EQ(qp.solve(H, g, C, b, b), SmallQp::Result::PrimalInfeasible);
  // Opposite one-sided rows that meet: x0 <= 0 and -x0 <= 0 (x0 = 0), 2 x1 <= 1 and -x1 <= -0.5
  // (x1 = 0.5), twice each, beside a plain bound x2 <= 10.
  Eigen::MatrixXd D(9, n);
  D << 1, 0, 0, -1, 0, 0, 1, 0, 0, -1, 0, 0, 0, 2, 0, 0, -1, 0, 0, 2, 0, 0, -1, 0, 0, 0, 1;
  Eigen::VectorXd lo = Eigen::VectorXd::Constant(9, -kInf), hi(9);
  hi << 0, 0, 0, 0, 1, -0.5, 1, -0.5, 10;
  SmallQp qp2(n, 9);
  ASSERT_EQ(qp2.solve(H, g, D, lo, hi), SmallQp::Result::Solved);
  EXPECT_NEAR(qp2.x()(0), 0.0, 1e-12);
  EXPECT_NEAR(qp2.x()(1), 0.5, 1e-12);
  EXPECT_NEAR(qp2.x()(2), 3.0, 1e-12);
  expectKkt({H, D, g, lo, hi}, qp2.x(), qp2.multipliers(), 1e-10, "opposite rows that meet");
  hi(1) = -1e-3;  // -x0 <= -1e-3 against x0 <= 0: no x
  EXPECT_EQ(qp2.solve(H, g, D, lo, hi), SmallQp::Result::PrimalInfeasible);
}

TEST(SmallQp, IterationLimitAndNonConvexHessian) {
  // x_i <= 1 for all i with the unconstrained optimum at x_i = 10: one row added per iteration.
  const int n = 6;
  const Eigen::MatrixXd H = Eigen::MatrixXd::Identity(n, n), C = Eigen::MatrixXd::Identity(n, n);
  const Eigen::VectorXd g = Eigen::VectorXd::Constant(n, -10.0);
  const Eigen::VectorXd l = Eigen::VectorXd::Constant(n, -kInf), u = Eigen::VectorXd::Ones(n);
  SmallQp qp(n, n);
  ASSERT_EQ(qp.solve(H, g, C, l, u), SmallQp::Result::Solved);
  EXPECT_GT(qp.iterations(), n);
  EXPECT_LE((qp.x() - u).cwiseAbs().maxCoeff(), 1e-12);
  qp.setMaxIterations(3);
  EXPECT_EQ(qp.solve(H, g, C, l, u), SmallQp::Result::MaxIterations);
  EXPECT_EQ(qp.iterations(), 3);
  qp.setMaxIterations(1000);
  Eigen::MatrixXd H_bad = H;
  H_bad(0, 0) = -0.5;
  EXPECT_EQ(qp.solve(H_bad, g, C, l, u), SmallQp::Result::Failed) << "H not positive definite";
}

// A zero row either holds for every x (ignored) or for none.
TEST(SmallQp, ZeroRows) {
  const Eigen::MatrixXd H = Eigen::MatrixXd::Identity(2, 2);
  const Eigen::VectorXd g = Eigen::Vector2d(1.0, -1.0);
  const Eigen::MatrixXd C = Eigen::MatrixXd::Zero(1, 2);
  SmallQp qp(2, 1);
  Eigen::VectorXd l(1), u(1);
  l << -1;
  u << 1;
  ASSERT_EQ(qp.solve(H, g, C, l, u), SmallQp::Result::Solved);
  EXPECT_NEAR(qp.x()(0), -1.0, 1e-12);
  l << 0.5;
  EXPECT_EQ(qp.solve(H, g, C, l, u), SmallQp::Result::PrimalInfeasible);
  EXPECT_DOUBLE_EQ(qp.primalResidual(), 0.5);
}

// A sequence of slowly varying problems, as a controller sees them: every solve satisfies the KKT
// conditions, and the same object can be reused for problems of other sizes.
TEST(SmallQp, SequenceOfProblems) {
  std::mt19937 rng(5);
  std::normal_distribution<double> N(0.0, 1.0);
  const int n = 6, n_in = 18;
  Problem p = randomProblem(n, n_in, rng);
  SmallQp qp(n, n_in);
  for (int step = 0; step < 50; ++step) {
    for (int i = 0; i < n; ++i) p.g(i) += 1e-2 * N(rng);
    for (int i = 0; i < n_in; ++i) p.C(i, step % n) += 1e-3 * N(rng);
    ASSERT_EQ(qp.solve(p.H, p.g, p.C, p.l, p.u), SmallQp::Result::Solved) << "step " << step;
    expectKkt(p, qp.x(), qp.multipliers(), 1e-9, "step " + std::to_string(step));
  }
  const Problem q = randomProblem(3, 7, rng);
  ASSERT_EQ(qp.solve(q.H, q.g, q.C, q.l, q.u), SmallQp::Result::Solved);
  expectKkt(q, qp.x(), qp.multipliers(), 1e-9, "other sizes");
}

// Counts heap allocations and frees of solves after the first one (which sizes the buffers for
// the row pattern), for solved and infeasible problems.
TEST(SmallQp, AllocationsAfterTheFirstSolve) {
  std::mt19937 rng(9);
  for (int n : {3, 6}) {
    const int n_in = 3 * n;
    Problem p = randomProblem(n, n_in, rng);
    SmallQp qp(n, n_in);
    alloc_counter::start();
    ASSERT_EQ(qp.solve(p.H, p.g, p.C, p.l, p.u), SmallQp::Result::Solved);
    alloc_counter::stop();
    const long first = alloc_counter::allocations() + alloc_counter::frees();
    long repeated = 0;
    for (int step = 0; step < 5; ++step) {
      p.g *= 1.01;
      p.C(0, 0) += 1e-3;
      alloc_counter::start();
      const SmallQp::Result r = qp.solve(p.H, p.g, p.C, p.l, p.u);
      alloc_counter::stop();
      repeated += alloc_counter::allocations() + alloc_counter::frees();
      ASSERT_EQ(r, SmallQp::Result::Solved);
    }
    // An infeasible problem of the same pattern: row 1 (two-sided) is moved off row 0's equality.
    Problem bad = p;
    bad.C.row(1) = bad.C.row(0);
    bad.l(1) = bad.l(0) + 1.0;
    bad.u(1) = bad.l(0) + 2.0;
    alloc_counter::start();
    const SmallQp::Result r = qp.solve(bad.H, bad.g, bad.C, bad.l, bad.u);
    alloc_counter::stop();
    repeated += alloc_counter::allocations() + alloc_counter::frees();
    EXPECT_EQ(r, SmallQp::Result::PrimalInfeasible);
    std::printf("n = %d, n_in = %d: allocations + frees in the first solve %ld, in 6 more %ld\n", n,
                n_in, first, repeated);
    EXPECT_EQ(repeated, 0) << "heap allocations + frees in 6 solves after the first, n = " << n;
  }
}

// The counter sees an allocation made on purpose: the check above can fail.
TEST(SmallQp, CounterSeesAllocations) {
  alloc_counter::start();
  Eigen::VectorXd x = Eigen::VectorXd::Ones(50);
  x.resize(0);
  alloc_counter::stop();
  EXPECT_GE(alloc_counter::allocations() + alloc_counter::frees(), 2);
}

TEST(SmallQp, ResultNames) {
  EXPECT_STREQ(toString(SmallQp::Result::Solved), "Solved");
  EXPECT_STREQ(toString(SmallQp::Result::PrimalInfeasible), "PrimalInfeasible");
  EXPECT_STREQ(toString(SmallQp::Result::MaxIterations), "MaxIterations");
  EXPECT_STREQ(toString(SmallQp::Result::Failed), "Failed");
}

}  // namespace
}  // namespace bimanual::testing
