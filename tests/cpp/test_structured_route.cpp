// The structured (k x k) route of structured_route.hpp against the paper's route (eqs. (10)-(12),
// (15)): the same tau, lambda_a, lambda_b, lambda_m, lambda_s and a_des on the planar system,
// Baxter and TALOS, for both costs, identity, diagonal and full SPD W, b_tau != 0, non-identity
// W_lambda and a non-identity invertible S; the same model-free controller; the same report near
// a singular grasp; and the residuals of the defining equations (8), (2), (6) and the optimality
// conditions of the costs, checked on the structured route alone.
#include "test_helpers.hpp"

#include <Eigen/SVD>

#include <cmath>
#include <string>

namespace bimanual::testing {
namespace {

constexpr double kRouteTol = 1e-10;

/// The tolerance of a comparison between the routes: kRouteTol relative, scaled by kappa(J_g)
/// beyond 1e3 (the paper's route works with the nv x nv projector and, for the contact-force
/// cost, with W_c, which squares the condition number of J).
double routeTolerance(const Eigen::MatrixXd& J_g) {
  const Eigen::JacobiSVD<Eigen::MatrixXd> svd(J_g);
  const auto sv = svd.singularValues();
  const double kappa = sv[0] / sv[sv.size() - 1];
  return kRouteTol * std::max(1.0, kappa / 1e3);
}

/// max |a - b| <= tol * max(1, max |b|), printing both on failure.
void expectRelClose(const Eigen::VectorXd& a, const Eigen::VectorXd& b, double tol,
                    const std::string& name) {
  ASSERT_EQ(a.size(), b.size()) << name;
  const double scale = std::max(1.0, b.cwiseAbs().maxCoeff());
  const double diff = (a - b).cwiseAbs().maxCoeff();
  EXPECT_LE(diff, tol * scale) << name << ": max |structured - paper| = " << diff
                               << " (relative " << diff / scale << ")\n  structured "
                               << a.transpose() << "\n  paper      " << b.transpose();
}

/// A well-conditioned invertible actuation matrix that is not the identity.
Eigen::MatrixXd invertibleActuation(int nv) {
  Eigen::MatrixXd S = Eigen::MatrixXd::Identity(nv, nv);
  S.diagonal() = Eigen::VectorXd::LinSpaced(nv, 0.7, 1.6);
  for (int i = 0; i + 1 < nv; ++i) S(i, i + 1) = 0.25 * ((i % 2) ? 1.0 : -1.0);
  S(nv - 1, 0) = 0.3;
  return S;
}

struct Variant {
  std::string name;
  ControllerSettings settings;
  bool non_identity_S = false;
};

std::vector<Variant> variants(int nv, int k) {
  std::vector<Variant> out;
  const Eigen::VectorXd b_tau = Eigen::VectorXd::LinSpaced(nv, -2.0, 3.0);
  const Eigen::MatrixXd W_diag = Eigen::VectorXd::LinSpaced(nv, 0.4, 3.0).asDiagonal();
  const Eigen::MatrixXd W_full = randomSpd(nv, 11);
  const Eigen::MatrixXd W_lambda = randomSpd(2 * k, 12);
  auto add = [&](const std::string& name, CostKind cost, const Eigen::MatrixXd& W,
                 const Eigen::VectorXd& b, const Eigen::MatrixXd& Wl, bool S) {
    Variant v;
    v.name = name;
    v.settings.cost = cost;
    v.settings.W_tau = W;
    v.settings.b_tau = b;
    v.settings.W_lambda = Wl;
    v.non_identity_S = S;
    out.push_back(v);
  };
  const Eigen::MatrixXd none;
  const Eigen::VectorXd zero;
  add("torque, W = I", CostKind::Torque, none, zero, none, false);
  add("torque, W = I, b_tau != 0", CostKind::Torque, none, b_tau, none, false);
  add("torque, diagonal W, b_tau != 0", CostKind::Torque, W_diag, b_tau, none, false);
  add("torque, full W, b_tau != 0", CostKind::Torque, W_full, b_tau, none, false);
  add("contact force, W_lambda = I", CostKind::ContactForce, none, zero, none, false);
  add("contact force, full W_lambda", CostKind::ContactForce, none, zero, W_lambda, false);
  add("torque, S != I, W = I", CostKind::Torque, none, b_tau, none, true);
  add("torque, S != I, full W", CostKind::Torque, W_full, b_tau, none, true);
  add("contact force, S != I, full W_lambda", CostKind::ContactForce, none, zero, W_lambda, true);
  return out;
}

/// Both routes at one state of a case, for every variant.
void compareRoutes(const Case& c, unsigned seed, bool posture = false) {
  const int nv = c.system.nv(), k = c.system.k();
  for (const Variant& var : variants(nv, k)) {
    SCOPED_TRACE(c.name + ", " + var.name + (posture ? ", posture task" : ""));
    SystemModel s = c.system;
    if (var.non_identity_S) s.setActuation(invertibleActuation(nv));
    const Scenario sc = makeScenario({c.name, s, c.q}, seed);
    ControllerSettings settings = var.settings;
    if (posture) {
      settings.gains.posture_kp = 10.0;
      settings.gains.posture_kd = 2.0;
      settings.gains.q_posture = c.q + Eigen::VectorXd::Constant(c.q.size(), 0.1);
    }
    settings.route = Route::Structured;
    Controller structured(s, settings);
    settings.route = Route::Paper;
    Controller paper(s, settings);
    ASSERT_EQ(structured.activeRoute(), Route::Structured);
    ASSERT_EQ(paper.activeRoute(), Route::Paper);
    ASSERT_EQ(structured.tryStep(sc.q, sc.v, sc.reference), Status::Ok)
        << describe(structured.lastReport());
    ASSERT_EQ(paper.tryStep(sc.q, sc.v, sc.reference), Status::Ok)
        << describe(paper.lastReport());
    const double tol = routeTolerance(paper.workspace().grasp_jacobian.J_g);
    expectRelClose(structured.aDes(), paper.aDes(), tol, "a_des");
    expectRelClose(structured.tau(), paper.tau(), tol, "tau");
    expectRelClose(structured.lambdaA(), paper.lambdaA(), tol, "lambda_a");
    expectRelClose(structured.lambdaB(), paper.lambdaB(), tol, "lambda_b");
    expectRelClose(structured.lambdaMotion(), paper.lambdaMotion(), tol, "lambda_m");
    expectRelClose(structured.lambdaSqueeze(), paper.lambdaSqueeze(), tol, "lambda_s");
    EXPECT_NEAR(structured.lastReport().pivot, paper.lastReport().pivot,
                1e-12 * std::max(1.0, paper.lastReport().pivot));
  }
}

TEST(StructuredRoute, AgreesWithThePaperRoutePlanar) {
  unsigned seed = 1;
  for (const Case& c : planarCases()) compareRoutes(c, seed++);
}

TEST(StructuredRoute, AgreesWithThePaperRouteBaxter) {
  BIMANUAL_REQUIRE_BAXTER();
  unsigned seed = 5;
  for (const Case& c : baxterCases(2)) compareRoutes(c, seed++);
  compareRoutes(baxterCases(0).front(), 9, /*posture=*/true);
}

TEST(StructuredRoute, AgreesWithThePaperRouteTalos) {
  BIMANUAL_REQUIRE_TALOS();
  unsigned seed = 13;
  for (const Case& c : talosCases(2)) compareRoutes(c, seed++);
  compareRoutes(talosCases(0).front(), 17, /*posture=*/true);
}

// The residuals of what the structured route claims, without the paper's route: eq. (8)
// M_hat a + h_hat = S^T tau + J_g^T lambda_a (M_hat, h_hat formed on request), eq. (2)
// M_o vdot_o + h_o = -G_o^T lambda, the closure (6) differentiated, and the optimality of each
// cost on the family S^T tau = b - J_g^T lambda: J_g S^-1 (W tau + b_tau) = 0 for eq. (13), and
// [I, -G_ab] W_lambda lambda = 0 for eq. (14) (d lambda / d lambda_a = [I; -G_ab^T]).
void checkResiduals(const Case& c, const Variant& var) {
  SCOPED_TRACE(c.name + ", " + var.name);
  SystemModel s = c.system;
  const int nv = s.nv(), k = s.k();
  if (var.non_identity_S) s.setActuation(invertibleActuation(nv));
  const Scenario sc = makeScenario({c.name, s, c.q}, 21);
  Controller ctl(s, var.settings);
  ASSERT_EQ(ctl.activeRoute(), Route::Structured);
  ASSERT_EQ(ctl.tryStep(sc.q, sc.v, sc.reference), Status::Ok) << describe(ctl.lastReport());
  const Workspace& ws = ctl.workspace();
  const Eigen::MatrixXd& S = s.actuation();
  const Eigen::VectorXd& a = ctl.aDes();
  const Eigen::VectorXd& tau = ctl.tau();
  const GraspJacobian& gj = ws.grasp_jacobian;
  // Eq. (8).
  const Eigen::VectorXd lhs = ws.dynamics.M_hat * a + ws.dynamics.h_hat;
  const Eigen::VectorXd rhs = S.transpose() * tau + gj.J_g.transpose() * ctl.lambdaA();
  expectClose(lhs, rhs, 1e-10 * std::max(1.0, lhs.cwiseAbs().maxCoeff()), "eq. (8)");
  // Eq. (2) with vdot_o = J_ob a + Jdot_ob v (eq. 5).
  const Eigen::VectorXd vdot_o = gj.J_ob * a + gj.Jdot_ob_v;
  const Eigen::VectorXd object = ws.dynamics.M_o * vdot_o + ws.dynamics.h_o;
  expectClose(object, -ws.grasp.G_o.transpose() * ctl.lambda(),
              1e-10 * std::max(1.0, object.cwiseAbs().maxCoeff()), "eq. (2)");
  // Closure.
  const Eigen::VectorXd closure = gj.J_g * a + gj.Jdot_g_v;
  EXPECT_LE(closure.cwiseAbs().maxCoeff(), 1e-10 * std::max(1.0, gj.Jdot_g_v.cwiseAbs().maxCoeff()));
  // Optimality.
  if (var.settings.cost == CostKind::Torque) {
    const Eigen::MatrixXd W =
        var.settings.W_tau.size() ? var.settings.W_tau : Eigen::MatrixXd::Identity(nv, nv);
    const Eigen::VectorXd b =
        var.settings.b_tau.size() ? var.settings.b_tau : Eigen::VectorXd::Zero(nv);
    const Eigen::VectorXd grad_tau = W * tau + b;
    const Eigen::VectorXd grad = gj.J_g * S.fullPivLu().solve(grad_tau);
    EXPECT_LE(grad.cwiseAbs().maxCoeff(),
              1e-10 * std::max(1.0, gj.J_g.cwiseAbs().maxCoeff() * grad_tau.cwiseAbs().maxCoeff()))
        << "gradient of eq. (13) along the family: " << grad.transpose();
  } else {
    const Eigen::MatrixXd Wl = var.settings.W_lambda.size() ? var.settings.W_lambda
                                                            : Eigen::MatrixXd::Identity(2 * k, 2 * k);
    Eigen::MatrixXd Et(k, 2 * k);
    Et << Eigen::MatrixXd::Identity(k, k), -gj.G_ab;
    const Eigen::VectorXd grad_lambda = Wl * ctl.lambda();
    const Eigen::VectorXd grad = Et * grad_lambda;
    EXPECT_LE(grad.cwiseAbs().maxCoeff(), 1e-10 * std::max(1.0, grad_lambda.cwiseAbs().maxCoeff()))
        << "gradient of eq. (14) along the family: " << grad.transpose();
  }
  // The dynamics under tau, solved independently (arms and object as two bodies), give a_des
  // and lambda back.
  const ClosedChainSolution sol = solveClosedChain(s, ws, sc.v, tau);
  ASSERT_TRUE(sol.invertible);
  expectClose(sol.a, a, 1e-8 * std::max(1.0, a.cwiseAbs().maxCoeff()), "a from the dynamics");
  expectClose(sol.lambda, ctl.lambda(), 1e-8 * std::max(1.0, ctl.lambda().cwiseAbs().maxCoeff()),
              "lambda from the dynamics");
}

TEST(StructuredRoute, ResidualsOfTheDefiningEquations) {
  std::vector<Case> cases = planarCases();
  if (baxterAvailable()) cases.push_back(baxterCases(0).front());
  if (talosAvailable()) cases.push_back(talosCases(0).front());
  for (const Case& c : cases)
    for (const Variant& var : variants(c.system.nv(), c.system.k())) checkResiduals(c, var);
}

// workspace(), weight() and tau0() after a structured step form the paper's terms at the same
// state and a_des: the same M_hat, h_hat, projector and, for the contact-force cost, W and tau0
// of eq. (15) as the paper's route's step.
TEST(StructuredRoute, InspectionTermsOnRequest) {
  std::vector<Case> cases = {planarPaperCase()};
  if (baxterAvailable()) cases.push_back(baxterCases(0).front());
  for (const Case& c : cases) {
    for (CostKind cost : {CostKind::Torque, CostKind::ContactForce}) {
      SCOPED_TRACE(c.name + (cost == CostKind::Torque ? ", torque" : ", contact force"));
      const Scenario sc = makeScenario(c, 3);
      ControllerSettings settings;
      settings.cost = cost;
      Controller structured(c.system, settings);
      settings.route = Route::Paper;
      Controller paper(c.system, settings);
      ASSERT_EQ(structured.tryStep(sc.q, sc.v, sc.reference), Status::Ok);
      ASSERT_EQ(paper.tryStep(sc.q, sc.v, sc.reference), Status::Ok);
      const Workspace& a = structured.workspace();
      const Workspace& b = paper.workspace();
      expectClose(a.dynamics.M_hat, b.dynamics.M_hat, 0.0, "M_hat");
      expectClose(a.dynamics.h_hat, b.dynamics.h_hat, 0.0, "h_hat");
      expectClose(a.projector.P, b.projector.P, 0.0, "P_QR");
      expectClose(a.projector.R_hat, b.projector.R_hat, 0.0, "R_hat");
      expectClose(a.task.K, b.task.K, 0.0, "K");
      const double scale = std::max(1.0, paper.weight().cwiseAbs().maxCoeff());
      expectClose(structured.weight(), paper.weight(), 1e-9 * scale, "weight");
      expectClose(structured.tau0(), paper.tau0(),
                  1e-9 * std::max(1.0, paper.tau0().cwiseAbs().maxCoeff()), "tau0");
    }
  }
}

// An underactuated S (nu < nv) or a singular square S has no k-dimensional family: the
// structured setting falls back to the paper's route, without error, and says so.
TEST(StructuredRoute, FallsBackToThePaperRouteWithoutAnInvertibleS) {
  const Case c = planarPaperCase();
  const int nv = c.system.nv();
  Eigen::MatrixXd S_under = Eigen::MatrixXd::Identity(nv - 1, nv);
  S_under(0, nv - 1) = 0.5;  // every joint still driven through some actuator
  Eigen::MatrixXd S_singular = Eigen::MatrixXd::Identity(nv, nv);
  S_singular.row(nv - 1) = S_singular.row(0);
  for (const Eigen::MatrixXd& S : {S_under, S_singular}) {
    SCOPED_TRACE("S of shape " + std::to_string(S.rows()) + " x " + std::to_string(S.cols()));
    SystemModel s = c.system;
    s.setActuation(S);
    const Scenario sc = makeScenario({c.name, s, c.q}, 2);
    ControllerSettings settings;
    ASSERT_EQ(settings.route, Route::Structured) << "the default";
    Controller fallback(s, settings);
    EXPECT_EQ(fallback.activeRoute(), Route::Paper);
    settings.route = Route::Paper;
    Controller paper(s, settings);
    const Status st = fallback.tryStep(sc.q, sc.v, sc.reference);
    EXPECT_EQ(st, paper.tryStep(sc.q, sc.v, sc.reference));
    EXPECT_EQ(fallback.lastReport().check, paper.lastReport().check);
    if (st == Status::Ok) expectClose(fallback.tau(), paper.tau(), 0.0, "tau");
  }
  ModelFreeController mf(c.system);
  EXPECT_EQ(mf.activeRoute(), Route::Structured);
  SystemModel s = c.system;
  s.setActuation(S_under);
  EXPECT_EQ(ModelFreeController(s).activeRoute(), Route::Paper);
}

// The model-free controller of eqs. (17)-(20) on both routes: the same tau, estimate H and
// predicted force (14), over steps that go past the delay, from either initial estimate.
void compareModelFree(const Case& c, int delay, InitialEstimate initial,
                      const Eigen::MatrixXd& W_tau, bool non_identity_S) {
  SCOPED_TRACE(c.name + ", delay " + std::to_string(delay) +
               (initial == InitialEstimate::Zero ? ", H_0 = 0" : ", static-hold H_0") +
               (W_tau.size() ? ", full W" : "") + (non_identity_S ? ", S != I" : ""));
  SystemModel rough = c.system;
  rough.setObject(roughObjectMidway(c.system, c.q, 1.5, Eigen::Vector3d(0.02, 0.03, 0.04)));
  if (non_identity_S) rough.setActuation(invertibleActuation(rough.nv()));
  ModelFreeSettings settings;
  settings.delay_steps = delay;
  settings.initial_estimate = initial;
  settings.controller.W_tau = W_tau;
  ModelFreeController structured(rough, settings);
  settings.controller.route = Route::Paper;
  ModelFreeController paper(rough, settings);
  ASSERT_EQ(structured.activeRoute(), Route::Structured);
  ASSERT_EQ(paper.activeRoute(), Route::Paper);
  for (int t = 0; t < delay + 3; ++t) {
    SCOPED_TRACE("step " + std::to_string(t));
    const Scenario sc = makeScenario({c.name, rough, c.q}, 30 + t);
    const Eigen::VectorXd a_measured =
        Eigen::VectorXd::LinSpaced(rough.nv(), -0.5, 0.4) * std::cos(0.7 * t);
    ASSERT_EQ(structured.tryStep(sc.q, sc.v, sc.reference, a_measured), Status::Ok)
        << describe(structured.lastReport());
    ASSERT_EQ(paper.tryStep(sc.q, sc.v, sc.reference, a_measured), Status::Ok)
        << describe(paper.lastReport());
    const double tol = routeTolerance(paper.base().workspace().grasp_jacobian.J_g);
    EXPECT_EQ(structured.estimateReady(), paper.estimateReady());
    expectRelClose(structured.aDes(), paper.aDes(), tol, "a_des");
    expectRelClose(structured.estimate(), paper.estimate(), tol, "H");
    expectRelClose(structured.tau(), paper.tau(), tol, "tau");
    expectRelClose(structured.lambdaPredicted(), paper.lambdaPredicted(), tol, "lambda_hat");
  }
  EXPECT_TRUE(structured.estimateReady());
}

TEST(StructuredRoute, ModelFreeAgreesWithThePaperRoute) {
  std::vector<Case> cases = {planarPaperCase()};
  if (baxterAvailable()) cases.push_back(baxterCases(0).front());
  if (talosAvailable()) cases.push_back(talosCases(0).front());
  for (const Case& c : cases) {
    const Eigen::MatrixXd none, W = randomSpd(c.system.nv(), 31);
    for (InitialEstimate e : {InitialEstimate::Zero, InitialEstimate::StaticHold}) {
      compareModelFree(c, 1, e, none, false);
      compareModelFree(c, 3, e, none, false);
    }
    compareModelFree(c, 2, InitialEstimate::StaticHold, W, false);
    compareModelFree(c, 2, InitialEstimate::Zero, W, true);
  }
}

// Near the stretched-arm singularity of the planar system (K = [J_g; J_ob] of rank 5 at eps = 0),
// both routes give the same status and check at every distance, with the same pivots, except
// where the paper's route fails its own tests of J = [J_a; J_b] (HandJacobianConditioning of the
// contact-force cost, HandJacobianRank of the model-free eq. (14)): the structured route forms
// neither W_c nor a QR of J, and K = T J has J's rank.
TEST(StructuredRoute, SameReportNearASingularGrasp) {
  PlanarPaperParameters p = PlanarPaperParameters::paper();
  p.q0 << M_PI / 2, 0.0, 0.0, 2 * M_PI / 3, -M_PI / 3, M_PI / 3;
  const SystemModel s = paperPlanarSystem(p);
  const Eigen::VectorXd q_sing = p.q0, v = Eigen::VectorXd::Zero(6);
  Eigen::VectorXd d(6);
  d << 1.0, -0.7, 0.4, 0.3, -0.2, 0.5;
  d.normalize();
  const ObjectReference ref = holdReference(s, q_sing);
  int n_flagged = 0, n_ok = 0, n_band = 0;
  for (int variant = 0; variant < 3; ++variant) {
    ControllerSettings settings;
    settings.cost = variant == 1 ? CostKind::ContactForce : CostKind::Torque;
    Controller structured(s, settings);
    ModelFreeController mf_structured(s);
    settings.route = Route::Paper;
    Controller paper(s, settings);
    ModelFreeSettings mf_settings;
    mf_settings.controller.route = Route::Paper;
    ModelFreeController mf_paper(s, mf_settings);
    for (double e = -1; e >= -16; e -= 0.25) {
      const double eps = e < -15.9 ? 0.0 : std::pow(10.0, e);
      SCOPED_TRACE("variant " + std::to_string(variant) + ", eps = " + std::to_string(eps));
      const Eigen::VectorXd q = q_sing + eps * d;
      const bool mf = variant == 2;
      const Status a = mf ? mf_structured.tryStep(q, v, ref, v) : structured.tryStep(q, v, ref);
      const Status b = mf ? mf_paper.tryStep(q, v, ref, v) : paper.tryStep(q, v, ref);
      const StepReport& ra = mf ? mf_structured.lastReport() : structured.lastReport();
      const StepReport& rb = mf ? mf_paper.lastReport() : paper.lastReport();
      EXPECT_NEAR(ra.pivot, rb.pivot, 1e-12 * std::max(1.0, rb.pivot));
      if (rb.check == Check::HandJacobianConditioning || rb.check == Check::HandJacobianRank) {
        // The paper's route's own tests of J = [J_a; J_b] (eqs. (14)-(15)), which the
        // structured route replaces by the rank test of K = T J (T invertible): in the band
        // where J's pivot is below the paper's bound but K's is above rank_tolerance, the
        // structured route answers, and its answer is valid.
        EXPECT_EQ(a, Status::Ok) << describe(ra);
        EXPECT_TRUE((mf ? mf_structured.tau() : structured.tau()).allFinite());
        ++n_band;
        continue;
      }
      EXPECT_EQ(a, b) << describe(ra) << " | " << describe(rb);
      EXPECT_EQ(ra.check, rb.check);
      EXPECT_EQ(ra.received, rb.received);
      (a == Status::Ok ? n_ok : n_flagged) += 1;
    }
  }
  EXPECT_GT(n_ok, 0);
  EXPECT_GT(n_flagged, 0);
  EXPECT_LT(n_band, n_ok + n_flagged) << "the band of J-only checks is the exception";
}

// The Householder kernel of the structured route against Eigen's HouseholderQR: the same |R|
// (signs per row may differ), Q^T A = [R; 0], and Q Q^T x = x.
TEST(StructuredRoute, HouseholderKernelIsAQr) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (const auto& [rows, cols] : {std::pair{14, 12}, std::pair{6, 6}, std::pair{9, 3}}) {
    SCOPED_TRACE(std::to_string(rows) + " x " + std::to_string(cols));
    Eigen::MatrixXd A(rows, cols);
    for (int i = 0; i < rows; ++i)
      for (int j = 0; j < cols; ++j) A(i, j) = u(rng);
    Eigen::MatrixXd QR = A;
    Eigen::VectorXd hc(cols);
    householderQrInPlace(QR, hc);
    const Eigen::HouseholderQR<Eigen::MatrixXd> eigen(A);
    const Eigen::MatrixXd R = QR.topRows(cols).triangularView<Eigen::Upper>();
    const Eigen::MatrixXd R_eigen = eigen.matrixQR().topRows(cols).triangularView<Eigen::Upper>();
    expectClose(R.cwiseAbs(), R_eigen.cwiseAbs(), 1e-13, "|R|");
    for (int j = 0; j < cols; ++j) {
      Eigen::VectorXd x = A.col(j);
      applyQTranspose(QR, hc, cols, x);
      Eigen::VectorXd expected = Eigen::VectorXd::Zero(rows);
      expected.head(cols) = R.col(j);
      expectClose(x, expected, 1e-13, "Q^T a_j");
      applyQ(QR, hc, cols, x);
      expectClose(x, A.col(j), 1e-13, "Q Q^T a_j");
    }
  }
}

}  // namespace
}  // namespace bimanual::testing
