// The only per-step translation unit that calls Pinocchio's algorithms. Every call uses the
// default scalar and Eigen::Ref<const Eigen::VectorXd> arguments so that it links against the
// explicit instantiations of libpinocchio_default instead of instantiating the templates here.
#include "bimanual/robot_terms.hpp"

#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/kinematics.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/multibody.hpp>

namespace bimanual {

using ConstRef = Eigen::Ref<const Eigen::VectorXd>;

RobotTerms::RobotTerms(const SystemModel& system)
    : data(std::make_unique<pinocchio::Data>(system.robot())) {
  const int nv = system.nv(), k = system.k();
  const double nan = std::numeric_limits<double>::quiet_NaN();
  M.setConstant(nv, nv, nan);
  h.setConstant(nv, nan);
  J_a.setConstant(k, nv, nan);
  J_b.setConstant(k, nv, nan);
  J.setConstant(2 * k, nv, nan);
  Jdot_a_v.setConstant(k, nan);
  Jdot_b_v.setConstant(k, nan);
  v_a.setConstant(k, nan);
  v_b.setConstant(k, nan);
  p_a.setConstant(nan);
  p_b.setConstant(nan);
  R_a.setConstant(nan);
  R_b.setConstant(nan);
  J6.setZero(6, nv);
  zero.setZero(nv);
}

RobotTerms::~RobotTerms() = default;

namespace {
template <typename Vec>
void selectRows(TaskSpace space, const Eigen::Matrix<double, 6, 1>& x, Vec&& out) {
  for (int i = 0; i < taskDimension(space); ++i) out[i] = x[spatialRow(space, i)];
}

void frameTerms(const SystemModel& system, RobotTerms& t, pinocchio::FrameIndex fid,
                Eigen::Ref<Eigen::MatrixXd> J, Eigen::Ref<Eigen::VectorXd> Jdot_v,
                Eigen::Ref<Eigen::VectorXd> vel, Eigen::Vector3d& p, Eigen::Matrix3d& R) {
  const pinocchio::Model& model = system.robot();
  pinocchio::Data& data = *t.data;
  const TaskSpace space = system.taskSpace();
  const pinocchio::SE3& oMf = pinocchio::updateFramePlacement(model, data, fid);
  p = oMf.translation();
  R = oMf.rotation();
  t.J6.setZero();
  pinocchio::getFrameJacobian(model, data, fid, pinocchio::LOCAL_WORLD_ALIGNED, t.J6);
  for (int i = 0; i < system.k(); ++i) J.row(i) = t.J6.row(spatialRow(space, i));
  // Classical acceleration at a = 0: d/dt (J v) = Jdot v, linear part of the point, angular part.
  selectRows(space,
             pinocchio::getFrameClassicalAcceleration(model, data, fid,
                                                      pinocchio::LOCAL_WORLD_ALIGNED)
                 .toVector(),
             Jdot_v);
  selectRows(space,
             pinocchio::getFrameVelocity(model, data, fid, pinocchio::LOCAL_WORLD_ALIGNED)
                 .toVector(),
             vel);
}
}  // namespace

void computeRobotTerms(const SystemModel& system, RobotTerms& t, const ConstRef& q,
                       const ConstRef& v) {
  const pinocchio::Model& model = system.robot();
  pinocchio::Data& data = *t.data;
  const int k = system.k();

  pinocchio::crba(model, data, q);
  t.M = data.M;
  t.M.triangularView<Eigen::StrictlyLower>() = t.M.transpose().triangularView<Eigen::StrictlyLower>();
  pinocchio::nonLinearEffects(model, data, q, v);
  t.h = data.nle;
  t.h.array() += system.damping().array() * v.array();

  pinocchio::forwardKinematics(model, data, q, v, ConstRef(t.zero));
  pinocchio::computeJointJacobians(model, data);
  frameTerms(system, t, system.frameA(), t.J_a, t.Jdot_a_v, t.v_a, t.p_a, t.R_a);
  frameTerms(system, t, system.frameB(), t.J_b, t.Jdot_b_v, t.v_b, t.p_b, t.R_b);
  t.J.topRows(k) = t.J_a;
  t.J.bottomRows(k) = t.J_b;
}

}  // namespace bimanual
