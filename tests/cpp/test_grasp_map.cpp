// The grasp map of [Shahbazi] eqs. (2)-(5): object pose from hand b, G_oa, G_ob, their inverse and
// time derivatives, against the definition v_i = v_o + p_{o/i} x w and finite differences.
#include "test_helpers.hpp"

namespace bimanual::testing {
namespace {

constexpr double kEps = 1e-5;

void checkStructure(const Case& c) {
  SCOPED_TRACE(c.name);
  const SystemModel& s = c.system;
  const int k = s.k();
  Workspace ws(s);
  const Eigen::VectorXd v = consistentVelocity(s, c.q, 3);
  computeKinematics(s, ws, c.q, v);
  const GraspMap& g = ws.grasp;
  EXPECT_LT(g.closure_position_error, 1e-12) << "the chain is closed at q";
  EXPECT_LT(g.closure_orientation_error, 1e-12);
  expectClose(g.p_oa, g.p_o - ws.robot.p_a, 1e-15, "p_{o/a}");
  expectClose(g.p_ob, g.p_o - ws.robot.p_b, 1e-15, "p_{o/b}");
  expectClose(g.G_oa, leverMatrix(s.taskSpace(), g.p_oa), 1e-15, "G_oa, eq. (3)");
  expectClose(g.G_ob, leverMatrix(s.taskSpace(), g.p_ob), 1e-15, "G_ob, eq. (3)");
  expectClose(g.G_ob_inv * g.G_ob, Eigen::MatrixXd::Identity(k, k), 1e-14, "G_ob^-1 G_ob");
  Eigen::MatrixXd G_o(2 * k, k);
  G_o << g.G_oa, g.G_ob;
  expectClose(g.G_o, G_o, 0.0, "G_o = [G_oa; G_ob]");
  // Eq. (5) and eq. (3) on a constraint-consistent velocity: both hands move with the object.
  expectClose(g.v_o, g.G_ob_inv * ws.robot.v_b, 1e-14, "v_o = G_ob^-1 J_b v");
  expectClose(g.G_oa * g.v_o, ws.robot.v_a, 1e-12, "v_a = G_oa v_o");
  expectClose(g.G_ob * g.v_o, ws.robot.v_b, 1e-12, "v_b = G_ob v_o");
  // The object pose as the library stores it.
  if (s.taskSpace() == TaskSpace::Planar) {
    EXPECT_NEAR(g.z_o[0], g.p_o.x(), 0.0);
    EXPECT_NEAR(g.z_o[2], std::atan2(g.R_o(1, 0), g.R_o(0, 0)), 1e-15);
  } else {
    expectClose(rotationExp(g.z_o.tail<3>()), g.R_o, 1e-12, "R_o = exp(z_o rotation vector)");
  }
}

// Eq. (3) against finite differences: along a consistent direction, the hands' pose rates are
// G_oi times the object's pose rate (object pose from the workspace's p_o, R_o).
void checkGraspMatrixFiniteDifferences(const Case& c) {
  SCOPED_TRACE(c.name);
  const SystemModel& s = c.system;
  const TaskSpace space = s.taskSpace();
  const Eigen::VectorXd v = consistentVelocity(s, c.q, 5);
  Workspace ws(s), wp(s), wm(s);
  computeKinematics(s, ws, c.q, v);
  computeKinematics(s, wp, c.q + kEps * v, v);
  computeKinematics(s, wm, c.q - kEps * v, v);
  const Eigen::VectorXd fd_o =
      taskRows(space, poseDifference(objectPose(wp.grasp), objectPose(wm.grasp))) / (2 * kEps);
  const auto [Ta_p, Tb_p] = s.handPoses(c.q + kEps * v);
  const auto [Ta_m, Tb_m] = s.handPoses(c.q - kEps * v);
  const Eigen::VectorXd fd_a = taskRows(space, poseDifference(Ta_p, Ta_m)) / (2 * kEps);
  const Eigen::VectorXd fd_b = taskRows(space, poseDifference(Tb_p, Tb_m)) / (2 * kEps);
  expectClose(ws.grasp.v_o, fd_o, fdTolerance(kEps, fd_o.norm()), "v_o vs d/dt z_o");
  expectClose(ws.grasp.G_oa * fd_o, fd_a, fdTolerance(kEps, fd_a.norm()), "G_oa vdot z_o");
  expectClose(ws.grasp.G_ob * fd_o, fd_b, fdTolerance(kEps, fd_b.norm()), "G_ob vdot z_o");
}

// Gdot_oi = d/dt G_oi(q(t)) along q(t) = q + t v (any v: p_{o/i} is a function of q).
void checkGraspMatrixRates(const Case& c, const Eigen::VectorXd& v) {
  SCOPED_TRACE(c.name);
  const SystemModel& s = c.system;
  Workspace ws(s), wp(s), wm(s);
  computeKinematics(s, ws, c.q, v);
  computeKinematics(s, wp, c.q + kEps * v, v);
  computeKinematics(s, wm, c.q - kEps * v, v);
  const Eigen::MatrixXd fd_a = (wp.grasp.G_oa - wm.grasp.G_oa) / (2 * kEps);
  const Eigen::MatrixXd fd_b = (wp.grasp.G_ob - wm.grasp.G_ob) / (2 * kEps);
  expectClose(ws.grasp.Gdot_oa, fd_a, fdTolerance(kEps, fd_a.norm()), "Gdot_oa");
  expectClose(ws.grasp.Gdot_ob, fd_b, fdTolerance(kEps, fd_b.norm()), "Gdot_ob");
  const Eigen::Vector3d fd_pa = (wp.grasp.p_oa - wm.grasp.p_oa) / (2 * kEps);
  Eigen::Vector3d pdot = ws.grasp.pdot_oa;
  if (s.taskSpace() == TaskSpace::Planar) pdot.z() = fd_pa.z();  // z is not tracked in the plane
  expectClose(pdot, fd_pa, fdTolerance(kEps, fd_pa.norm()), "pdot_{o/a}");
}

// The free function graspMatrix is the G_o of the workspace (the same code, bit for bit), and
// eq. (3) as the test writes it for arbitrary lever arms.
void checkGraspMatrixFunction(const Case& c) {
  SCOPED_TRACE(c.name);
  const SystemModel& s = c.system;
  const TaskSpace space = s.taskSpace();
  const int k = s.k();
  Workspace ws(s);
  computeKinematics(s, ws, c.q, consistentVelocity(s, c.q, 3));
  Eigen::MatrixXd G_o = Eigen::MatrixXd::Constant(2 * k, k, std::nan(""));
  graspMatrix(space, ws.grasp.p_oa, ws.grasp.p_ob, G_o);
  expectClose(G_o, ws.grasp.G_o, 0.0, "graspMatrix vs computeGraspMap's G_o");
  std::mt19937 rng(11);
  std::normal_distribution<double> n(0.0, 0.4);
  for (int trial = 0; trial < 3; ++trial) {
    const Eigen::Vector3d p_oa(n(rng), n(rng), n(rng)), p_ob(n(rng), n(rng), n(rng));
    graspMatrix(space, p_oa, p_ob, G_o);
    Eigen::MatrixXd expected(2 * k, k);
    expected << leverMatrix(space, p_oa), leverMatrix(space, p_ob);
    expectClose(G_o, expected, 0.0, "G_o = [G_oa; G_ob] of eq. (3)");
  }
}

TEST(GraspMap, GraspMatrixFunctionPlanar) {
  for (const Case& c : planarCases()) checkGraspMatrixFunction(c);
}

TEST(GraspMap, GraspMatrixFunctionBaxter) {
  BIMANUAL_REQUIRE_BAXTER();
  for (const Case& c : baxterCases(1)) checkGraspMatrixFunction(c);
}

TEST(GraspMap, StructurePlanar) {
  for (const Case& c : planarCases()) checkStructure(c);
}

TEST(GraspMap, StructureBaxter) {
  BIMANUAL_REQUIRE_BAXTER();
  for (const Case& c : baxterCases()) checkStructure(c);
}

// The holding posture puts Baxter's hands in front of it, mirrored about the x-z plane, and the box's
// CoM midway between them.
TEST(GraspMap, BaxterHoldPostureHandsInFront) {
  BIMANUAL_REQUIRE_BAXTER();
  const Case c = baxterCases(0).front();
  const auto [T_a, T_b] = c.system.handPoses(c.q);
  const Eigen::Vector3d p_a = T_a.topRightCorner<3, 1>(), p_b = T_b.topRightCorner<3, 1>();
  EXPECT_GT(p_a.x(), 0.5) << "right hand in front";
  EXPECT_LT(p_a.y(), 0.0) << "right hand on the right";
  EXPECT_GT(p_b.y(), 0.0) << "left hand on the left";
  EXPECT_NEAR(p_a.x(), p_b.x(), 1e-9);
  EXPECT_NEAR(p_a.y(), -p_b.y(), 1e-9);
  const double gap = (p_a - p_b).norm();
  EXPECT_GT(gap, 0.2);
  EXPECT_LT(gap, 0.8);
  Workspace ws(c.system);
  computeKinematics(c.system, ws, c.q, Eigen::VectorXd::Zero(14));
  expectClose(ws.grasp.p_o, 0.5 * (p_a + p_b), 1e-12, "box CoM midway");
  expectClose(ws.grasp.R_o, Eigen::Matrix3d::Identity(), 1e-12, "box in world orientation");
}

TEST(GraspMap, GraspMatricesMatchFiniteDifferencesPlanar) {
  for (const Case& c : planarCases()) checkGraspMatrixFiniteDifferences(c);
}

TEST(GraspMap, GraspMatricesMatchFiniteDifferencesBaxter) {
  BIMANUAL_REQUIRE_BAXTER();
  for (const Case& c : baxterCases()) checkGraspMatrixFiniteDifferences(c);
}

TEST(GraspMap, GraspMatrixRatesMatchFiniteDifferencesPlanar) {
  int seed = 10;
  for (const Case& c : planarCases()) {
    checkGraspMatrixRates(c, consistentVelocity(c.system, c.q, ++seed, 0.8));
    checkGraspMatrixRates(c, Eigen::VectorXd::LinSpaced(c.system.nv(), 0.6, -0.9));
  }
}

TEST(GraspMap, GraspMatrixRatesMatchFiniteDifferencesBaxter) {
  BIMANUAL_REQUIRE_BAXTER();
  int seed = 10;
  for (const Case& c : baxterCases()) {
    checkGraspMatrixRates(c, consistentVelocity(c.system, c.q, ++seed, 0.8));
    checkGraspMatrixRates(c, Eigen::VectorXd::LinSpaced(c.system.nv(), 0.6, -0.9));
  }
}

}  // namespace
}  // namespace bimanual::testing
