// The desired joint acceleration from the object-pose PD of [Shahbazi] eq. (21):
// a_des = [J_g; J_ob]^+ ([0; a_o] - [Jdot_g v; Jdot_ob v]),
// a_o = vdot_o,des + K_d (v_o,des - v_o) + K_p e(z_o,des, z_o).
#include "test_helpers.hpp"

#include <cmath>

namespace bimanual::testing {
namespace {

// The pose error written in the test: planar (dx, dy, wrapped dtheta), spatial
// (p_des - p_o, log3(R_des R_o^T)).
Eigen::VectorXd poseError(const SystemModel& s, const ObjectReference& ref, const GraspMap& g) {
  if (s.taskSpace() == TaskSpace::Planar) {
    const double th_des = std::atan2(ref.rotation(1, 0), ref.rotation(0, 0));
    const double th = std::atan2(g.R_o(1, 0), g.R_o(0, 0));
    double dth = std::fmod(th_des - th + 3 * M_PI, 2 * M_PI) - M_PI;
    return Eigen::Vector3d(ref.position.x() - g.p_o.x(), ref.position.y() - g.p_o.y(), dth);
  }
  Eigen::VectorXd e(6);
  const Eigen::AngleAxisd aa(Eigen::Matrix3d(ref.rotation * g.R_o.transpose()));
  e << ref.position - g.p_o, aa.angle() * aa.axis();
  return e;
}

void checkObjectTask(const Case& c, const ControllerSettings& settings, bool posture) {
  SCOPED_TRACE(c.name + (posture ? ", with posture task" : ""));
  const SystemModel& s = c.system;
  const int k = s.k();
  const Scenario sc = makeScenario(c, 13);
  Controller ctl(s, settings);
  ctl.computeTerms(sc.q, sc.v);
  const Eigen::VectorXd a = ctl.computeDesiredAcceleration(sc.reference);
  const Workspace& ws = ctl.workspace();
  const GraspJacobian& gj = ws.grasp_jacobian;
  const ControllerSettings& full = ctl.settings();  // with the default gains filled in
  const Eigen::VectorXd e = poseError(s, sc.reference, ws.grasp);
  EXPECT_GT(e.norm(), 1e-3);
  expectClose(ws.task.error, e, 1e-12, "pose error");
  const Eigen::VectorXd a_o = sc.reference.acceleration +
                              full.gains.Kd * (sc.reference.velocity - ws.grasp.v_o) +
                              full.gains.Kp * e;
  expectClose(gj.J_ob * a + gj.Jdot_ob_v, a_o, 1e-9, "vdot_o = a_o");
  expectClose(gj.J_g * a + gj.Jdot_g_v, Eigen::VectorXd::Zero(k), 1e-10, "J_g a + Jdot_g v");
  // The minimum-norm solution (relative to the posture acceleration): a - a_post in row(K).
  Eigen::MatrixXd K(2 * k, s.nv());
  K << gj.J_g, gj.J_ob;
  Eigen::VectorXd a_post = Eigen::VectorXd::Zero(s.nv());
  if (posture)
    a_post = full.gains.posture_kp * (full.gains.q_posture - sc.q) - full.gains.posture_kd * sc.v;
  const Eigen::VectorXd r = a - a_post;
  const Eigen::MatrixXd N = nullSpaceBasis(K);
  expectClose(N.transpose() * r, Eigen::VectorXd::Zero(N.cols()), 1e-10,
              "a_des - a_posture orthogonal to null([J_g; J_ob])");
  if (posture) {
    EXPECT_GT((N.transpose() * a_post).norm(), 1e-3) << "the posture task acts in the null space";
  }
}

TEST(ObjectTask, DesiredAccelerationPlanar) {
  for (const Case& c : planarCases()) checkObjectTask(c, {}, false);
  ControllerSettings gains;
  gains.gains.Kp = randomSpd(3, 1) * 50.0;
  gains.gains.Kd = randomSpd(3, 2) * 10.0;
  checkObjectTask(planarPaperCase(), gains, false);
}

TEST(ObjectTask, DesiredAccelerationBaxter) {
  BIMANUAL_REQUIRE_BAXTER();
  for (const Case& c : baxterCases()) checkObjectTask(c, {}, false);
  ControllerSettings posture;
  posture.gains.posture_kp = 10.0;
  posture.gains.posture_kd = 3.0;
  for (const Case& c : baxterCases(1)) checkObjectTask(c, posture, true);
}

// The planar orientation error wraps to (-pi, pi]: an object frame at theta = 3 rad and a reference
// at -3 rad are 2 pi - 6 apart, not -6.
TEST(ObjectTask, PlanarOrientationErrorWraps) {
  SystemModel s = paperPlanarSystem();
  const Eigen::VectorXd q = s.referenceConfiguration();
  const auto [T_a, T_b] = s.handPoses(q);
  s.setObject(ObjectModel::fromPoses(2.0, 0.0142 * Eigen::Matrix3d::Identity(),
                                     planarPose(0.0, 0.9, 3.0), T_a, T_b));
  Controller ctl(s);
  ctl.computeTerms(q, Eigen::VectorXd::Zero(6));
  const Eigen::VectorXd z = ctl.workspace().grasp.z_o;
  EXPECT_NEAR(z[2], 3.0, 1e-12);
  const auto ref = ObjectReference::planar({z[0], z[1], -3.0}, Eigen::Vector3d::Zero(),
                                           Eigen::Vector3d::Zero());
  ctl.computeDesiredAcceleration(ref);
  EXPECT_NEAR(ctl.workspace().task.error[2], 2 * M_PI - 6.0, 1e-12);
}

}  // namespace
}  // namespace bimanual::testing
