// The object's Newton-Euler terms M_o, h_o of [Shahbazi] eq. (2) and the combined dynamics
// M_hat, h_hat of eq. (8).
#include "test_helpers.hpp"

namespace bimanual::testing {
namespace {

void checkCombinedDynamics(const Case& c) {
  SCOPED_TRACE(c.name);
  const SystemModel& s = c.system;
  const Eigen::VectorXd v = consistentVelocity(s, c.q, 4, 0.8);
  Workspace ws(s);
  computeKinematics(s, ws, c.q, v);
  const CombinedDynamics& cd = ws.dynamics;
  const GraspJacobian& gj = ws.grasp_jacobian;
  Eigen::MatrixXd M_o;
  Eigen::VectorXd h_o;
  objectNewtonEuler(s, ws.grasp.R_o, ws.grasp.v_o, M_o, h_o);
  expectClose(cd.M_o, M_o, 1e-14, "M_o, eq. (2)");
  expectClose(cd.h_o, h_o, 1e-13, "h_o, eq. (2)");
  const Eigen::MatrixXd M_hat = ws.robot.M + gj.J_ob.transpose() * M_o * gj.J_ob;
  const Eigen::VectorXd h_hat = ws.robot.h + gj.J_ob.transpose() * (h_o + M_o * gj.Jdot_ob_v);
  expectClose(cd.M_hat, M_hat, 1e-12, "M_hat, eq. (8)");
  expectClose(cd.h_hat, h_hat, 1e-11, "h_hat, eq. (8)");
  // M_hat = M + J_b^T G_ob^-T M_o G_ob^-1 J_b, the printed form.
  const Eigen::MatrixXd G_ob_inv = leverMatrix(s.taskSpace(), ws.grasp.p_ob).inverse();
  expectClose(cd.M_hat,
              ws.robot.M + ws.robot.J_b.transpose() * G_ob_inv.transpose() * M_o * G_ob_inv *
                               ws.robot.J_b,
              1e-12, "M_hat, printed form");
  expectClose(cd.M_hat, cd.M_hat.transpose(), 1e-13, "M_hat symmetric");
  EXPECT_EQ(cd.M_hat.llt().info(), Eigen::Success) << "M_hat positive definite";
}

TEST(CombinedDynamics, MatchesDefinitionPlanar) {
  for (const Case& c : planarCases()) checkCombinedDynamics(c);
}

TEST(CombinedDynamics, MatchesDefinitionBaxter) {
  BIMANUAL_REQUIRE_BAXTER();
  for (const Case& c : baxterCases()) checkCombinedDynamics(c);
}

// The object's gyroscopic moment w x (I w) appears in space and vanishes in the plane.
TEST(CombinedDynamics, GyroscopicMomentBaxter) {
  BIMANUAL_REQUIRE_BAXTER();
  const Case c = baxterCases(0).front();
  Workspace ws(c.system);
  computeKinematics(c.system, ws, c.q, consistentVelocity(c.system, c.q, 9, 2.0));
  const Eigen::Vector3d w = ws.grasp.v_o.tail<3>();
  const Eigen::Matrix3d I = ws.grasp.R_o * c.system.object().inertia * ws.grasp.R_o.transpose();
  EXPECT_GT(w.cross(I * w).norm(), 1e-6) << "the box's principal moments differ";
  expectClose(ws.dynamics.h_o.tail<3>(), w.cross(I * w), 1e-14, "h_o angular");
}

}  // namespace
}  // namespace bimanual::testing
