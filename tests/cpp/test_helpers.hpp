#pragma once
/// Shared fixtures of the C++ test suite: the two systems under test (the paper's planar system and
/// Baxter from example-robot-data), constraint-consistent states, finite differences of the forward
/// kinematics, and an independent route to the closed-chain dynamics (a dense KKT system with the
/// object as a body of its own). No Pinocchio algorithm header is needed here: the forward
/// kinematics come from SystemModel::handPoses and the workspace's robot terms.

#include <bimanual/bimanual.hpp>

#include <gtest/gtest.h>

#include <Eigen/Dense>

#include <memory>
#include <random>
#include <regex>
#include <string>
#include <vector>

namespace bimanual::testing {

/// Expects f() to throw an Exception whose message matches the regular expression `pattern`
/// (another exception type, or none, is a failure naming `what`).
template <typename Exception, typename F>
void expectThrowMatching(F&& f, const std::string& pattern, const std::string& what) {
  SCOPED_TRACE(what);
  try {
    f();
    ADD_FAILURE() << what << ": expected an exception matching /" << pattern << "/, got none";
  } catch (const Exception& e) {
    EXPECT_TRUE(std::regex_search(e.what(), std::regex(pattern)))
        << what << ": message\n  " << e.what() << "\ndoes not match /" << pattern << "/";
  } catch (const std::exception& e) {
    ADD_FAILURE() << what << ": wrong exception type, message: " << e.what();
  }
}

/// Expects a and b of the same shape with max |a - b| <= tol; prints both on failure.
void expectClose(const Eigen::Ref<const Eigen::MatrixXd>& a,
                 const Eigen::Ref<const Eigen::MatrixXd>& b, double tol, const std::string& name);

/// Tolerance of a central difference with step eps on a quantity of magnitude `scale`:
/// truncation O(eps^2) plus rounding O(machine eps / eps), with a safety factor of 1e4
/// (eps = 1e-5 gives about 1.1e-6 relative).
double fdTolerance(double eps, double scale);

/// A system whose chain is closed at q.
struct Case {
  std::string name;
  SystemModel system;
  Eigen::VectorXd q;  ///< (nq) closed-chain configuration
};

/// The paper's planar system at q0 (printed and authors' parameters), and two configurations
/// near q0 (seeded) with the object rebuilt there.
std::vector<Case> planarCases();
/// The planar system of PlanarPaperParameters::paper() at q0.
Case planarPaperCase();

/// True when the Baxter URDF of example-robot-data was found at configure time and exists.
bool baxterAvailable();
std::string baxterUrdfPath();
/// The two-handed holding posture in front of the robot, by joint name [rad]: right arm
/// (s0, s1, e0, e1, w0, w1, w2) = (0.55, -0.55, 0.35, 1.25, -0.25, 0.85, 0.15), left arm
/// (-0.55, -0.55, -0.35, 1.25, 0.25, 0.85, -0.15), in the model's joint order (which lists the
/// left arm first; the same posture as python's BAXTER_HOLD_POSTURE).
Eigen::VectorXd baxterNominalConfiguration(const SystemModel& baxter);
/// Baxter with a placeholder object (the chain is not closed).
SystemModel baxterArms();
/// Baxter (head and fingers locked), grasp frames right_gripper (a) and left_gripper (b) (the
/// URDF of example-robot-data has no frames named right_hand / left_hand), spatial task space, holding a 2 kg box 0.3 x 0.2 x 0.2 m whose CoM frame is midway between the hands (world
/// orientation) at q: the chain is closed at q.
SystemModel baxterSystemAt(const Eigen::VectorXd& q);
/// The nominal configuration, then `n_random` configurations nominal + U(-0.3, 0.3) (seeded).
std::vector<Case> baxterCases(int n_random = 3, unsigned seed = 20240607);

/// True when the TALOS URDF (talos_reduced.urdf of example-robot-data) was found at configure
/// time and exists.
bool talosAvailable();
/// TALOS's torso (2) and arms (2 x 7), legs, head and grippers locked at zero, grasp frames
/// gripper_right_base_link (a) and gripper_left_base_link (b), spatial, holding a 2 kg box
/// 0.3 x 0.6 x 0.2 m midway between the hands (world orientation) at q: closed at q. The same
/// system as python's bench workload "talos".
SystemModel talosSystemAt(const Eigen::VectorXd& q);
/// The holding posture (torso, left arm, right arm) of the bench, then `n_random` configurations
/// posture + U(-0.2, 0.2) (seeded).
std::vector<Case> talosCases(int n_random = 2, unsigned seed = 20240611);

#define BIMANUAL_REQUIRE_TALOS()                                                          \
  if (!::bimanual::testing::talosAvailable())                                             \
  GTEST_SKIP() << "the TALOS URDF of example-robot-data was not found at configure time " \
                  "(set -DBIMANUAL_TALOS_URDF=<path>); skipping the TALOS test"

#define BIMANUAL_REQUIRE_BAXTER()                                                          \
  if (!::bimanual::testing::baxterAvailable())                                             \
  GTEST_SKIP() << "the Baxter URDF of example-robot-data was not found at configure time " \
                  "(set -DBIMANUAL_BAXTER_URDF=<path>); skipping the Baxter test"

/// A random symmetric positive definite n x n matrix (seeded), eigenvalues >= 0.5.
Eigen::MatrixXd randomSpd(int n, unsigned seed);

/// Orthonormal basis (cols) of null(A), from the SVD.
Eigen::MatrixXd nullSpaceBasis(const Eigen::Ref<const Eigen::MatrixXd>& A);

/// Fills the workspace's robot terms, grasp map, grasp Jacobian and combined dynamics at (q, v)
/// (no projector, no rank check: usable away from the closed chain, for finite differences).
void computeKinematics(const SystemModel& s, Workspace& ws, const Eigen::VectorXd& q,
                       const Eigen::VectorXd& v);

/// Constraint-consistent velocity v = N z at q, N an orthonormal basis of null(J_g), z ~ N(0, 1)
/// scaled by `scale` (seeded).
Eigen::VectorXd consistentVelocity(const SystemModel& s, const Eigen::VectorXd& q, unsigned seed,
                                   double scale = 0.3);

/// A reference built from the object's current pose plus a fixed offset, with nonzero reference
/// velocity and acceleration.
ObjectReference offsetReference(const SystemModel& s, const Eigen::VectorXd& q);
/// The object's current pose, zero velocity and acceleration: a static hold.
ObjectReference holdReference(const SystemModel& s, const Eigen::VectorXd& q);

/// A closed-chain state and reference of a case: v consistent and nonzero.
struct Scenario {
  Eigen::VectorXd q, v;
  ObjectReference reference;
};
Scenario makeScenario(const Case& c, unsigned seed = 1);

/// A controller after one step at the scenario.
std::unique_ptr<Controller> steppedController(const Case& c, const Scenario& sc,
                                              ControllerSettings settings = {});

/// The 6-vector (p+ - p-, log3(R+ R-^T)) between two poses; divided by 2 eps it is the central
/// difference of a world-aligned velocity.
Eigen::Matrix<double, 6, 1> poseDifference(const Eigen::Matrix4d& plus, const Eigen::Matrix4d& minus);
/// The task-space rows of a 6-vector: planar (x, y, wz), spatial all.
Eigen::VectorXd taskRows(TaskSpace space, const Eigen::Matrix<double, 6, 1>& x);
/// The k x k lever map [[I, [p]x], [0, I]] written independently of the library, from the
/// definition v_i = v_o + p x w (p = p_o - p_i) of eq. (3).
Eigen::MatrixXd leverMatrix(TaskSpace space, const Eigen::Vector3d& p);
/// Rotation exp([w]x).
Eigen::Matrix3d rotationExp(const Eigen::Vector3d& w);
/// 4x4 pose of the object's CoM frame from the workspace's p_o, R_o.
Eigen::Matrix4d objectPose(const GraspMap& g);

/// Newton-Euler equation of the object at its CoM, world-aligned, written in the test:
/// M_o vdot_o + h_o = wrench applied on the object.
void objectNewtonEuler(const SystemModel& s, const Eigen::Matrix3d& R_o,
                       const Eigen::VectorXd& v_o, Eigen::MatrixXd& M_o, Eigen::VectorXd& h_o);

/// The closed chain solved as two bodies: arms and object separately, from Pinocchio's own M, h,
/// J_a, J_b, Jdot_i v (the workspace's robot terms) and the object's Newton-Euler equations.
/// Unknowns (a, vdot_o, lambda):
///   M a + h = S^T tau + J^T lambda
///   M_o vdot_o + h_o = -G_o^T lambda
///   J_i a + Jdot_i v = G_oi vdot_o + Gdot_oi v_o,  i = a, b.
struct ClosedChainSolution {
  Eigen::VectorXd a, vdot_o, lambda;
  double residual = 0;  ///< max |K x - rhs|
  bool invertible = false;
};
ClosedChainSolution solveClosedChain(const SystemModel& s, const Workspace& ws,
                                     const Eigen::VectorXd& v, const Eigen::VectorXd& tau);

}  // namespace bimanual::testing
