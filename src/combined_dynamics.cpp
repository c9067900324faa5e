#include "bimanual/combined_dynamics.hpp"

#include <Eigen/Geometry>

#include <limits>

namespace bimanual {

CombinedDynamics::CombinedDynamics(const SystemModel& system) {
  const int k = system.k(), nv = system.nv();
  const double nan = std::numeric_limits<double>::quiet_NaN();
  M_o.setConstant(k, k, nan);
  h_o.setConstant(k, nan);
  M_hat.setConstant(nv, nv, nan);
  h_hat.setConstant(nv, nan);
  MoJob.setConstant(k, nv, nan);
  w.setConstant(k, nan);
}

void objectGravityBias(const SystemModel& system, const ObjectModel& object,
                       Eigen::Ref<Eigen::VectorXd> h_o_gravity) {
  const double m = object.mass;
  const Eigen::Vector3d g = system.gravity();
  if (system.taskSpace() == TaskSpace::Planar) {
    h_o_gravity << -m * g.x(), -m * g.y(), 0.0;
  } else {
    h_o_gravity.head<3>() = -m * g;
    h_o_gravity.tail<3>().setZero();
  }
}

void objectDynamics(const SystemModel& system, const ObjectModel& object,
                    const Eigen::Matrix3d& R_o, const Eigen::Ref<const Eigen::VectorXd>& v_o,
                    Eigen::Ref<Eigen::MatrixXd> M_o, Eigen::Ref<Eigen::VectorXd> h_o) {
  const double m = object.mass;
  M_o.setZero();
  objectGravityBias(system, object, h_o);
  if (system.taskSpace() == TaskSpace::Planar) {
    M_o(0, 0) = M_o(1, 1) = m;
    M_o(2, 2) = object.inertia(2, 2);
  } else {
    M_o.topLeftCorner<3, 3>().diagonal().setConstant(m);
    const Eigen::Matrix3d I_world = R_o * object.inertia * R_o.transpose();
    M_o.bottomRightCorner<3, 3>() = I_world;
    const Eigen::Vector3d w = v_o.tail<3>();
    h_o.tail<3>() = w.cross(I_world * w);  // plus the gyroscopic term
  }
}

void computeCombinedDynamics(const SystemModel& system, const RobotTerms& robot,
                             const GraspMap& g, const GraspJacobian& gj, CombinedDynamics& cd) {
  objectDynamics(system, system.object(), g.R_o, g.v_o, cd.M_o, cd.h_o);
  cd.MoJob.noalias() = cd.M_o * gj.J_ob;
  cd.M_hat = robot.M;
  cd.M_hat.noalias() += gj.J_ob.transpose() * cd.MoJob;
  cd.w = cd.h_o;
  cd.w.noalias() += cd.M_o * gj.Jdot_ob_v;
  cd.h_hat = robot.h;
  cd.h_hat.noalias() += gj.J_ob.transpose() * cd.w;
}

}  // namespace bimanual
