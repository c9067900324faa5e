#pragma once
/// The object's pose and velocity from the arms' forward kinematics, and the grasp matrix,
/// [Shahbazi] eqs. (2)-(5).

#include "bimanual/robot_terms.hpp"
#include "bimanual/system_model.hpp"

#include <Eigen/Core>

namespace bimanual {

struct GraspMap {
  explicit GraspMap(const SystemModel& system);

  /// Object CoM position and orientation (world), z_o = fk_b(q), eq. (4): hand b's placement
  /// composed with the inverse of its grasp placement on the object.
  Eigen::Vector3d p_o;
  Eigen::Matrix3d R_o;
  /// (k) z_o: planar (x, y, theta); spatial (p_o, log3(R_o)), the rotation vector.
  Eigen::VectorXd z_o;
  /// (k) v_o = G_ob^-1 J_b v, eq. (5): CoM velocity and angular velocity (world).
  Eigen::VectorXd v_o;
  /// p_{o/i} = p_o - p_i, the CoM relative to grasp point i (world) [m], and its rate.
  Eigen::Vector3d p_oa, p_ob, pdot_oa, pdot_ob;
  /// (k, k) G_oi = [[I, [p_{o/i}]x], [0, I]], eq. (3): v_i = G_oi v_o (planar: rows x, y, theta).
  Eigen::MatrixXd G_oa, G_ob;
  /// (k, k) G_ob^-1 = [[I, -[p_{o/b}]x], [0, I]].
  Eigen::MatrixXd G_ob_inv;
  /// (k, k) time derivatives: [[0, [pdot_{o/i}]x], [0, 0]].
  Eigen::MatrixXd Gdot_oa, Gdot_ob;
  /// (2k, k) grasp matrix G_o = [G_oa; G_ob], eq. (2): the object feels -G_o^T lambda.
  Eigen::MatrixXd G_o;
  /// Mismatch of the object pose seen from hand a (fk_a) and from hand b (fk_b), eq. (4):
  /// position [m] and rotation angle [rad]. Zero on a closed chain.
  double closure_position_error = 0, closure_orientation_error = 0;
};

/// Builds the k x k map [[I, [p]x], [0, I]] of a lever arm p in the task space (planar rows
/// x, y, theta: [[1, 0, p_y], [0, 1, -p_x], [0, 0, 1]]).
void leverMap(TaskSpace space, const Eigen::Vector3d& p, Eigen::Ref<Eigen::MatrixXd> G);
/// The k x k matrix [[0, [p]x], [0, 0]].
void leverMapRate(TaskSpace space, const Eigen::Vector3d& p, Eigen::Ref<Eigen::MatrixXd> G);
/// (2k, k) grasp matrix G_o = [G_oa; G_ob], eq. (3), from the lever arms p_oa = p_o - p_a and
/// p_ob = p_o - p_b (the object's CoM relative to each grasp point, world axes [m]; planar uses
/// their x, y). Inputs are not checked here. Allocates nothing.
void graspMatrix(TaskSpace space, const Eigen::Vector3d& p_oa, const Eigen::Vector3d& p_ob,
                 Eigen::Ref<Eigen::MatrixXd> G_o);

/// Rotation vector log3(R) (angle times axis, angle in [0, pi]).
Eigen::Vector3d log3(const Eigen::Matrix3d& R);

/// Fills `g` from the robot terms. Allocates nothing.
void computeGraspMap(const SystemModel& system, const RobotTerms& robot, GraspMap& g);

}  // namespace bimanual
