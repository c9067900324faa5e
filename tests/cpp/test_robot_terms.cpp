// The arms' own terms of [Shahbazi] eq. (1): the hand Jacobians J_a, J_b and the drifts
// Jdot_a v, Jdot_b v, against central differences of the forward kinematics.
#include "test_helpers.hpp"

namespace bimanual::testing {
namespace {

constexpr double kEps = 1e-5;

// J_i dq = d/ds (p_i, log3 R_i)(q + s dq): positions and rotation vectors of relative rotations.
void checkHandJacobians(const Case& c) {
  SCOPED_TRACE(c.name);
  const SystemModel& s = c.system;
  Workspace ws(s);
  computeKinematics(s, ws, c.q, Eigen::VectorXd::Zero(s.nv()));
  ASSERT_EQ(ws.robot.J_a.rows(), s.k());
  ASSERT_EQ(ws.robot.J_a.cols(), s.nv());
  ASSERT_EQ(s.nq(), s.nv());  // revolute joints only: q + eps dq is a configuration
  std::mt19937 rng(11);
  std::normal_distribution<double> n01;
  for (int trial = 0; trial < 3; ++trial) {
    Eigen::VectorXd dq(s.nv());
    for (Eigen::Index i = 0; i < dq.size(); ++i) dq[i] = n01(rng);
    const auto [Ta_p, Tb_p] = s.handPoses(c.q + kEps * dq);
    const auto [Ta_m, Tb_m] = s.handPoses(c.q - kEps * dq);
    const Eigen::VectorXd fd_a = taskRows(s.taskSpace(), poseDifference(Ta_p, Ta_m)) / (2 * kEps);
    const Eigen::VectorXd fd_b = taskRows(s.taskSpace(), poseDifference(Tb_p, Tb_m)) / (2 * kEps);
    expectClose(ws.robot.J_a * dq, fd_a, fdTolerance(kEps, fd_a.norm()), "J_a dq");
    expectClose(ws.robot.J_b * dq, fd_b, fdTolerance(kEps, fd_b.norm()), "J_b dq");
  }
  // The stacked J of eq. (1) and the frame positions.
  Eigen::MatrixXd J(2 * s.k(), s.nv());
  J << ws.robot.J_a, ws.robot.J_b;
  expectClose(ws.robot.J, J, 0.0, "J = [J_a; J_b]");
  const auto [T_a, T_b] = s.handPoses(c.q);
  expectClose(ws.robot.p_a, T_a.topRightCorner<3, 1>(), 1e-14, "p_a");
  expectClose(ws.robot.R_b, T_b.topLeftCorner<3, 3>(), 1e-14, "R_b");
}

// Jdot_i v = d/dt (J_i(q(t)) v) along q(t) = q + t v, any v.
void checkDrifts(const Case& c, const Eigen::VectorXd& v) {
  SCOPED_TRACE(c.name);
  const SystemModel& s = c.system;
  Workspace ws(s), wp(s), wm(s);
  computeKinematics(s, ws, c.q, v);
  computeKinematics(s, wp, c.q + kEps * v, v);
  computeKinematics(s, wm, c.q - kEps * v, v);
  const Eigen::VectorXd fd_a = (wp.robot.J_a * v - wm.robot.J_a * v) / (2 * kEps);
  const Eigen::VectorXd fd_b = (wp.robot.J_b * v - wm.robot.J_b * v) / (2 * kEps);
  expectClose(ws.robot.Jdot_a_v, fd_a, fdTolerance(kEps, fd_a.norm()), "Jdot_a v");
  expectClose(ws.robot.Jdot_b_v, fd_b, fdTolerance(kEps, fd_b.norm()), "Jdot_b v");
  expectClose(ws.robot.v_a, ws.robot.J_a * v, 1e-12, "v_a = J_a v");
  expectClose(ws.robot.v_b, ws.robot.J_b * v, 1e-12, "v_b = J_b v");
}

void checkMassMatrix(const Case& c) {
  SCOPED_TRACE(c.name);
  const SystemModel& s = c.system;
  Workspace ws(s);
  computeKinematics(s, ws, c.q, Eigen::VectorXd::Zero(s.nv()));
  expectClose(ws.robot.M, ws.robot.M.transpose(), 0.0, "M symmetric");
  EXPECT_EQ(ws.robot.M.llt().info(), Eigen::Success) << "M positive definite";
}

TEST(RobotTerms, HandJacobiansMatchFiniteDifferencesPlanar) {
  for (const Case& c : planarCases()) checkHandJacobians(c);
}

TEST(RobotTerms, HandJacobiansMatchFiniteDifferencesBaxter) {
  BIMANUAL_REQUIRE_BAXTER();
  for (const Case& c : baxterCases()) checkHandJacobians(c);
}

TEST(RobotTerms, DriftsMatchFiniteDifferencesPlanar) {
  int seed = 0;
  for (const Case& c : planarCases()) {
    checkDrifts(c, consistentVelocity(c.system, c.q, ++seed, 0.8));
    Eigen::VectorXd v = Eigen::VectorXd::LinSpaced(c.system.nv(), -0.7, 0.9);  // not consistent
    checkDrifts(c, v);
  }
}

TEST(RobotTerms, DriftsMatchFiniteDifferencesBaxter) {
  BIMANUAL_REQUIRE_BAXTER();
  int seed = 0;
  for (const Case& c : baxterCases()) {
    checkDrifts(c, consistentVelocity(c.system, c.q, ++seed, 0.8));
    checkDrifts(c, Eigen::VectorXd::LinSpaced(c.system.nv(), -0.7, 0.9));
  }
}

TEST(RobotTerms, MassMatrixSymmetricPositiveDefinite) {
  for (const Case& c : planarCases()) checkMassMatrix(c);
  if (baxterAvailable())
    for (const Case& c : baxterCases(1)) checkMassMatrix(c);
}

}  // namespace
}  // namespace bimanual::testing
