// The split of the contact force of [Shahbazi] eq. (16) into a motion-inducing part lambda_m and
// an internal (squeeze) part lambda_s with G_o^T lambda_s = 0.
#include "test_helpers.hpp"

namespace bimanual::testing {
namespace {

ControllerSettings withCost(CostKind cost) {
  ControllerSettings s;
  s.cost = cost;
  return s;
}

void checkSplit(const Case& c, CostKind cost) {
  SCOPED_TRACE(c.name + (cost == CostKind::Torque ? ", torque cost" : ", contact-force cost"));
  const int k = c.system.k();
  const auto ctl = steppedController(c, makeScenario(c, 5), withCost(cost));
  const Eigen::MatrixXd& G_o = ctl->workspace().grasp.G_o;
  const Eigen::VectorXd& lm = ctl->lambdaMotion();
  const Eigen::VectorXd& ls = ctl->lambdaSqueeze();
  expectClose(G_o.transpose() * ls, Eigen::VectorXd::Zero(k), 1e-10, "G_o^T lambda_s");
  expectClose(lm + ls, ctl->lambda(), 1e-12, "lambda_m + lambda_s = lambda");
  expectClose(G_o.transpose() * lm, G_o.transpose() * ctl->lambda(), 1e-10,
              "G_o^T lambda_m = G_o^T lambda");
  // lambda_m is in range(G_o) and lambda_s orthogonal to it.
  const Eigen::VectorXd y = G_o.colPivHouseholderQr().solve(lm);
  expectClose(G_o * y, lm, 1e-10, "lambda_m in range(G_o)");
  EXPECT_LT(std::abs(lm.dot(ls)), 1e-9 * std::max(1.0, lm.squaredNorm()));
}

// The motion part depends only on the object's motion, not on how the redundancy is resolved.
void checkMotionPartIndependentOfCost(const Case& c) {
  SCOPED_TRACE(c.name);
  const Scenario sc = makeScenario(c, 6);
  const auto torque = steppedController(c, sc, withCost(CostKind::Torque));
  const auto contact = steppedController(c, sc, withCost(CostKind::ContactForce));
  expectClose(torque->aDes(), contact->aDes(), 1e-12, "a_des of both costs");
  expectClose(torque->lambdaMotion(), contact->lambdaMotion(), 1e-9, "lambda_m of both costs");
  EXPECT_GT((torque->lambdaSqueeze() - contact->lambdaSqueeze()).norm(), 1e-6)
      << "the costs choose different squeeze forces";
}

TEST(ForceDecomposition, SqueezeHasNoNetWrenchPlanar) {
  for (const Case& c : planarCases()) {
    checkSplit(c, CostKind::Torque);
    checkSplit(c, CostKind::ContactForce);
  }
}

TEST(ForceDecomposition, SqueezeHasNoNetWrenchBaxter) {
  BIMANUAL_REQUIRE_BAXTER();
  for (const Case& c : baxterCases()) {
    checkSplit(c, CostKind::Torque);
    checkSplit(c, CostKind::ContactForce);
  }
}

TEST(ForceDecomposition, MotionPartIndependentOfCostPlanar) {
  for (const Case& c : planarCases()) checkMotionPartIndependentOfCost(c);
}

TEST(ForceDecomposition, MotionPartIndependentOfCostBaxter) {
  BIMANUAL_REQUIRE_BAXTER();
  for (const Case& c : baxterCases()) checkMotionPartIndependentOfCost(c);
}

// On the paper's planar system (nv = 2k) every squeeze force is reachable, so minimising
// lambda^T lambda (W_lambda = I) removes it entirely.
TEST(ForceDecomposition, ContactForceCostRemovesSqueezePlanar) {
  for (const Case& c : planarCases()) {
    SCOPED_TRACE(c.name);
    for (unsigned seed : {1u, 2u}) {
      const auto ctl = steppedController(c, makeScenario(c, seed), withCost(CostKind::ContactForce));
      expectClose(ctl->lambdaSqueeze(), Eigen::VectorXd::Zero(6), 1e-9, "lambda_s");
      EXPECT_GT(ctl->lambda().norm(), 1.0);
    }
  }
}

}  // namespace
}  // namespace bimanual::testing
