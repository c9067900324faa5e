// Bad input: every exception has the library's type and a message that names the argument, the
// expected and the received value (checked with std::regex).
#include "test_helpers.hpp"

#include <cmath>
#include <functional>
#include <limits>
#include <regex>

namespace bimanual::testing {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

// --- state sizes and values ----------------------------------------------------------------------

TEST(Errors, WrongSizesPlanar) {
  const Case c = planarPaperCase();
  Controller ctl(c.system);
  const Eigen::VectorXd v = Eigen::VectorXd::Zero(6);
  const ObjectReference ref = holdReference(c.system, c.q);
  expectThrowMatching<InvalidArgument>([&] { ctl.step(Eigen::VectorXd::Zero(5), v, ref); },
                                       R"(^q: expected a vector of size 6 \(model\.nq\), got size 5$)",
                                       "q of size 5");
  expectThrowMatching<InvalidArgument>([&] { ctl.step(c.q, Eigen::VectorXd::Zero(7), ref); },
                                       R"(^v: expected a vector of size 6 \(model\.nv\), got size 7$)",
                                       "v of size 7");
  ctl.computeTerms(c.q, v);
  expectThrowMatching<InvalidArgument>([&] { ctl.computeTorque(Eigen::VectorXd::Zero(4)); },
                                       R"(^a_des: expected a vector of size 6 \(model\.nv\), got size 4$)",
                                       "a_des of size 4");
  ObjectReference bad = ref;
  bad.velocity = Eigen::VectorXd::Zero(6);
  expectThrowMatching<InvalidArgument>(
      [&] { ctl.computeDesiredAcceleration(bad); },
      R"(^reference\.velocity: expected a vector of size 3 \(task dimension k\), got size 6$)",
      "reference velocity of size 6");
  bad = ref;
  bad.rotation(0, 0) = 2.0;
  expectThrowMatching<InvalidArgument>(
      [&] { ctl.computeDesiredAcceleration(bad); },
      R"(^reference\.rotation: expected a rotation matrix, got max \|R\^T R - I\| = 3$)",
      "reference rotation not orthogonal");
}

TEST(Errors, WrongSizesBaxter) {
  BIMANUAL_REQUIRE_BAXTER();
  const Case c = baxterCases(0).front();
  Controller ctl(c.system);
  const ObjectReference ref = holdReference(c.system, c.q);
  expectThrowMatching<InvalidArgument>(
      [&] { ctl.step(Eigen::VectorXd::Zero(13), Eigen::VectorXd::Zero(14), ref); },
      R"(^q: expected a vector of size 14 \(model\.nq\), got size 13$)", "q of size 13");
  expectThrowMatching<InvalidArgument>(
      [&] { ctl.step(c.q, Eigen::VectorXd::Zero(19), ref); },
      R"(^v: expected a vector of size 14 \(model\.nv\), got size 19$)", "v of size 19");
  ctl.computeTerms(c.q, Eigen::VectorXd::Zero(14));
  expectThrowMatching<InvalidArgument>(
      [&] { ctl.computeTorque(Eigen::VectorXd::Zero(6)); },
      R"(^a_des: expected a vector of size 14 \(model\.nv\), got size 6$)", "a_des of size 6");
}

TEST(Errors, NonFiniteState) {
  const Case c = planarPaperCase();
  Controller ctl(c.system);
  const Eigen::VectorXd v = Eigen::VectorXd::Zero(6);
  const ObjectReference ref = holdReference(c.system, c.q);
  Eigen::VectorXd q = c.q;
  q[2] = kNaN;
  expectThrowMatching<InvalidArgument>([&] { ctl.step(q, v, ref); },
                                       R"(^q: expected finite values, got -?nan at index 2$)",
                                       "NaN in q");
  q = c.q;
  q[0] = -kInf;
  expectThrowMatching<InvalidArgument>([&] { ctl.step(q, v, ref); },
                                       R"(^q: expected finite values, got -inf at index 0$)",
                                       "-inf in q");
  Eigen::VectorXd vv = v;
  vv[4] = kInf;
  expectThrowMatching<InvalidArgument>([&] { ctl.step(c.q, vv, ref); },
                                       R"(^v: expected finite values, got inf at index 4$)",
                                       "inf in v");
  vv[4] = kNaN;
  expectThrowMatching<InvalidArgument>([&] { ctl.step(c.q, vv, ref); },
                                       R"(^v: expected finite values, got -?nan at index 4$)",
                                       "NaN in v");
  ctl.computeTerms(c.q, v);
  Eigen::VectorXd a = Eigen::VectorXd::Zero(6);
  a[5] = kNaN;
  expectThrowMatching<InvalidArgument>([&] { ctl.computeTorque(a); },
                                       R"(^a_des: expected finite values, got -?nan at index 5$)",
                                       "NaN in a_des");
}

TEST(Errors, CallOrder) {
  const Case c = planarPaperCase();
  Controller ctl(c.system);
  expectThrowMatching<CallOrderError>(
      [&] { ctl.computeTorque(Eigen::VectorXd::Zero(6)); },
      R"(^torque: call computeTerms\(q, v\) .*first$)", "computeTorque before computeTerms");
  expectThrowMatching<CallOrderError>(
      [&] { ctl.computeDesiredAcceleration(holdReference(c.system, c.q)); },
      R"(^desired acceleration: call computeTerms\(q, v\) .*first$)",
      "computeDesiredAcceleration before computeTerms");
  expectThrowMatching<CallOrderError>(
      [&] { ctl.stepFromRobotTerms(holdReference(c.system, c.q)); },
      R"(^stepFromRobotTerms: call computeRobotTerms\(q, v\) )"
      R"(\(Python: compute_robot_terms\) first$)",
      "stepFromRobotTerms before computeRobotTerms");
  expectThrowMatching<InvalidArgument>(
      [&] { ctl.computeRobotTerms(c.q, Eigen::VectorXd::Zero(5)); },
      R"(^v: expected a vector of size 6 \(model.nv\), got size 5$)", "computeRobotTerms checks v");
}

// --- weights and gains ---------------------------------------------------------------------------

TEST(Errors, WeightsMustBeSymmetricPositiveDefinite) {
  const Case c = planarPaperCase();
  struct Field {
    const char* name;
    int n;
    std::function<void(ControllerSettings&, const Eigen::MatrixXd&)> set;
  };
  const std::vector<Field> fields{
      {"W_tau", 6, [](ControllerSettings& s, const Eigen::MatrixXd& W) { s.W_tau = W; }},
      {"W_lambda", 6, [](ControllerSettings& s, const Eigen::MatrixXd& W) { s.W_lambda = W; }},
      // The gains are named as the Python API spells them.
      {"kp", 3, [](ControllerSettings& s, const Eigen::MatrixXd& W) { s.gains.Kp = W; }},
      {"kd", 3, [](ControllerSettings& s, const Eigen::MatrixXd& W) { s.gains.Kd = W; }},
  };
  for (const Field& f : fields) {
    const std::string name = f.name;
    Eigen::MatrixXd W = Eigen::MatrixXd::Identity(f.n, f.n);
    W(0, 1) = 0.5;
    ControllerSettings s;
    f.set(s, W);
    expectThrowMatching<InvalidArgument>(
        [&] { Controller ctl(c.system, s); },
        "^" + name + R"(: expected a symmetric matrix, got max \|W - W\^T\| = 0\.5$)",
        name + " not symmetric");
    W = Eigen::MatrixXd::Identity(f.n, f.n);
    W(1, 1) = -2.0;
    f.set(s, W);
    expectThrowMatching<InvalidArgument>(
        [&] { Controller ctl(c.system, s); },
        "^" + name + ": expected a positive definite matrix, got smallest eigenvalue -2$",
        name + " indefinite");
    W = Eigen::MatrixXd::Identity(f.n, f.n);
    W(f.n - 1, f.n - 1) = 0.0;
    f.set(s, W);
    expectThrowMatching<InvalidArgument>(
        [&] { Controller ctl(c.system, s); },
        "^" + name + ": expected a positive definite matrix, got smallest eigenvalue 0$",
        name + " only semi-definite");
    f.set(s, Eigen::MatrixXd::Identity(f.n + 1, f.n + 1));
    expectThrowMatching<InvalidArgument>(
        [&] { Controller ctl(c.system, s); },
        "^" + name + ": expected a " + std::to_string(f.n) + "x" + std::to_string(f.n) +
            " matrix, got " + std::to_string(f.n + 1) + "x" + std::to_string(f.n + 1) + "$",
        name + " of the wrong size");
    W = Eigen::MatrixXd::Identity(f.n, f.n);
    W(0, 0) = kNaN;
    f.set(s, W);
    expectThrowMatching<InvalidArgument>(
        [&] { Controller ctl(c.system, s); },
        "^" + name + R"(: expected finite values, got -?nan at index \(0, 0\)$)", name + " NaN");
  }
  ControllerSettings s;
  s.b_tau = Eigen::VectorXd::Zero(5);
  expectThrowMatching<InvalidArgument>(
      [&] { Controller ctl(c.system, s); },
      R"(^b_tau: expected a vector of size 6 \(number of actuators\), got size 5$)", "b_tau size");
  s = ControllerSettings{};
  s.rank_tolerance = 0.0;
  expectThrowMatching<InvalidArgument>([&] { Controller ctl(c.system, s); },
                                       R"(^rank_tolerance: expected a number in \(0, 1\), got 0$)",
                                       "rank_tolerance");
}

// --- models and objects --------------------------------------------------------------------------

TEST(Errors, UnknownFrameListsFrames) {
  const SystemModel planar = paperPlanarSystem();
  expectThrowMatching<UnknownFrame>(
      [&] { SystemModel s(planar.robot(), "a_hand", "no_such_frame", TaskSpace::Planar, planar.object()); },
      "^frame_b: unknown frame 'no_such_frame'; the model's frames are: universe( \\S+)* a_hand( "
      "\\S+)* b_hand",
      "unknown frame_b");
  expectThrowMatching<UnknownFrame>(
      [&] { SystemModel s(planar.robot(), "left", "b_hand", TaskSpace::Planar, planar.object()); },
      "^frame_a: unknown frame 'left'; the model's frames are: .*a_link1.*b_hand",
      "unknown frame_a");
  expectThrowMatching<InvalidArgument>(
      [&] { SystemModel s(planar.robot(), "a_hand", "a_hand", TaskSpace::Planar, planar.object()); },
      "^frame_b: expected a frame other than frame_a, got 'a_hand' twice$", "same frame twice");
}

TEST(Errors, UnknownFrameListsFramesBaxter) {
  BIMANUAL_REQUIRE_BAXTER();
  expectThrowMatching<UnknownFrame>(
      [&] {
        SystemModel::fromUrdfFile(baxterUrdfPath(), "right_hand", "left_gripper",
                                  TaskSpace::Spatial, ObjectModel{});
      },
      "^frame_a: unknown frame 'right_hand'; the closest of the model's 114 frames are: "
      "(\\S+ )*right_\\w+ .*\\(SystemModel.frame_names lists them all\\)$",
      "unknown frame in a URDF: the closest names of a large model");
  expectThrowMatching<InvalidArgument>(
      [&] {
        SystemModel::fromUrdfFile(baxterUrdfPath(), "right_gripper", "left_gripper",
                                  TaskSpace::Spatial, ObjectModel{}, {"head_tilt"});
      },
      "^locked_joints: unknown joint 'head_tilt'; the model's joints are: head_pan left_s0 .*",
      "unknown locked joint");
}

TEST(Errors, MissingUrdfFile) {
  expectThrowMatching<ModelFileError>(
      [&] {
        SystemModel::fromUrdfFile("/nonexistent/robot.urdf", "a", "b", TaskSpace::Spatial,
                                  ObjectModel{});
      },
      R"(^urdf: expected the path of an existing URDF file, got '/nonexistent/robot\.urdf' \(no such file\)$)",
      "missing URDF");
  expectThrowMatching<ModelFileError>(
      [&] {
        SystemModel::fromUrdfString("<robot name='x'><link", "a", "b", TaskSpace::Spatial,
                                    ObjectModel{});
      },
      "^urdf: could not parse the URDF text", "malformed URDF");
}

TEST(Errors, BadObject) {
  SystemModel s = paperPlanarSystem();
  ObjectModel o = s.object();
  o.mass = -1.0;
  expectThrowMatching<InvalidArgument>([&] { s.setObject(o); },
                                       "^object\\.mass: expected a finite positive number, got -1$",
                                       "negative mass");
  o = s.object();
  o.inertia(0, 1) = 1.0;
  expectThrowMatching<InvalidArgument>([&] { s.setObject(o); },
                                       "^object\\.inertia: expected a symmetric matrix", "inertia");
  o = s.object();
  o.grasp_b(0, 0) = 3.0;
  expectThrowMatching<InvalidArgument>(
      [&] { s.setObject(o); }, "^object\\.grasp_b: expected a rigid 4x4 transform", "grasp_b");
}

// --- singular configurations ---------------------------------------------------------------------

SystemModel planarWithObjectAt(const Eigen::VectorXd& q) {
  SystemModel s = paperPlanarSystem();
  const auto [T_a, T_b] = s.handPoses(q);
  const Eigen::Vector3d mid = 0.5 * (T_a.topRightCorner<3, 1>() + T_b.topRightCorner<3, 1>());
  s.setObject(ObjectModel::fromPoses(2.0, 0.0142 * Eigen::Matrix3d::Identity(),
                                     planarPose(mid.x(), mid.y(), 0.0), T_a, T_b));
  return s;
}

// Both arms stretched straight up: neither hand can move along y, so [J_g; J_ob] loses rank and
// eq. (21) is undefined.
TEST(Errors, ArmsStretchedUpAreSingular) {
  Eigen::VectorXd q(6);
  q << M_PI / 2, 0, 0, M_PI / 2, 0, 0;
  const SystemModel s = planarWithObjectAt(q);
  Controller ctl(s);
  expectThrowMatching<SingularConfiguration>(
      [&] { ctl.step(q, Eigen::VectorXd::Zero(6), holdReference(s, q)); }, "rank",
      "arms stretched up");
  expectThrowMatching<SingularConfiguration>(
      [&] { ctl.step(q, Eigen::VectorXd::Zero(6), holdReference(s, q)); },
      R"(^object task: \[J_g; J_ob\] must have rank 2k = 6 for eq\. \(21\); got smallest pivot \S+)",
      "arms stretched up: message");
}

// Both arms stretched outwards along the line of their bases: the hands cannot move apart, J_g
// has rank 2 of 3 and the projector (11) is undefined.
TEST(Errors, ArmsStretchedApartMakeGraspJacobianSingular) {
  Eigen::VectorXd q(6);
  q << 0, 0, 0, M_PI, 0, 0;
  const SystemModel s = planarWithObjectAt(q);
  Controller ctl(s);
  expectThrowMatching<SingularConfiguration>(
      [&] { ctl.computeTerms(q, Eigen::VectorXd::Zero(6)); },
      R"(^grasp Jacobian: smallest \|diag\(R\)\| = \S+ <= rank_tolerance = 1e-09 \(J_g rank 2 of 3\))",
      "arms stretched apart");
}

}  // namespace
}  // namespace bimanual::testing
