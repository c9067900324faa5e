#pragma once
/// Desired constraint-consistent joint acceleration from an object-pose reference with PD gains,
/// [Shahbazi] eq. (21):
///   a_des = [J_g; J_ob]^+ ([0; a_o] - [Jdot_g v; G_ob^-1 (Jdot_b - Gdot_ob G_ob^-1 J_b) v]),
///   a_o = vdot_o,des + K_d (v_o,des - v_o) + K_p e(z_o,des, z_o).
/// Our text copy of eq. (21) drops two dots; the drift terms are Jdot_g v and
/// (Jdot_b - Gdot_ob G_ob^-1 J_b) v, as the derivative of eqs. (5)-(6) requires.
/// The pose error e is (x, y, wrap(theta_des - theta)) in the plane and
/// (p_des - p_o, log3(R_des R_o^T)) in space (world-frame rotation vector, not Euler angles).
/// With nv > 2k a joint-space posture task acts in the null space of [J_g; J_ob].
/// K = [J_g; J_ob] is factorised as K^T = Q [R; 0] (Householder QR) and its rank decided by the
/// diagonal of R against the relative tolerance (qrDiagonalRank), the same test as the
/// projector's for J_g; the minimum-norm solution is then a = Q_1 R^-T rhs. (A Cholesky of K K^T
/// squares the condition number, and its rank test was fooled by rounding at a singularity.)

#include "bimanual/grasp_jacobian.hpp"
#include "bimanual/grasp_map.hpp"

#include <Eigen/Core>
#include <Eigen/QR>

namespace bimanual {

/// Reference for the object's CoM frame. Velocities and accelerations are k-vectors, world
/// frame, linear first: planar (vx, vy, wz), spatial (v, w).
struct ObjectReference {
  Eigen::Vector3d position = Eigen::Vector3d::Zero();     ///< [m]
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
  Eigen::VectorXd velocity;      ///< (k)
  Eigen::VectorXd acceleration;  ///< (k)

  /// Planar reference from z = (x, y, theta), v and vdot (3-vectors).
  static ObjectReference planar(const Eigen::Vector3d& z, const Eigen::Vector3d& v,
                                const Eigen::Vector3d& vdot);
  /// Spatial reference from a 4x4 pose and 6-vectors v = (v, w), vdot.
  static ObjectReference spatial(const Eigen::Matrix4d& pose,
                                 const Eigen::Matrix<double, 6, 1>& v,
                                 const Eigen::Matrix<double, 6, 1>& vdot);
};

struct ObjectTaskGains {
  Eigen::MatrixXd Kp;  ///< (k, k) positive definite [1/s^2]
  Eigen::MatrixXd Kd;  ///< (k, k) positive definite [1/s]
  double posture_kp = 0.0;   ///< null-space posture stiffness [1/s^2] (nv > 2k only)
  double posture_kd = 0.0;   ///< null-space joint damping [1/s]
  Eigen::VectorXd q_posture;  ///< (nq) posture reference; empty = the neutral configuration
};

struct ObjectTask {
  ObjectTask(int nv, int k);
  Eigen::VectorXd error;      ///< (k) pose error e(z_o,des, z_o)
  Eigen::VectorXd a_o;        ///< (k) commanded object acceleration
  Eigen::MatrixXd K;          ///< (2k, nv) [J_g; J_ob]
  Eigen::VectorXd rhs;        ///< (2k)
  Eigen::HouseholderQR<Eigen::MatrixXd> qr;  ///< K^T = Q [R; 0] (nv x 2k)
  Eigen::MatrixXd Q;          ///< (nv, nv) orthogonal factor of K^T
  Eigen::VectorXd householder_workspace;  ///< (nv)
  /// Smallest and largest |diag(R)| of the QR of K^T, and the numerical rank of K (2k on
  /// success), by qrDiagonalRank.
  double min_abs_diag_R = 0, max_abs_diag_R = 0;
  int rank = 0;
  Eigen::VectorXd y;          ///< (2k) scratch: R^-T rhs
  Eigen::VectorXd dv;         ///< (k) scratch: velocity error
  Eigen::VectorXd a_posture;  ///< (nv) null-space posture acceleration
  /// (nv) q_posture minus q on the configuration space (pinocchio::difference)
  Eigen::VectorXd posture_error;
  Eigen::VectorXd a_des;      ///< (nv) the result of eq. (21)
};

/// Pose error e(z_des, z) in the task space. Allocates nothing.
void objectPoseError(TaskSpace space, const ObjectReference& ref, const GraspMap& g,
                     Eigen::Ref<Eigen::VectorXd> e);

/// Eq. (21) into task.a_des. Needs nv >= 2k; throws SingularConfiguration if [J_g; J_ob] has
/// rank below 2k. `q` and `v` are the current state (for the posture task). Allocates nothing.
void computeObjectTask(const SystemModel& system, const GraspMap& g, const GraspJacobian& gj,
                       const ObjectReference& ref, const ObjectTaskGains& gains,
                       const Eigen::Ref<const Eigen::VectorXd>& q,
                       const Eigen::Ref<const Eigen::VectorXd>& v, double rank_tolerance,
                       ObjectTask& task);
/// The same without exceptions: returns false (a_des NaN) when [J_g; J_ob] has rank below 2k
/// (task.rank, task.min_abs_diag_R). Allocates nothing.
bool tryComputeObjectTask(const SystemModel& system, const GraspMap& g, const GraspJacobian& gj,
                          const ObjectReference& ref, const ObjectTaskGains& gains,
                          const Eigen::Ref<const Eigen::VectorXd>& q,
                          const Eigen::Ref<const Eigen::VectorXd>& v, double rank_tolerance,
                          ObjectTask& task);

/// The commanded object acceleration of eq. (21): task.error, task.dv and
/// task.a_o = vdot_o,des + K_d (v_o,des - v_o) + K_p e. Allocates nothing.
void commandedObjectAcceleration(const SystemModel& system, const GraspMap& g,
                                 const ObjectReference& ref, const ObjectTaskGains& gains,
                                 ObjectTask& task);

/// Eq. (21) with K^T already factorised (the structured route, structured_route.hpp): `KT_qr`
/// (nv x 2k) and `hcoeffs` (2k) hold the Householder QR of [J_g; J_ob]^T, `rank` and the
/// smallest and largest |diag(R)| its qrDiagonalRank test. a_des = Q_1 R^-T rhs with Q applied
/// as reflectors (task.K and task.Q are not formed). Returns false (a_des NaN) when the rank is
/// below 2k. Allocates nothing.
bool tryComputeObjectTaskFactored(const SystemModel& system, const GraspJacobian& gj,
                                  const GraspMap& g, const ObjectReference& ref,
                                  const ObjectTaskGains& gains,
                                  const Eigen::Ref<const Eigen::VectorXd>& q,
                                  const Eigen::Ref<const Eigen::VectorXd>& v,
                                  const Eigen::Ref<const Eigen::MatrixXd>& KT_qr,
                                  const Eigen::Ref<const Eigen::VectorXd>& hcoeffs, int rank,
                                  double min_abs_diag_R, double max_abs_diag_R, ObjectTask& task);

}  // namespace bimanual
