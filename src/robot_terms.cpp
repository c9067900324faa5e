// The only per-step translation unit that calls Pinocchio's algorithms. Every call uses the
// default scalar and Eigen::Ref<const Eigen::VectorXd> arguments (computeFrameJacobian: the plain
// vector and Data::Matrix6x) so that it links against the explicit instantiations of
// libpinocchio_default instead of instantiating the templates here.
#include "bimanual/robot_terms.hpp"

#include <pinocchio/algorithm/center-of-mass.hpp>
#include <pinocchio/algorithm/compute-all-terms.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/joint-configuration.hpp>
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
  q_copy.setZero(system.nq());
}

RobotTerms::~RobotTerms() = default;

const char* termsAlgorithmName(TermsAlgorithm algorithm) {
  switch (algorithm) {
    case TermsAlgorithm::JointJacobians: return "joint_jacobians";
    case TermsAlgorithm::AllTerms: return "all_terms";
    case TermsAlgorithm::CrbaWorldNle: return "crba_world_nle";
    case TermsAlgorithm::CrbaWorldRnea: return "crba_world_rnea";
    case TermsAlgorithm::FrameJacobians: return "frame_jacobians";
  }
  return "unknown";
}

namespace {

/// Where a hand's Jacobian comes from: the joint Jacobians data.J and placements data.oMi of a
/// previous pass, or computeFrameJacobian (which computes both along the hand's support).
enum class JacobianSource { JointJacobians, ComputeFrameJacobian };
/// Where the drift accelerations of the hand's joint are: data.a (forwardKinematics with a = 0,
/// computeAllTerms) or data.a_gf (nonLinearEffects, rnea: the base accelerates at -g).
enum class DriftSource { A, AGravity };

template <typename Vec>
void selectRows(TaskSpace space, const Eigen::Matrix<double, 6, 1>& x, Vec&& out) {
  for (int i = 0; i < taskDimension(space); ++i) out[i] = x[spatialRow(space, i)];
}

void frameTerms(const SystemModel& system, RobotTerms& t, pinocchio::FrameIndex fid,
                JacobianSource jacobian, DriftSource drift, Eigen::Ref<Eigen::MatrixXd> J,
                Eigen::Ref<Eigen::VectorXd> Jdot_v, Eigen::Ref<Eigen::VectorXd> vel,
                Eigen::Vector3d& p, Eigen::Matrix3d& R) {
  const pinocchio::Model& model = system.robot();
  pinocchio::Data& data = *t.data;
  const TaskSpace space = system.taskSpace();
  const pinocchio::JointIndex joint = model.frames[fid].parentJoint;
  t.J6.setZero();
  if (jacobian == JacobianSource::JointJacobians) {
    pinocchio::updateFramePlacement(model, data, fid);
    pinocchio::getFrameJacobian(model, data, fid, pinocchio::LOCAL_WORLD_ALIGNED, t.J6);
  } else {  // sets data.oMi along the support and data.oMf[fid]
    pinocchio::computeFrameJacobian(model, data, t.q_copy, fid, pinocchio::LOCAL_WORLD_ALIGNED,
                                    t.J6);
  }
  const pinocchio::SE3& oMf = data.oMf[fid];
  p = oMf.translation();
  R = oMf.rotation();
  for (int i = 0; i < system.k(); ++i) J.row(i) = t.J6.row(spatialRow(space, i));
  if (drift == DriftSource::AGravity) {
    // a_gf = a - X g with X the motion transform from the world to the joint: gravity is a
    // constant spatial motion of the world (linear only), so a = a_gf + oMi^-1 g exactly, and
    // only this joint's a is needed.
    data.a[joint] = data.a_gf[joint] + data.oMi[joint].actInv(model.gravity);
  }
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

/// The sources of the frame terms after `algorithm`'s passes.
void sourcesOf(TermsAlgorithm algorithm, JacobianSource& jacobian, DriftSource& drift) {
  jacobian = algorithm == TermsAlgorithm::FrameJacobians ? JacobianSource::ComputeFrameJacobian
                                                         : JacobianSource::JointJacobians;
  drift = (algorithm == TermsAlgorithm::JointJacobians || algorithm == TermsAlgorithm::AllTerms)
              ? DriftSource::A
              : DriftSource::AGravity;
}

}  // namespace

void computeFrameTerms(const SystemModel& system, RobotTerms& t, pinocchio::FrameIndex fid,
                       Eigen::Ref<Eigen::MatrixXd> J, Eigen::Ref<Eigen::VectorXd> Jdot_v,
                       Eigen::Ref<Eigen::VectorXd> velocity, Eigen::Vector3d& position,
                       Eigen::Matrix3d& rotation) {
  JacobianSource jacobian;
  DriftSource drift;
  sourcesOf(t.algorithm, jacobian, drift);
  frameTerms(system, t, fid, jacobian, drift, J, Jdot_v, velocity, position, rotation);
}

void computeCenterOfMassTerms(const SystemModel& system, RobotTerms& t, const ConstRef& q,
                              const ConstRef& v, Eigen::Ref<Eigen::MatrixXd> J_com,
                              Eigen::Vector3d& com, Eigen::Vector3d& com_velocity,
                              Eigen::Vector3d& Jdot_com_v) {
  const pinocchio::Model& model = system.robot();
  pinocchio::Data& data = *t.data;
  // Second-order kinematics at a = 0: data.acom[0] is Jdot_com v. It rewrites data.oMi, data.v
  // and data.a with the values of this (q, v) (data.a_gf, which the frame terms read, stays).
  pinocchio::centerOfMass(model, data, q, v, ConstRef(t.zero), false);
  com = data.com[0];
  com_velocity = data.vcom[0];
  Jdot_com_v = data.acom[0];
  pinocchio::jacobianCenterOfMass(model, data, false);  // from data.oMi
  J_com = data.Jcom;
}

void configurationDifference(const SystemModel& system, const ConstRef& q0, const ConstRef& q1,
                             Eigen::Ref<Eigen::VectorXd> out) {
  pinocchio::difference(system.robot(), q0, q1, out);
}

void computeRobotTerms(const SystemModel& system, RobotTerms& t, const ConstRef& q,
                       const ConstRef& v, TermsAlgorithm algorithm) {
  const pinocchio::Model& model = system.robot();
  pinocchio::Data& data = *t.data;
  const int k = system.k();

  // M (upper triangle in data.M) and h (without damping) into data.M, and data.nle or data.tau.
  JacobianSource jacobian = JacobianSource::JointJacobians;
  DriftSource drift = DriftSource::AGravity;
  const Eigen::VectorXd* h = &data.nle;
  switch (algorithm) {
    case TermsAlgorithm::JointJacobians:
      pinocchio::crba(model, data, q);
      pinocchio::nonLinearEffects(model, data, q, v);
      pinocchio::forwardKinematics(model, data, q, v, ConstRef(t.zero));
      pinocchio::computeJointJacobians(model, data);
      drift = DriftSource::A;
      break;
    case TermsAlgorithm::AllTerms:
      pinocchio::computeAllTerms(model, data, q, v);
      drift = DriftSource::A;
      break;
    case TermsAlgorithm::CrbaWorldNle:
      pinocchio::crba(model, data, q, pinocchio::Convention::WORLD);
      pinocchio::nonLinearEffects(model, data, q, v);
      break;
    case TermsAlgorithm::CrbaWorldRnea:
      pinocchio::crba(model, data, q, pinocchio::Convention::WORLD);
      pinocchio::rnea(model, data, q, v, ConstRef(t.zero));
      h = &data.tau;
      break;
    case TermsAlgorithm::FrameJacobians:
      pinocchio::crba(model, data, q);
      pinocchio::nonLinearEffects(model, data, q, v);
      t.q_copy = q;
      jacobian = JacobianSource::ComputeFrameJacobian;
      break;
  }
  t.algorithm = algorithm;
  t.M = data.M;
  t.M.triangularView<Eigen::StrictlyLower>() = t.M.transpose().triangularView<Eigen::StrictlyLower>();
  t.h = *h;
  t.h.array() += system.damping().array() * v.array();

  frameTerms(system, t, system.frameA(), jacobian, drift, t.J_a, t.Jdot_a_v, t.v_a, t.p_a, t.R_a);
  frameTerms(system, t, system.frameB(), jacobian, drift, t.J_b, t.Jdot_b_v, t.v_b, t.p_b, t.R_b);
  t.J.topRows(k) = t.J_a;
  t.J.bottomRows(k) = t.J_b;
}

}  // namespace bimanual
