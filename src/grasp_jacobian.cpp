#include "bimanual/grasp_jacobian.hpp"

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
  // Eq. (7): J_g = J_a - G_ab J_b (coefficient-based products: no GEMM blocking buffers), and
  // its drift Jdot_g v.
  gj.J_g = robot.J_a;
  gj.J_g.noalias() -= G_ab.lazyProduct(robot.J_b);
  VecK drift = robot.Jdot_a_v;
  drift.noalias() -= Gdot_ab * VecK(robot.v_b);
  drift.noalias() -= G_ab * VecK(robot.Jdot_b_v);
  gj.Jdot_g_v = drift;
  // Eq. (5) and its derivative: vdot_o = G_ob^-1 J_b a + G_ob^-1 (Jdot_b - Gdot_ob G_ob^-1 J_b) v.
  gj.J_ob.noalias() = G_ob_inv.lazyProduct(robot.J_b);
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
