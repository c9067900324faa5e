// The virtual force sensor: lambda from [Shahbazi] eq. (12) for lambda_a and eq. (2) for lambda_b,
// against eq. (14), lambda = C (M a + h - S^T tau) from the arms' dynamics alone.
#include "test_helpers.hpp"

namespace bimanual::testing {
namespace {

void checkTwoRoutes(const Case& c, CostKind cost) {
  SCOPED_TRACE(c.name + (cost == CostKind::Torque ? ", torque cost" : ", contact-force cost"));
  const SystemModel& s = c.system;
  ControllerSettings settings;
  settings.cost = cost;
  const auto ctl = steppedController(c, makeScenario(c, 3), settings);
  const Workspace& ws = ctl->workspace();
  HandJacobianQR f(s.nv(), s.k());
  computeHandJacobianQR(ws.robot.J, 1e-9, f);
  Eigen::VectorXd scratch(s.nv()), lambda(2 * s.k());
  computeContactForceFromArms(f, ws.robot.M, ws.robot.h, s.actuation(), ctl->aDes(), ctl->tau(),
                              scratch, lambda);
  expectClose(lambda, ctl->lambda(), 1e-9, "eq. (14) vs eqs. (12) + (2)");
  // C is a left inverse of J^T: C J^T = I.
  expectClose(f.C * ws.robot.J.transpose(), Eigen::MatrixXd::Identity(2 * s.k(), 2 * s.k()), 1e-11,
              "C J^T");
  EXPECT_GT(ctl->lambda().norm(), 1e-2);
}

TEST(ContactForce, ObjectModelRouteEqualsArmsRoutePlanar) {
  for (const Case& c : planarCases()) {
    checkTwoRoutes(c, CostKind::Torque);
    checkTwoRoutes(c, CostKind::ContactForce);
  }
}

TEST(ContactForce, ObjectModelRouteEqualsArmsRouteBaxter) {
  BIMANUAL_REQUIRE_BAXTER();
  for (const Case& c : baxterCases()) {
    checkTwoRoutes(c, CostKind::Torque);
    checkTwoRoutes(c, CostKind::ContactForce);
  }
}

// A static hold of the paper's 2 kg object: it presses on the hands with its weight,
// G_o^T lambda = -h_o = (0, -m g, 0) in the plane (gravity along -y).
TEST(ContactForce, StaticHoldCarriesTheWeightPlanar) {
  const Case c = planarPaperCase();
  Controller ctl(c.system);
  ctl.step(c.q, Eigen::VectorXd::Zero(6), holdReference(c.system, c.q));
  expectClose(ctl.aDes(), Eigen::VectorXd::Zero(6), 1e-12, "a_des at a static hold");
  const Eigen::VectorXd net = ctl.workspace().grasp.G_o.transpose() * ctl.lambda();
  expectClose(net, Eigen::Vector3d(0, -2.0 * 9.81, 0), 1e-9, "G_o^T lambda = h_o");
}

}  // namespace
}  // namespace bimanual::testing
