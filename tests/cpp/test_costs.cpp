// The costs that resolve the torque redundancy, [Shahbazi] section III-B: the analytic tau of
// eq. (10) is the optimum of the equality-constrained QP, for the torque cost (13) (Theorem 1)
// and for the contact-force cost (14)-(15).
#include "test_helpers.hpp"

#include <Eigen/LU>
#include <Eigen/QR>

namespace bimanual::testing {
namespace {

struct Qp {
  Eigen::MatrixXd A;  ///< (nv - k, nu) P S^T
  Eigen::VectorXd d;  ///< (nv - k) P (M_hat a + h_hat)
};

Qp constraintOf(const Controller& ctl) {
  const Workspace& ws = ctl.workspace();
  const Eigen::MatrixXd& P = ws.projector.P;
  return {P * ctl.system().actuation().transpose(),
          P * (ws.dynamics.M_hat * ctl.aDes() + ws.dynamics.h_hat)};
}

/// lambda(tau) = lambda0 - B tau: the contact force that eq. (1) gives for a feasible tau,
/// from a least-squares solve of J^T lambda = M a + h - S^T tau (independent of eq. (14)'s C).
void contactForceMap(const Controller& ctl, Eigen::VectorXd& lambda0, Eigen::MatrixXd& B) {
  const RobotTerms& r = ctl.workspace().robot;
  const Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(r.J.transpose());
  lambda0 = qr.solve(r.M * ctl.aDes() + r.h);
  B = qr.solve(ctl.system().actuation().transpose());
}

/// Dense KKT solve of min 1/2 tau^T H tau + g^T tau s.t. A tau = d.
Eigen::VectorXd solveQp(const Eigen::MatrixXd& H, const Eigen::VectorXd& g, const Qp& qp) {
  const Eigen::Index nu = H.rows(), m = qp.A.rows();
  Eigen::MatrixXd K = Eigen::MatrixXd::Zero(nu + m, nu + m);
  K.topLeftCorner(nu, nu) = H;
  K.topRightCorner(nu, m) = qp.A.transpose();
  K.bottomLeftCorner(m, nu) = qp.A;
  Eigen::VectorXd rhs(nu + m);
  rhs << -g, qp.d;
  const Eigen::FullPivLU<Eigen::MatrixXd> lu(K);
  EXPECT_TRUE(lu.isInvertible()) << "the QP's KKT matrix is regular";
  return lu.solve(rhs).head(nu);
}

// Torque cost: min 1/2 tau^T W tau + b^T tau s.t. P S^T tau = P (M_hat a + h_hat).
void checkTorqueCostOptimal(const Case& c) {
  SCOPED_TRACE(c.name);
  const SystemModel& s = c.system;
  ControllerSettings settings;
  settings.W_tau = randomSpd(s.nu(), 21);
  settings.b_tau = Eigen::VectorXd::LinSpaced(s.nu(), -3.0, 2.0);
  const auto ctl = steppedController(c, makeScenario(c, 8), settings);
  const Eigen::VectorXd& tau = ctl->tau();
  const Qp qp = constraintOf(*ctl);
  const double scale = std::max(1.0, tau.cwiseAbs().maxCoeff());
  expectClose(qp.A * tau, qp.d, 1e-9 * scale, "feasible: A tau = d");
  // KKT: W tau + b = A^T mu, i.e. the gradient lies in the row space of A = P S^T.
  const Eigen::VectorXd grad = settings.W_tau * tau + settings.b_tau;
  const Eigen::VectorXd mu = (qp.A * qp.A.transpose()).llt().solve(qp.A * grad);
  expectClose(grad - qp.A.transpose() * mu, Eigen::VectorXd::Zero(s.nu()), 1e-9 * scale,
              "W tau + b - A^T mu");
  // A generic dense QP solve gives the same tau.
  expectClose(solveQp(settings.W_tau, settings.b_tau, qp), tau, 1e-9 * scale, "tau vs dense QP");
}

// Contact-force cost: min 1/2 lambda^T W_lambda lambda over the feasible torques.
void checkContactCostOptimal(const Case& c, const Eigen::MatrixXd& W_lambda) {
  SCOPED_TRACE(c.name);
  const SystemModel& s = c.system;
  ControllerSettings settings;
  settings.cost = CostKind::ContactForce;
  settings.W_lambda = W_lambda;
  const auto ctl = steppedController(c, makeScenario(c, 9), settings);
  const Eigen::VectorXd& tau = ctl->tau();
  const Qp qp = constraintOf(*ctl);
  Eigen::VectorXd lambda0;
  Eigen::MatrixXd B;
  contactForceMap(*ctl, lambda0, B);
  const double scale = std::max(1.0, tau.cwiseAbs().maxCoeff());
  expectClose(lambda0 - B * tau, ctl->lambda(), 1e-9 * std::max(1.0, ctl->lambda().norm()),
              "lambda(tau) vs controller");
  const auto cost = [&](const Eigen::VectorXd& t) {
    const Eigen::VectorXd l = lambda0 - B * t;
    return 0.5 * l.dot(W_lambda * l);
  };
  // Dense QP: H = B^T W B, g = -B^T W lambda0.
  const Eigen::VectorXd tau_qp =
      solveQp(B.transpose() * W_lambda * B, -B.transpose() * W_lambda * lambda0, qp);
  expectClose(tau_qp, tau, 1e-8 * scale, "tau vs dense QP");
  // No feasible perturbation (null space of P S^T) decreases the cost.
  const Eigen::MatrixXd N = nullSpaceBasis(qp.A);
  ASSERT_EQ(N.cols(), s.nu() - (s.nv() - s.k()));
  const double f0 = cost(tau);
  std::mt19937 rng(31);
  std::normal_distribution<double> n01;
  for (int trial = 0; trial < 20; ++trial) {
    Eigen::VectorXd z(N.cols());
    for (Eigen::Index i = 0; i < z.size(); ++i) z[i] = n01(rng);
    for (double step : {1e-3, 1e-1, 10.0}) {
      const Eigen::VectorXd dtau = step * N * z;
      EXPECT_GE(cost(tau + dtau), f0 - 1e-9 * std::max(1.0, f0)) << "step " << step;
      EXPECT_GE(cost(tau - dtau), f0 - 1e-9 * std::max(1.0, f0)) << "step " << step;
    }
  }
  // The gradient along the feasible directions vanishes.
  const Eigen::VectorXd grad = -B.transpose() * (W_lambda * (lambda0 - B * tau));
  expectClose(N.transpose() * grad, Eigen::VectorXd::Zero(N.cols()),
              1e-8 * std::max(1.0, ctl->lambda().squaredNorm()), "N^T grad");
}

// Eq. (15): the contact-force cost as a torque cost, W_tau = S W_c S^T + alpha A^T A,
// b_tau = -S W_c (M a + h), W_c = C^T W_lambda C.
void checkEquationFifteen(const Case& c) {
  SCOPED_TRACE(c.name);
  const SystemModel& s = c.system;
  ControllerSettings settings;
  settings.cost = CostKind::ContactForce;
  settings.W_lambda = randomSpd(2 * s.k(), 4);
  const auto ctl = steppedController(c, makeScenario(c, 10), settings);
  const Workspace& ws = ctl->workspace();
  const Eigen::MatrixXd& S = s.actuation();
  const Eigen::MatrixXd& C = ws.hand_qr.C;
  const Eigen::MatrixXd W_c = C.transpose() * settings.W_lambda * C;
  const Eigen::MatrixXd SWcSt = S * W_c * S.transpose();
  const Qp qp = constraintOf(*ctl);
  const double alpha = SWcSt.trace() / s.nu();
  EXPECT_NEAR(ws.contact_cost.alpha, alpha, 1e-12 * alpha);
  expectClose(ctl->weight(), SWcSt + alpha * qp.A.transpose() * qp.A, 1e-10 * alpha, "W_tau (15)");
  expectClose(ctl->tau0(), S * W_c * (ws.robot.M * ctl->aDes() + ws.robot.h),
              1e-9 * std::max(1.0, ctl->tau0().norm()), "tau0 = -b_tau (15)");
}

// Each cost's solution is the better one for its own objective.
void checkEachCostWinsItsObjective(const Case& c) {
  SCOPED_TRACE(c.name);
  const Scenario sc = makeScenario(c, 12);
  ControllerSettings torque_settings, contact_settings;
  contact_settings.cost = CostKind::ContactForce;
  const auto torque = steppedController(c, sc, torque_settings);
  const auto contact = steppedController(c, sc, contact_settings);
  const Eigen::MatrixXd W = Eigen::MatrixXd::Identity(c.system.nu(), c.system.nu());
  const double tWt_torque = torque->tau().dot(W * torque->tau());
  const double tWt_contact = contact->tau().dot(W * contact->tau());
  const double ll_torque = torque->lambda().squaredNorm();
  const double ll_contact = contact->lambda().squaredNorm();
  EXPECT_LT(tWt_torque, tWt_contact) << "min-tau solution has the smaller tau^T W tau";
  EXPECT_LT(ll_contact, ll_torque) << "min-lambda solution has the smaller lambda^T lambda";
  ::testing::Test::RecordProperty(c.name + " tau^T tau (torque, contact)",
                 std::to_string(tWt_torque) + ", " + std::to_string(tWt_contact));
  ::testing::Test::RecordProperty(c.name + " lambda^T lambda (torque, contact)",
                 std::to_string(ll_torque) + ", " + std::to_string(ll_contact));
}

TEST(Costs, TorqueCostSolutionIsQpOptimumPlanar) {
  for (const Case& c : planarCases()) checkTorqueCostOptimal(c);
}

TEST(Costs, TorqueCostSolutionIsQpOptimumBaxter) {
  BIMANUAL_REQUIRE_BAXTER();
  for (const Case& c : baxterCases()) checkTorqueCostOptimal(c);
}

TEST(Costs, ContactForceCostSolutionIsQpOptimumPlanar) {
  for (const Case& c : planarCases()) {
    checkContactCostOptimal(c, Eigen::MatrixXd::Identity(6, 6));
    checkContactCostOptimal(c, randomSpd(6, 2));
  }
}

TEST(Costs, ContactForceCostSolutionIsQpOptimumBaxter) {
  BIMANUAL_REQUIRE_BAXTER();
  for (const Case& c : baxterCases()) {
    checkContactCostOptimal(c, Eigen::MatrixXd::Identity(12, 12));
    checkContactCostOptimal(c, randomSpd(12, 2));
  }
}

TEST(Costs, ContactForceCostAsTorqueCostPlanar) {
  for (const Case& c : planarCases()) checkEquationFifteen(c);
}

TEST(Costs, ContactForceCostAsTorqueCostBaxter) {
  BIMANUAL_REQUIRE_BAXTER();
  for (const Case& c : baxterCases()) checkEquationFifteen(c);
}

TEST(Costs, EachCostWinsItsObjectivePlanar) {
  for (const Case& c : planarCases()) checkEachCostWinsItsObjective(c);
}

TEST(Costs, EachCostWinsItsObjectiveBaxter) {
  BIMANUAL_REQUIRE_BAXTER();
  for (const Case& c : baxterCases()) checkEachCostWinsItsObjective(c);
}

}  // namespace
}  // namespace bimanual::testing
