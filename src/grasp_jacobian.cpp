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

void computeGraspJacobian(const SystemModel& system, const RobotTerms& robot, const GraspMap& g,
                          GraspJacobian& gj) {
  const TaskSpace space = system.taskSpace();
  // G_oa G_ob^-1 = [[I, [p_{o/a} - p_{o/b}]x], [0, I]] (the paper's remark in section III-C).
  leverMap(space, g.p_oa - g.p_ob, gj.G_ab);
  leverMapRate(space, g.pdot_oa - g.pdot_ob, gj.Gdot_ab);
  // Eq. (7).
  gj.J_g = robot.J_a;
  gj.J_g.noalias() -= gj.G_ab * robot.J_b;
  gj.Jdot_g_v = robot.Jdot_a_v;
  gj.Jdot_g_v.noalias() -= gj.Gdot_ab * robot.v_b;
  gj.Jdot_g_v.noalias() -= gj.G_ab * robot.Jdot_b_v;
  // Eq. (5) and its derivative: vdot_o = G_ob^-1 J_b a + G_ob^-1 (Jdot_b - Gdot_ob G_ob^-1 J_b) v.
  gj.J_ob.noalias() = g.G_ob_inv * robot.J_b;
  gj.tmp = robot.Jdot_b_v;
  gj.tmp.noalias() -= g.Gdot_ob * g.v_o;
  gj.Jdot_ob_v.noalias() = g.G_ob_inv * gj.tmp;
}

}  // namespace bimanual
