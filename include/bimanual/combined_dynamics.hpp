#pragma once
/// The object's dynamics (2) folded into the arms' dynamics (1): [Shahbazi] eq. (8),
/// M_hat a + h_hat = S^T tau + J_g^T lambda_a.

#include "bimanual/grasp_jacobian.hpp"
#include "bimanual/grasp_map.hpp"
#include "bimanual/robot_terms.hpp"

#include <Eigen/Core>

namespace bimanual {

struct CombinedDynamics {
  explicit CombinedDynamics(const SystemModel& system);

  /// (k, k) object inertia M_o at its CoM, world-aligned, eq. (2): blkdiag(m I, R I_o R^T);
  /// planar diag(m, m, I_zz).
  Eigen::MatrixXd M_o;
  /// (k) h_o = [-m g; w x (I w)] (planar [-m g_x, -m g_y, 0]), eq. (2).
  Eigen::VectorXd h_o;
  /// (nv, nv) M_hat = M + J_b^T G_ob^-T M_o G_ob^-1 J_b = M + J_ob^T M_o J_ob, eq. (8).
  Eigen::MatrixXd M_hat;
  /// (nv) h_hat = h + J_ob^T (h_o + M_o G_ob^-1 (Jdot_b - Gdot_ob G_ob^-1 J_b) v), eq. (8).
  Eigen::VectorXd h_hat;
  /// scratch: (k, nv) M_o J_ob and (k) object wrench
  Eigen::MatrixXd MoJob;
  Eigen::VectorXd w;
};

/// The gravity part of the object's bias h_o, eq. (2): [-m g; 0] (planar [-m g_x, -m g_y, 0]),
/// the whole of h_o when the object does not rotate. Allocates nothing.
void objectGravityBias(const SystemModel& system, const ObjectModel& object,
                       Eigen::Ref<Eigen::VectorXd> h_o_gravity);

/// Object inertia and bias (M_o, h_o) at orientation R and angular velocity (world) of v_o.
void objectDynamics(const SystemModel& system, const ObjectModel& object,
                    const Eigen::Matrix3d& R_o, const Eigen::Ref<const Eigen::VectorXd>& v_o,
                    Eigen::Ref<Eigen::MatrixXd> M_o, Eigen::Ref<Eigen::VectorXd> h_o);

/// Fills `cd`. Allocates nothing.
void computeCombinedDynamics(const SystemModel& system, const RobotTerms& robot,
                             const GraspMap& g, const GraspJacobian& gj, CombinedDynamics& cd);

}  // namespace bimanual
