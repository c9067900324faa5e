// The grasp Jacobian J_g = J_a - G_oa G_ob^-1 J_b of [Shahbazi] eq. (7), the rigid-grasp
// constraint J_g v = 0 of eq. (6), the object Jacobian J_ob = G_ob^-1 J_b of eq. (5), and the
// drifts Jdot_g v, Jdot_ob v, against finite differences of the forward kinematics.
#include "test_helpers.hpp"

namespace bimanual::testing {
namespace {

constexpr double kEps = 1e-5;

void checkDefinition(const Case& c) {
  SCOPED_TRACE(c.name);
  const SystemModel& s = c.system;
  const int k = s.k(), nv = s.nv();
  const Eigen::VectorXd v = consistentVelocity(s, c.q, 2);
  Workspace ws(s);
  computeKinematics(s, ws, c.q, v);
  const GraspJacobian& gj = ws.grasp_jacobian;
  ASSERT_EQ(gj.J_g.rows(), k);
  ASSERT_EQ(gj.J_g.cols(), nv);
  const Eigen::MatrixXd G_oa = leverMatrix(s.taskSpace(), ws.grasp.p_o - ws.robot.p_a);
  const Eigen::MatrixXd G_ob = leverMatrix(s.taskSpace(), ws.grasp.p_o - ws.robot.p_b);
  const Eigen::MatrixXd G_ob_inv = G_ob.inverse();
  expectClose(gj.G_ab, G_oa * G_ob_inv, 1e-14, "G_ab = G_oa G_ob^-1");
  expectClose(gj.J_g, ws.robot.J_a - G_oa * G_ob_inv * ws.robot.J_b, 1e-13, "J_g, eq. (7)");
  expectClose(gj.J_ob, G_ob_inv * ws.robot.J_b, 1e-13, "J_ob, eq. (5)");
  // G_ab does not depend on the object's CoM: it is the lever between the grasp points.
  expectClose(gj.G_ab, leverMatrix(s.taskSpace(), ws.robot.p_b - ws.robot.p_a), 1e-14,
              "G_ab = lever(p_b - p_a)");
  // Eq. (6): the constraint-consistent velocity keeps the grasp.
  expectClose(gj.J_g * v, Eigen::VectorXd::Zero(k), 1e-12, "J_g v");
  EXPECT_GT(v.norm(), 0.1);
  expectClose(gj.J_ob * v, ws.grasp.v_o, 1e-13, "v_o = J_ob v");
}

// J_ob dq = d/ds z_o(q + s dq), object pose from the workspace (p_o, R_o); random dq.
void checkObjectJacobian(const Case& c) {
  SCOPED_TRACE(c.name);
  const SystemModel& s = c.system;
  Workspace ws(s), wp(s), wm(s);
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(s.nv());
  computeKinematics(s, ws, c.q, zero);
  std::mt19937 rng(17);
  std::normal_distribution<double> n01;
  for (int trial = 0; trial < 3; ++trial) {
    Eigen::VectorXd dq(s.nv());
    for (Eigen::Index i = 0; i < dq.size(); ++i) dq[i] = n01(rng);
    computeKinematics(s, wp, c.q + kEps * dq, zero);
    computeKinematics(s, wm, c.q - kEps * dq, zero);
    const Eigen::VectorXd fd =
        taskRows(s.taskSpace(), poseDifference(objectPose(wp.grasp), objectPose(wm.grasp))) /
        (2 * kEps);
    expectClose(ws.grasp_jacobian.J_ob * dq, fd, fdTolerance(kEps, fd.norm()), "J_ob dq");
  }
}

// Jdot_g v and Jdot_ob v = d/dt (J(q(t)) v) along q(t) = q + t v.
void checkDrifts(const Case& c, const Eigen::VectorXd& v) {
  SCOPED_TRACE(c.name);
  const SystemModel& s = c.system;
  Workspace ws(s), wp(s), wm(s);
  computeKinematics(s, ws, c.q, v);
  computeKinematics(s, wp, c.q + kEps * v, v);
  computeKinematics(s, wm, c.q - kEps * v, v);
  const GraspJacobian &gj = ws.grasp_jacobian, &gp = wp.grasp_jacobian, &gm = wm.grasp_jacobian;
  const Eigen::VectorXd fd_g = (gp.J_g * v - gm.J_g * v) / (2 * kEps);
  const Eigen::VectorXd fd_ob = (gp.J_ob * v - gm.J_ob * v) / (2 * kEps);
  const Eigen::MatrixXd fd_Gab = (gp.G_ab - gm.G_ab) / (2 * kEps);
  expectClose(gj.Jdot_g_v, fd_g, fdTolerance(kEps, fd_g.norm()), "Jdot_g v");
  expectClose(gj.Jdot_ob_v, fd_ob, fdTolerance(kEps, fd_ob.norm()), "Jdot_ob v");
  expectClose(gj.Gdot_ab, fd_Gab, fdTolerance(kEps, fd_Gab.norm()), "Gdot_ab");
}

TEST(GraspJacobian, DefinitionAndConstraintPlanar) {
  for (const Case& c : planarCases()) checkDefinition(c);
}

TEST(GraspJacobian, DefinitionAndConstraintBaxter) {
  BIMANUAL_REQUIRE_BAXTER();
  for (const Case& c : baxterCases()) checkDefinition(c);
}

TEST(GraspJacobian, ObjectJacobianMatchesFiniteDifferencesPlanar) {
  for (const Case& c : planarCases()) checkObjectJacobian(c);
}

TEST(GraspJacobian, ObjectJacobianMatchesFiniteDifferencesBaxter) {
  BIMANUAL_REQUIRE_BAXTER();
  for (const Case& c : baxterCases()) checkObjectJacobian(c);
}

TEST(GraspJacobian, DriftsMatchFiniteDifferencesPlanar) {
  int seed = 20;
  for (const Case& c : planarCases()) {
    checkDrifts(c, consistentVelocity(c.system, c.q, ++seed, 0.8));
    checkDrifts(c, Eigen::VectorXd::LinSpaced(c.system.nv(), -0.5, 0.8));
  }
}

TEST(GraspJacobian, DriftsMatchFiniteDifferencesBaxter) {
  BIMANUAL_REQUIRE_BAXTER();
  int seed = 20;
  for (const Case& c : baxterCases()) {
    checkDrifts(c, consistentVelocity(c.system, c.q, ++seed, 0.8));
    checkDrifts(c, Eigen::VectorXd::LinSpaced(c.system.nv(), -0.5, 0.8));
  }
}

}  // namespace
}  // namespace bimanual::testing
