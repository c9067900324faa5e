// The assembly of a control step, and its split point after the Pinocchio terms: step(q, v, r),
// computeRobotTerms(q, v) + stepFromRobotTerms(r), and computeTerms + computeDesiredAcceleration +
// computeTorque give the same tau and forces bit for bit, for both costs.
#include "test_helpers.hpp"

namespace bimanual::testing {
namespace {

/// Every output of the last step, stacked: tau, a_des, lambda, lambda_m, lambda_s.
Eigen::VectorXd outputs(const Controller& c) {
  const Eigen::Index nu = c.tau().size(), nv = c.aDes().size(), n2k = c.lambda().size();
  Eigen::VectorXd x(nu + nv + 3 * n2k);
  x << c.tau(), c.aDes(), c.lambda(), c.lambdaMotion(), c.lambdaSqueeze();
  return x;
}

void expectBitwiseEqual(const Eigen::VectorXd& a, const Eigen::VectorXd& b,
                        const std::string& name) {
  ASSERT_EQ(a.size(), b.size()) << name;
  EXPECT_TRUE(a.allFinite()) << name;
  // operator== on the coefficients: the same doubles, not merely close ones.
  EXPECT_TRUE((a.array() == b.array()).all()) << name << ": max |a - b| = "
                                              << (a - b).cwiseAbs().maxCoeff();
}

void checkSplitRoute(const Case& c, CostKind cost) {
  SCOPED_TRACE(c.name + (cost == CostKind::Torque ? ", torque cost" : ", contact-force cost"));
  ControllerSettings settings;
  settings.cost = cost;
  Controller whole(c.system, settings), split(c.system, settings), stages(c.system, settings);
  for (unsigned seed : {1u, 2u, 3u}) {
    const Scenario sc = makeScenario(c, seed);
    whole.step(sc.q, sc.v, sc.reference);
    split.computeRobotTerms(sc.q, sc.v);
    const Eigen::VectorXd& tau = split.stepFromRobotTerms(sc.reference);
    EXPECT_EQ(&tau, &split.tau()) << "stepFromRobotTerms returns the stored tau";
    stages.computeTerms(sc.q, sc.v);
    stages.computeTorque(stages.computeDesiredAcceleration(sc.reference));
    expectBitwiseEqual(outputs(split), outputs(whole), "split route vs step");
    expectBitwiseEqual(outputs(stages), outputs(whole), "stage by stage vs step");
    // The robot terms of the split route are Pinocchio's, as in computeTerms.
    EXPECT_TRUE(split.workspace().robot.M == whole.workspace().robot.M);
    EXPECT_TRUE(split.workspace().grasp_jacobian.J_g == whole.workspace().grasp_jacobian.J_g);
  }
  // stepFromRobotTerms again on the same robot terms repeats the step exactly.
  const Eigen::VectorXd first = outputs(split);
  const Scenario sc = makeScenario(c, 3);
  split.stepFromRobotTerms(sc.reference);
  expectBitwiseEqual(outputs(split), first, "stepFromRobotTerms twice");
}

TEST(Controller, SplitRouteIsStepPlanar) {
  for (const Case& c : planarCases()) {
    checkSplitRoute(c, CostKind::Torque);
    checkSplitRoute(c, CostKind::ContactForce);
  }
}

TEST(Controller, SplitRouteIsStepBaxter) {
  BIMANUAL_REQUIRE_BAXTER();
  for (const Case& c : baxterCases(1)) {
    checkSplitRoute(c, CostKind::Torque);
    checkSplitRoute(c, CostKind::ContactForce);
  }
}

// computeRobotTerms fills only the arms' terms: the torque still needs the rest of section II.
TEST(Controller, RobotTermsAloneDoNotEnableTheTorque) {
  const Case c = planarPaperCase();
  Controller ctl(c.system);
  const Scenario sc = makeScenario(c);
  ctl.step(sc.q, sc.v, sc.reference);
  ctl.computeRobotTerms(sc.q, sc.v);
  EXPECT_THROW(ctl.computeTorque(ctl.aDes()), CallOrderError);
  EXPECT_THROW(ctl.computeDesiredAcceleration(sc.reference), CallOrderError);
  ctl.stepFromRobotTerms(sc.reference);
  EXPECT_NO_THROW(ctl.computeTorque(ctl.workspace().task.a_des));
}

}  // namespace
}  // namespace bimanual::testing
