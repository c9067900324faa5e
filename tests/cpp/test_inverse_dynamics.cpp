// The analytic inverse dynamics of [Shahbazi] eq. (10) at a control step: the residuals of the
// defining equations (1), (2), (8) and of the constraint (6) differentiated, and a second route to
// the same (a, lambda): the closed chain solved as two bodies (arms + object) by a dense KKT system
// fed with the controller's tau.
#include "test_helpers.hpp"

namespace bimanual::testing {
namespace {

ControllerSettings withCost(CostKind cost) {
  ControllerSettings s;
  s.cost = cost;
  return s;
}

void checkResiduals(const Case& c, CostKind cost) {
  SCOPED_TRACE(c.name + (cost == CostKind::Torque ? ", torque cost" : ", contact-force cost"));
  const SystemModel& s = c.system;
  const int k = s.k();
  const Scenario sc = makeScenario(c);
  const auto ctl = steppedController(c, sc, withCost(cost));
  const Workspace& ws = ctl->workspace();
  const RobotTerms& r = ws.robot;
  const GraspMap& g = ws.grasp;
  const GraspJacobian& gj = ws.grasp_jacobian;
  const Eigen::VectorXd& a = ctl->aDes();
  const Eigen::VectorXd& tau = ctl->tau();
  const Eigen::VectorXd& lambda = ctl->lambda();
  const Eigen::MatrixXd St = s.actuation().transpose();
  ASSERT_TRUE(a.allFinite());
  ASSERT_EQ(tau.size(), s.nu());
  ASSERT_EQ(lambda.size(), 2 * k);
  EXPECT_GT(sc.v.norm(), 0.1);
  EXPECT_GT(a.norm(), 1e-3);
  expectClose(lambda.head(k), ctl->lambdaA(), 0.0, "lambda = [lambda_a; lambda_b]");
  expectClose(lambda.tail(k), ctl->lambdaB(), 0.0, "lambda = [lambda_a; lambda_b]");

  // Eq. (1): M a + h = S^T tau + J^T lambda.
  expectClose(r.M * a + r.h - St * tau - r.J.transpose() * lambda, Eigen::VectorXd::Zero(s.nv()),
              1e-9, "eq. (1) residual");
  // Eq. (2): M_o vdot_o + h_o = -G_o^T lambda, vdot_o = J_ob a + Jdot_ob v (eq. 5), with the
  // test's own Newton-Euler terms.
  Eigen::MatrixXd M_o;
  Eigen::VectorXd h_o;
  objectNewtonEuler(s, g.R_o, g.v_o, M_o, h_o);
  const Eigen::VectorXd vdot_o = gj.J_ob * a + gj.Jdot_ob_v;
  expectClose(M_o * vdot_o + h_o + g.G_o.transpose() * lambda, Eigen::VectorXd::Zero(k), 1e-9,
              "eq. (2) residual");
  expectClose(ws.contact.vdot_o, vdot_o, 1e-12, "vdot_o");
  // Eq. (8): M_hat a + h_hat = S^T tau + J_g^T lambda_a.
  expectClose(ws.dynamics.M_hat * a + ws.dynamics.h_hat - St * tau -
                  gj.J_g.transpose() * ctl->lambdaA(),
              Eigen::VectorXd::Zero(s.nv()), 1e-9, "eq. (8) residual");
  // Eq. (6) differentiated: J_g a + Jdot_g v = 0.
  expectClose(gj.J_g * a + gj.Jdot_g_v, Eigen::VectorXd::Zero(k), 1e-9, "J_g a + Jdot_g v");
  // Eq. (9): the projected dynamics hold without the contact force.
  const Eigen::MatrixXd& P = ws.projector.P;
  expectClose(P * St * tau, P * (ws.dynamics.M_hat * a + ws.dynamics.h_hat), 1e-9,
              "eq. (9): P S^T tau = P (M_hat a + h_hat)");
}

// Two routes: the controller's tau fed to the closed chain solved as two bodies gives back
// a_des and lambda.
void checkKktRoute(const Case& c, CostKind cost) {
  SCOPED_TRACE(c.name + (cost == CostKind::Torque ? ", torque cost" : ", contact-force cost"));
  const SystemModel& s = c.system;
  const Scenario sc = makeScenario(c, 7);
  const auto ctl = steppedController(c, sc, withCost(cost));
  const ClosedChainSolution sol = solveClosedChain(s, ctl->workspace(), sc.v, ctl->tau());
  ASSERT_TRUE(sol.invertible) << "the two-body KKT system is square and regular";
  EXPECT_LT(sol.residual, 1e-10);
  expectClose(sol.a, ctl->aDes(), 1e-8, "a (KKT) vs a_des");
  expectClose(sol.lambda, ctl->lambda(), 1e-8, "lambda (KKT) vs controller");
  expectClose(sol.vdot_o, ctl->workspace().contact.vdot_o, 1e-8, "vdot_o (KKT) vs controller");
}

TEST(InverseDynamics, ResidualsPlanar) {
  for (const Case& c : planarCases()) {
    checkResiduals(c, CostKind::Torque);
    checkResiduals(c, CostKind::ContactForce);
  }
}

TEST(InverseDynamics, ResidualsBaxter) {
  BIMANUAL_REQUIRE_BAXTER();
  for (const Case& c : baxterCases()) {
    checkResiduals(c, CostKind::Torque);
    checkResiduals(c, CostKind::ContactForce);
  }
}

TEST(InverseDynamics, TwoBodyKktGivesBackDesiredMotionPlanar) {
  for (const Case& c : planarCases()) {
    checkKktRoute(c, CostKind::Torque);
    checkKktRoute(c, CostKind::ContactForce);
  }
}

TEST(InverseDynamics, TwoBodyKktGivesBackDesiredMotionBaxter) {
  BIMANUAL_REQUIRE_BAXTER();
  for (const Case& c : baxterCases()) {
    checkKktRoute(c, CostKind::Torque);
    checkKktRoute(c, CostKind::ContactForce);
  }
}

// Eq. (10) as printed, with the reference weighted inverse, equals the real-time factorisation.
TEST(InverseDynamics, RealTimeFactorisationMatchesPrintedFormula) {
  const Case c = planarPaperCase();
  ControllerSettings settings;
  settings.W_tau = randomSpd(c.system.nu(), 9);
  settings.b_tau = Eigen::VectorXd::LinSpaced(c.system.nu(), 1.0, -1.0);
  const auto ctl = steppedController(c, makeScenario(c), settings);
  const Workspace& ws = ctl->workspace();
  const Eigen::MatrixXd A = ws.projector.P * c.system.actuation().transpose();
  const Eigen::MatrixXd A_sharp = weightedPseudoInverse(A, settings.W_tau);
  // The W-weighted inverse of a full-row-rank A is W^-1 A^T (A W^-1 A^T)^-1.
  const Eigen::MatrixXd Winv = settings.W_tau.inverse();
  expectClose(A_sharp, Winv * A.transpose() * (A * Winv * A.transpose()).inverse(), 1e-11,
              "A^# = W^-1 A^T (A W^-1 A^T)^-1");
  const Eigen::VectorXd d = ws.projector.P * (ws.dynamics.M_hat * ctl->aDes() + ws.dynamics.h_hat);
  const Eigen::MatrixXd I = Eigen::MatrixXd::Identity(c.system.nu(), c.system.nu());
  const Eigen::VectorXd tau = A_sharp * d + (I - A_sharp * A) * Winv * (-settings.b_tau);
  expectClose(ctl->tau(), tau, 1e-10, "eq. (10)");
}

}  // namespace
}  // namespace bimanual::testing
