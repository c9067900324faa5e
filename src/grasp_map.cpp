#include "bimanual/grasp_map.hpp"

#include <Eigen/Geometry>

#include <cmath>
#include <limits>

namespace bimanual {

GraspMap::GraspMap(const SystemModel& system) {
  const int k = system.k();
  const double nan = std::numeric_limits<double>::quiet_NaN();
  p_o.setConstant(nan);
  R_o.setConstant(nan);
  z_o.setConstant(k, nan);
  v_o.setConstant(k, nan);
  p_oa.setConstant(nan);
  p_ob.setConstant(nan);
  pdot_oa.setConstant(nan);
  pdot_ob.setConstant(nan);
  for (Eigen::MatrixXd* G : {&G_oa, &G_ob, &G_ob_inv, &Gdot_oa, &Gdot_ob}) G->setConstant(k, k, nan);
  G_o.setConstant(2 * k, k, nan);
}

void leverMap(TaskSpace space, const Eigen::Vector3d& p, Eigen::Ref<Eigen::MatrixXd> G) {
  G.setIdentity();
  if (space == TaskSpace::Planar) {
    G(0, 2) = p.y();
    G(1, 2) = -p.x();
  } else {
    G.topRightCorner<3, 3>() = skew(p);
  }
}

void leverMapRate(TaskSpace space, const Eigen::Vector3d& p, Eigen::Ref<Eigen::MatrixXd> G) {
  leverMap(space, p, G);
  G.diagonal().setZero();
}

void graspMatrix(TaskSpace space, const Eigen::Vector3d& p_oa, const Eigen::Vector3d& p_ob,
                 Eigen::Ref<Eigen::MatrixXd> G_o) {
  const int k = taskDimension(space);
  leverMap(space, p_oa, G_o.topRows(k));
  leverMap(space, p_ob, G_o.bottomRows(k));
}

Eigen::Vector3d log3(const Eigen::Matrix3d& R) {
  const Eigen::AngleAxisd aa(R);
  return aa.angle() * aa.axis();
}

void computeGraspMap(const SystemModel& system, const RobotTerms& robot, GraspMap& g) {
  const TaskSpace space = system.taskSpace();
  const ObjectModel& obj = system.object();
  const int k = system.k();
  // Object placement from hand b (eq. 4): oMo = oMb * (grasp_b)^-1, grasp_b = placement of b in o.
  const Eigen::Matrix3d R_bo = obj.grasp_b.topLeftCorner<3, 3>().transpose();
  const Eigen::Vector3d t_bo = -R_bo * obj.grasp_b.topRightCorner<3, 1>();
  g.R_o = robot.R_b * R_bo;
  g.p_o = robot.p_b + robot.R_b * t_bo;
  // The same seen from hand a: the closure error of the chain.
  const Eigen::Matrix3d R_ao = obj.grasp_a.topLeftCorner<3, 3>().transpose();
  const Eigen::Vector3d t_ao = -R_ao * obj.grasp_a.topRightCorner<3, 1>();
  g.closure_position_error = (robot.p_a + robot.R_a * t_ao - g.p_o).norm();
  g.closure_orientation_error = log3((robot.R_a * R_ao) * g.R_o.transpose()).norm();

  if (space == TaskSpace::Planar) {
    g.z_o << g.p_o.x(), g.p_o.y(), std::atan2(g.R_o(1, 0), g.R_o(0, 0));
  } else {
    g.z_o.head<3>() = g.p_o;
    g.z_o.tail<3>() = log3(g.R_o);
  }
  g.p_oa = g.p_o - robot.p_a;
  g.p_ob = g.p_o - robot.p_b;
  graspMatrix(space, g.p_oa, g.p_ob, g.G_o);  // eq. (3)
  g.G_oa = g.G_o.topRows(k);
  g.G_ob = g.G_o.bottomRows(k);
  leverMap(space, -g.p_ob, g.G_ob_inv);
  // v_o = G_ob^-1 J_b v (eq. 5), G_ob^-1 = [[I, [p]x], [0, I]] with p = -p_{o/b}: the linear
  // rows take p x w (planar rows x, y, theta: [[1, 0, p_y], [0, 1, -p_x], [0, 0, 1]]).
  const Eigen::Vector3d p = -g.p_ob;
  if (space == TaskSpace::Planar) {
    const double w = robot.v_b[2];
    g.v_o << robot.v_b[0] + p.y() * w, robot.v_b[1] - p.x() * w, w;
  } else {
    const Eigen::Vector3d w = robot.v_b.tail<3>();
    g.v_o.head<3>() = robot.v_b.head<3>() + p.cross(w);
    g.v_o.tail<3>() = w;
  }
  // d/dt p_{o/i} = pdot_o - pdot_i: exact time derivative along any motion (with p_o from fk_b).
  Eigen::Vector3d pdot_o = Eigen::Vector3d::Zero(), pdot_a = pdot_o, pdot_b = pdot_o;
  for (int i = 0; i < (space == TaskSpace::Planar ? 2 : 3); ++i) {
    pdot_o[i] = g.v_o[i];
    pdot_a[i] = robot.v_a[i];
    pdot_b[i] = robot.v_b[i];
  }
  g.pdot_oa = pdot_o - pdot_a;
  g.pdot_ob = pdot_o - pdot_b;
  leverMapRate(space, g.pdot_oa, g.Gdot_oa);
  leverMapRate(space, g.pdot_ob, g.Gdot_ob);
}

}  // namespace bimanual
