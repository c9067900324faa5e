// The arms' own terms of [Shahbazi] eq. (1): the hand Jacobians J_a, J_b and the drifts
// Jdot_a v, Jdot_b v, against central differences of the forward kinematics; and every
// TermsAlgorithm against the sequence of separate passes (JointJacobians), on the planar system,
// Baxter and TALOS.
#include "test_helpers.hpp"

#include <filesystem>
#include <set>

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

// Jdot_i v = d/dt (J_i(q(t)) v) along q(t) = q + t v, any v, with each algorithm.
void checkDrifts(const Case& c, const Eigen::VectorXd& v) {
  SCOPED_TRACE(c.name);
  const SystemModel& s = c.system;
  for (TermsAlgorithm algorithm : kTermsAlgorithms) {
    SCOPED_TRACE(termsAlgorithmName(algorithm));
    RobotTerms t(s), tp(s), tm(s);
    computeRobotTerms(s, t, c.q, v, algorithm);
    computeRobotTerms(s, tp, c.q + kEps * v, v, algorithm);
    computeRobotTerms(s, tm, c.q - kEps * v, v, algorithm);
    const Eigen::VectorXd fd_a = (tp.J_a * v - tm.J_a * v) / (2 * kEps);
    const Eigen::VectorXd fd_b = (tp.J_b * v - tm.J_b * v) / (2 * kEps);
    expectClose(t.Jdot_a_v, fd_a, fdTolerance(kEps, fd_a.norm()), "Jdot_a v");
    expectClose(t.Jdot_b_v, fd_b, fdTolerance(kEps, fd_b.norm()), "Jdot_b v");
    expectClose(t.v_a, t.J_a * v, 1e-12, "v_a = J_a v");
    expectClose(t.v_b, t.J_b * v, 1e-12, "v_b = J_b v");
  }
}

void checkMassMatrix(const Case& c) {
  SCOPED_TRACE(c.name);
  const SystemModel& s = c.system;
  Workspace ws(s);
  computeKinematics(s, ws, c.q, Eigen::VectorXd::Zero(s.nv()));
  expectClose(ws.robot.M, ws.robot.M.transpose(), 0.0, "M symmetric");
  EXPECT_EQ(ws.robot.M.llt().info(), Eigen::Success) << "M positive definite";
}

// TALOS's torso and arms (n = 16) as the bench's workload builds them
// (python/bimanual/bench/workloads.py): legs, head and grippers locked at zero, grasp frames the
// gripper base links. Found in the same example-robot-data folder as Baxter; empty when absent.
std::string talosUrdfPath() {
  if (!baxterAvailable()) return "";
  namespace fs = std::filesystem;
  // <robots>/baxter_description/urdf/baxter.urdf -> <robots>/talos_data/robots/talos_reduced.urdf
  const fs::path robots = fs::path(baxterUrdfPath()).parent_path().parent_path().parent_path();
  const fs::path path = robots / "talos_data" / "robots" / "talos_reduced.urdf";
  return fs::is_regular_file(path) ? path.string() : "";
}

#define REQUIRE_TALOS()     \
  if (talosUrdfPath().empty()) \
  GTEST_SKIP() << "TALOS's URDF (example-robot-data, next to Baxter's) was not found"

// The holding posture (torso 2, left arm 7, right arm 7), then two seeded random configurations.
std::vector<Case> talosCases() {
  std::vector<std::string> locked{"head_1_joint", "head_2_joint", "gripper_left_joint",
                                  "gripper_right_joint"};
  for (const char* side : {"left", "right"})
    for (int i = 1; i <= 6; ++i)
      locked.push_back("leg_" + std::string(side) + "_" + std::to_string(i) + "_joint");
  const SystemModel s =
      SystemModel::fromUrdfFile(talosUrdfPath(), "gripper_right_base_link", "gripper_left_base_link",
                                TaskSpace::Spatial, ObjectModel{}, locked);
  EXPECT_EQ(s.nv(), 16);
  Eigen::VectorXd q_hold(16);
  q_hold << 0.0, 0.1, -0.2, 0.25, 0.2, -1.6, 0.3, -0.2, 0.1, 0.2, -0.25, -0.2, -1.6, -0.3, -0.2,
      -0.1;
  std::vector<Case> cases{{"talos hold", s, q_hold}};
  std::mt19937 rng(77);
  std::uniform_real_distribution<double> u(-0.4, 0.4);
  for (int i = 0; i < 2; ++i) {
    Eigen::VectorXd q = q_hold;
    for (Eigen::Index j = 0; j < q.size(); ++j) q[j] += u(rng);
    cases.push_back({"talos random " + std::to_string(i), s, q});
  }
  return cases;
}

// Agreement of two algorithms: rounding only. Each quantity to 1e-13 of its own magnitude (at
// least 1): the routes reorder the same sums, and Jdot v from a_gf adds g back (|g| eps ~ 2e-15).
constexpr double kAgree = 1e-13;

void expectAgree(const Eigen::Ref<const Eigen::MatrixXd>& a,
                 const Eigen::Ref<const Eigen::MatrixXd>& reference, const std::string& name) {
  expectClose(a, reference, kAgree * std::max(1.0, reference.cwiseAbs().maxCoeff()), name);
}

void poison(RobotTerms& t) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  for (Eigen::MatrixXd* X : {&t.M, &t.J_a, &t.J_b, &t.J}) X->setConstant(nan);
  for (Eigen::VectorXd* x : {&t.h, &t.Jdot_a_v, &t.Jdot_b_v, &t.v_a, &t.v_b}) x->setConstant(nan);
  t.p_a.setConstant(nan);
  t.p_b.setConstant(nan);
  t.R_a.setConstant(nan);
  t.R_b.setConstant(nan);
}

// Every algorithm against JointJacobians at (q, v) with nonzero damping. One RobotTerms serves all
// algorithms in turn, forwards then backwards (a route must not lean on what another left in
// Pinocchio's data), its outputs poisoned with NaN before each call (each route writes them all).
void checkAlgorithmsAgree(const Case& c, unsigned seed) {
  SCOPED_TRACE(c.name);
  SystemModel s = c.system;
  const int nv = s.nv();
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Eigen::VectorXd d(nv), v(nv);
  for (int i = 0; i < nv; ++i) {
    d[i] = 0.5 + 0.4 * u(rng);  // [N m s / rad]
    v[i] = 1.5 * u(rng);        // [rad/s], not constraint-consistent: the terms do not care
  }
  s.setDamping(d);
  RobotTerms ref(s), t(s);
  computeRobotTerms(s, ref, c.q, v, TermsAlgorithm::JointJacobians);
  ASSERT_GT(ref.Jdot_a_v.norm(), 1e-3);  // the drifts are exercised
  std::vector<TermsAlgorithm> order(kTermsAlgorithms.begin(), kTermsAlgorithms.end());
  order.insert(order.end(), kTermsAlgorithms.rbegin(), kTermsAlgorithms.rend());
  for (TermsAlgorithm algorithm : order) {
    SCOPED_TRACE(termsAlgorithmName(algorithm));
    poison(t);
    computeRobotTerms(s, t, c.q, v, algorithm);
    expectAgree(t.M, ref.M, "M");
    expectClose(t.M, t.M.transpose(), 0.0, "M symmetric");
    expectAgree(t.h, ref.h, "h");
    expectAgree(t.J_a, ref.J_a, "J_a");
    expectAgree(t.J_b, ref.J_b, "J_b");
    expectClose(t.J, (Eigen::MatrixXd(2 * s.k(), nv) << t.J_a, t.J_b).finished(), 0.0, "J");
    expectAgree(t.Jdot_a_v, ref.Jdot_a_v, "Jdot_a v");
    expectAgree(t.Jdot_b_v, ref.Jdot_b_v, "Jdot_b v");
    expectAgree(t.v_a, ref.v_a, "v_a");
    expectAgree(t.v_b, ref.v_b, "v_b");
    expectAgree(t.p_a, ref.p_a, "p_a");
    expectAgree(t.p_b, ref.p_b, "p_b");
    expectAgree(t.R_a, ref.R_a, "R_a");
    expectAgree(t.R_b, ref.R_b, "R_b");
  }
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

TEST(RobotTerms, DriftsMatchFiniteDifferencesTalos) {
  REQUIRE_TALOS();
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (const Case& c : talosCases()) {
    Eigen::VectorXd v(c.system.nv());
    for (Eigen::Index i = 0; i < v.size(); ++i) v[i] = u(rng);
    checkDrifts(c, v);
    checkDrifts(c, Eigen::VectorXd::LinSpaced(c.system.nv(), -0.8, 0.7));
  }
}

TEST(RobotTerms, AlgorithmsAgreePlanar) {
  unsigned seed = 100;
  for (const Case& c : planarCases()) checkAlgorithmsAgree(c, ++seed);
}

TEST(RobotTerms, AlgorithmsAgreeBaxter) {
  BIMANUAL_REQUIRE_BAXTER();
  unsigned seed = 200;
  for (const Case& c : baxterCases()) checkAlgorithmsAgree(c, ++seed);
}

TEST(RobotTerms, AlgorithmsAgreeTalos) {
  REQUIRE_TALOS();
  unsigned seed = 300;
  for (const Case& c : talosCases()) checkAlgorithmsAgree(c, ++seed);
}

// The bench prints the names and the controller uses the default: distinct names, a listed default.
TEST(RobotTerms, AlgorithmNamesDistinctDefaultListed) {
  std::set<std::string> names;
  for (TermsAlgorithm algorithm : kTermsAlgorithms) names.insert(termsAlgorithmName(algorithm));
  EXPECT_EQ(names.size(), kTermsAlgorithms.size());
  EXPECT_EQ(names.count("unknown"), 0u);
  EXPECT_NE(std::find(kTermsAlgorithms.begin(), kTermsAlgorithms.end(), kDefaultTermsAlgorithm),
            kTermsAlgorithms.end());
}

TEST(RobotTerms, MassMatrixSymmetricPositiveDefinite) {
  for (const Case& c : planarCases()) checkMassMatrix(c);
  if (baxterAvailable())
    for (const Case& c : baxterCases(1)) checkMassMatrix(c);
}

}  // namespace
}  // namespace bimanual::testing
