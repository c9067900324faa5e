#include "bimanual/grasp_jacobian.hpp"

#include <Eigen/Geometry>

#include <limits>

namespace bimanual {

GraspJacobian::GraspJacobian(const SystemModel& system) {
  const int k = system.k(), nv = system.nv();
  const double nan = std::numeric_limits<double>::quiet_NaN();
  G_ab.setConstant(k, k, nan);
  Gdot_ab.setConstant(k, k, nan);
  J_g.setConstant(k, nv, nan);
  Jdot_g_v.setConstant(k, nan);
  J_ob.setConstant(k, nv, nan);
  Jdot_ob_v.setConstant(k, nan);
  tmp.setConstant(k, nan);
}

namespace {
/// Eqs. (5)-(7) with the task dimension K known at compile time: the k x k maps times the
/// k x nv hand Jacobians as fixed-row products.
template <int K>
void graspJacobianFixed(const RobotTerms& robot, const GraspMap& g, GraspJacobian& gj) {
  using MatK = Eigen::Matrix<double, K, K>;
  using VecK = Eigen::Matrix<double, K, 1>;
  const MatK G_ab = gj.G_ab, Gdot_ab = gj.Gdot_ab, G_ob_inv = g.G_ob_inv, Gdot_ob = g.Gdot_ob;
  // Eq. (7): J_g = J_a - G_ab J_b, and its drift Jdot_g v. G_ab = [[I, [d]x], [0, I]] with
  // d = p_{o/a} - p_{o/b}: per column, the linear rows take d x (angular rows), O(nv) (the
  // planar rows x, y, theta: [[1, 0, d_y], [0, 1, -d_x], [0, 0, 1]]).
  const Eigen::Vector3d d = g.p_oa - g.p_ob, p = -g.p_ob;  // G_ob^-1 = [[I, [-p_{o/b}]x], [0, I]]
  const Eigen::Index nv = robot.J_b.cols();
  for (Eigen::Index c = 0; c < nv; ++c) {
    const auto Ja = robot.J_a.col(c), Jb = robot.J_b.col(c);
    auto Jg = gj.J_g.col(c), Job = gj.J_ob.col(c);
    if constexpr (K == 6) {
      const Eigen::Vector3d w = Jb.template tail<3>(), lin = Jb.template head<3>();
      Jg.template head<3>() = Ja.template head<3>() - lin - d.cross(w);
      Jg.template tail<3>() = Ja.template tail<3>() - w;
      Job.template head<3>() = lin + p.cross(w);  // eq. (5): J_ob = G_ob^-1 J_b
      Job.template tail<3>() = w;
    } else {
      const double w = Jb[2];
      Jg[0] = Ja[0] - Jb[0] - d.y() * w;
      Jg[1] = Ja[1] - Jb[1] + d.x() * w;
      Jg[2] = Ja[2] - w;
      Job[0] = Jb[0] + p.y() * w;
      Job[1] = Jb[1] - p.x() * w;
      Job[2] = w;
    }
  }
  VecK drift = robot.Jdot_a_v;
  drift.noalias() -= Gdot_ab * VecK(robot.v_b);
  drift.noalias() -= G_ab * VecK(robot.Jdot_b_v);
  gj.Jdot_g_v = drift;
  // Eq. (5) and its derivative: vdot_o = G_ob^-1 J_b a + G_ob^-1 (Jdot_b - Gdot_ob G_ob^-1 J_b) v
  // (J_ob above).
  const VecK tmp = VecK(robot.Jdot_b_v) - Gdot_ob * VecK(g.v_o);
  gj.tmp = tmp;
  gj.Jdot_ob_v = G_ob_inv * tmp;
}
}  // namespace

void computeGraspJacobian(const SystemModel& system, const RobotTerms& robot, const GraspMap& g,
                          GraspJacobian& gj) {
  const TaskSpace space = system.taskSpace();
  // G_oa G_ob^-1 = [[I, [p_{o/a} - p_{o/b}]x], [0, I]] (the paper's remark in section III-C).
  leverMap(space, g.p_oa - g.p_ob, gj.G_ab);
  leverMapRate(space, g.pdot_oa - g.pdot_ob, gj.Gdot_ab);
  if (space == TaskSpace::Spatial) return graspJacobianFixed<6>(robot, g, gj);
  return graspJacobianFixed<3>(robot, g, gj);
}

}  // namespace bimanual
