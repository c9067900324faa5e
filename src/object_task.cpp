#include "bimanual/object_task.hpp"

#include "bimanual/errors.hpp"
#include "bimanual/projector.hpp"
#include "bimanual/structured_route.hpp"

#include <cmath>
#include <limits>
#include <sstream>

namespace bimanual {

ObjectReference ObjectReference::planar(const Eigen::Vector3d& z, const Eigen::Vector3d& v,
                                        const Eigen::Vector3d& vdot) {
  ObjectReference r;
  r.position << z.x(), z.y(), 0.0;
  r.rotation = planarPose(0, 0, z.z()).topLeftCorner<3, 3>();
  r.velocity = v;
  r.acceleration = vdot;
  return r;
}

ObjectReference ObjectReference::spatial(const Eigen::Matrix4d& pose,
                                         const Eigen::Matrix<double, 6, 1>& v,
                                         const Eigen::Matrix<double, 6, 1>& vdot) {
  ObjectReference r;
  r.position = pose.topRightCorner<3, 1>();
  r.rotation = pose.topLeftCorner<3, 3>();
  r.velocity = v;
  r.acceleration = vdot;
  return r;
}

ObjectTask::ObjectTask(int nv, int k) : qr(nv, 2 * k) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  error.setConstant(k, nan);
  a_o.setConstant(k, nan);
  K.setConstant(2 * k, nv, nan);
  rhs.setConstant(2 * k, nan);
  Q.setConstant(nv, nv, nan);
  householder_workspace.setZero(nv);
  y.setConstant(2 * k, nan);
  dv.setConstant(k, nan);
  a_posture.setZero(nv);
  posture_error.setZero(nv);
  a_des.setConstant(nv, nan);
}

void objectPoseError(TaskSpace space, const ObjectReference& ref, const GraspMap& g,
                     Eigen::Ref<Eigen::VectorXd> e) {
  if (space == TaskSpace::Planar) {
    const double theta_des = std::atan2(ref.rotation(1, 0), ref.rotation(0, 0));
    e[0] = ref.position.x() - g.p_o.x();
    e[1] = ref.position.y() - g.p_o.y();
    e[2] = std::remainder(theta_des - g.z_o[2], 2.0 * M_PI);
  } else {
    e.head<3>() = ref.position - g.p_o;
    e.tail<3>() = log3(ref.rotation * g.R_o.transpose());
  }
}

namespace {
/// a_o = vdot_o,des + K_d dv + K_p e with k known at compile time (fixed-size products).
template <int K>
void commandedFixed(const ObjectTaskGains& gains, const ObjectReference& ref, ObjectTask& task) {
  using MatK = Eigen::Matrix<double, K, K>;
  using VecK = Eigen::Matrix<double, K, 1>;
  const MatK Kd = gains.Kd, Kp = gains.Kp;
  VecK a_o = ref.acceleration;
  a_o.noalias() += Kd * VecK(task.dv);
  a_o.noalias() += Kp * VecK(task.error);
  task.a_o = a_o;
}
}  // namespace

void commandedObjectAcceleration(const SystemModel& system, const GraspMap& g,
                                 const ObjectReference& ref, const ObjectTaskGains& gains,
                                 ObjectTask& task) {
  objectPoseError(system.taskSpace(), ref, g, task.error);
  task.dv = ref.velocity - g.v_o;
  if (system.k() == 6) return commandedFixed<6>(gains, ref, task);
  if (system.k() == 3) return commandedFixed<3>(gains, ref, task);
  task.a_o = ref.acceleration;
  task.a_o.noalias() += gains.Kd * task.dv;
  task.a_o.noalias() += gains.Kp * task.error;
}

bool tryComputeObjectTaskFactored(const SystemModel& system, const GraspJacobian& gj,
                                  const GraspMap& g, const ObjectReference& ref,
                                  const ObjectTaskGains& gains,
                                  const Eigen::Ref<const Eigen::VectorXd>& q,
                                  const Eigen::Ref<const Eigen::VectorXd>& v,
                                  const Eigen::Ref<const Eigen::MatrixXd>& KT_qr,
                                  const Eigen::Ref<const Eigen::VectorXd>& hcoeffs, int rank,
                                  double min_abs_diag_R, double max_abs_diag_R, ObjectTask& task) {
  const int k = system.k(), k2 = 2 * k;
  commandedObjectAcceleration(system, g, ref, gains, task);
  task.rhs.head(k) = -gj.Jdot_g_v;
  task.rhs.tail(k) = task.a_o - gj.Jdot_ob_v;
  // Null-space posture task: a_des = K^+ (rhs - K a_post) + a_post, K a_post by blocks.
  const bool posture = gains.posture_kp != 0.0 || gains.posture_kd != 0.0;
  if (posture) {
    task.a_posture = -gains.posture_kd * v;
    if (gains.posture_kp != 0.0) {
      configurationDifference(system, q, gains.q_posture, task.posture_error);
      task.a_posture += gains.posture_kp * task.posture_error;
    }
    task.rhs.head(k).noalias() -= gj.J_g * task.a_posture;
    task.rhs.tail(k).noalias() -= gj.J_ob * task.a_posture;
  }
  task.rank = rank;
  task.min_abs_diag_R = min_abs_diag_R;
  task.max_abs_diag_R = max_abs_diag_R;
  if (rank < k2) {
    task.a_des.setConstant(std::numeric_limits<double>::quiet_NaN());
    return false;
  }
  // K = R^T Q_1^T: a = Q_1 R^-T rhs = Q [R^-T rhs; 0], Q applied as its 2k reflectors.
  task.y = task.rhs;
  solveUpperTransposeInPlace(KT_qr, k2, task.y);
  task.a_des.head(k2) = task.y;
  task.a_des.tail(task.a_des.size() - k2).setZero();
  applyQ(KT_qr, hcoeffs, k2, task.a_des);
  if (posture) task.a_des += task.a_posture;
  return true;
}

bool tryComputeObjectTask(const SystemModel& system, const GraspMap& g, const GraspJacobian& gj,
                          const ObjectReference& ref, const ObjectTaskGains& gains,
                          const Eigen::Ref<const Eigen::VectorXd>& q,
                          const Eigen::Ref<const Eigen::VectorXd>& v, double rank_tolerance,
                          ObjectTask& task) {
  const int k = system.k();
  commandedObjectAcceleration(system, g, ref, gains, task);

  task.K.topRows(k) = gj.J_g;
  task.K.bottomRows(k) = gj.J_ob;
  task.rhs.head(k) = -gj.Jdot_g_v;
  task.rhs.tail(k) = task.a_o - gj.Jdot_ob_v;

  // Null-space posture task: a_des = K^+ (rhs - K a_post) + a_post.
  const bool posture = gains.posture_kp != 0.0 || gains.posture_kd != 0.0;
  if (posture) {
    task.a_posture = -gains.posture_kd * v;
    if (gains.posture_kp != 0.0) {
      configurationDifference(system, q, gains.q_posture, task.posture_error);
      task.a_posture += gains.posture_kp * task.posture_error;
    }
    task.rhs.noalias() -= task.K * task.a_posture;
  }

  // K^T = Q [R; 0]; rank by the diagonal of R, as for J_g in the projector.
  const int k2 = 2 * k;
  task.qr.compute(task.K.transpose());
  task.rank = qrDiagonalRank(task.qr.matrixQR(), rank_tolerance, task.min_abs_diag_R,
                             task.max_abs_diag_R);
  if (task.rank < k2) {
    task.a_des.setConstant(std::numeric_limits<double>::quiet_NaN());
    return false;
  }
  // Minimum-norm solution of K a = rhs: K = R^T Q_1^T, a = Q_1 R^-T rhs.
  task.y = task.rhs;
  task.qr.matrixQR()
      .topLeftCorner(k2, k2)
      .triangularView<Eigen::Upper>()
      .transpose()
      .solveInPlace(task.y);
  task.qr.householderQ().evalTo(task.Q, task.householder_workspace);
  task.a_des.noalias() = task.Q.leftCols(k2) * task.y;
  if (posture) task.a_des += task.a_posture;
  return true;
}

void computeObjectTask(const SystemModel& system, const GraspMap& g, const GraspJacobian& gj,
                       const ObjectReference& ref, const ObjectTaskGains& gains,
                       const Eigen::Ref<const Eigen::VectorXd>& q,
                       const Eigen::Ref<const Eigen::VectorXd>& v, double rank_tolerance,
                       ObjectTask& task) {
  if (!tryComputeObjectTask(system, g, gj, ref, gains, q, v, rank_tolerance, task)) {
    const int k = system.k();
    std::ostringstream msg;
    msg << "object task: [J_g; J_ob] must have rank 2k = " << 2 * k
        << " for eq. (21); got smallest pivot |diag(R)| = " << detail::fmt(task.min_abs_diag_R)
        << " <= rank_tolerance = " << detail::fmt(rank_tolerance) << " (rank " << task.rank
        << " of " << 2 * k
        << ", QR of [J_g; J_ob]^T): the arms are at a singular configuration";
    throw SingularConfiguration(msg.str());
  }
}

}  // namespace bimanual
