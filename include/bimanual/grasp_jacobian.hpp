#pragma once
/// The grasp Jacobian of [Shahbazi] eq. (7) and the object's Jacobian through hand b, eq. (5).

#include "bimanual/grasp_map.hpp"
#include "bimanual/robot_terms.hpp"

#include <Eigen/Core>

namespace bimanual {

struct GraspJacobian {
  explicit GraspJacobian(const SystemModel& system);

  /// (k, k) G_ab = G_oa G_ob^-1 = [[I, [p_b - p_a]x], [0, I]]: independent of the object's CoM.
  Eigen::MatrixXd G_ab;
  /// (k, k) its time derivative.
  Eigen::MatrixXd Gdot_ab;
  /// (k, nv) grasp Jacobian J_g = J_a - G_oa G_ob^-1 J_b, eq. (7). World-aligned.
  /// A rigid grasp keeps J_g v = 0, eq. (6).
  Eigen::MatrixXd J_g;
  /// (k) Jdot_g v = Jdot_a v - Gdot_ab J_b v - G_ab Jdot_b v.
  Eigen::VectorXd Jdot_g_v;
  /// (k, nv) object Jacobian J_ob = G_ob^-1 J_b: v_o = J_ob v, eq. (5).
  Eigen::MatrixXd J_ob;
  /// (k) its drift G_ob^-1 (Jdot_b - Gdot_ob G_ob^-1 J_b) v: vdot_o = J_ob a + Jdot_ob_v.
  Eigen::VectorXd Jdot_ob_v;
  /// (k) scratch
  Eigen::VectorXd tmp;
};

/// Fills `gj`. Allocates nothing.
void computeGraspJacobian(const SystemModel& system, const RobotTerms& robot, const GraspMap& g,
                          GraspJacobian& gj);

}  // namespace bimanual
