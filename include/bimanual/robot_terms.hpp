#pragma once
/// The arms' own terms of [Shahbazi] eq. (1) at a state (q, v), from Pinocchio.

#include "bimanual/system_model.hpp"

#include <Eigen/Core>

#include <memory>

namespace bimanual {

struct RobotTerms {
  explicit RobotTerms(const SystemModel& system);
  RobotTerms(const RobotTerms&) = delete;
  RobotTerms& operator=(const RobotTerms&) = delete;
  ~RobotTerms();

  Eigen::MatrixXd M;         ///< (nv, nv) joint-space inertia M(q), eq. (1)
  Eigen::VectorXd h;         ///< (nv) h(q, v): Coriolis, centrifugal, gravity, plus diag(d) v
  Eigen::MatrixXd J_a;       ///< (k, nv) Jacobian of grasp frame a, world-aligned at the frame
  Eigen::MatrixXd J_b;       ///< (k, nv) Jacobian of grasp frame b
  Eigen::MatrixXd J;         ///< (2k, nv) [J_a; J_b], eq. (1)
  Eigen::VectorXd Jdot_a_v;  ///< (k) Jdot_a v: classical acceleration of frame a at a = 0
  Eigen::VectorXd Jdot_b_v;  ///< (k) Jdot_b v
  Eigen::VectorXd v_a;       ///< (k) J_a v, velocity of frame a
  Eigen::VectorXd v_b;       ///< (k) J_b v
  Eigen::Vector3d p_a, p_b;  ///< world positions of the grasp frames [m]
  Eigen::Matrix3d R_a, R_b;  ///< world orientations of the grasp frames

  std::unique_ptr<pinocchio::Data> data;  ///< Pinocchio's buffers for the robot
  Eigen::Matrix<double, 6, Eigen::Dynamic> J6;  ///< (6, nv) scratch: the full frame Jacobian
  Eigen::VectorXd zero;      ///< (nv) zeros: a = 0 for the drift accelerations
};

/// Fills `t` at (q, v). Allocates nothing. Inputs are not checked here (the controller checks).
void computeRobotTerms(const SystemModel& system, RobotTerms& t,
                       const Eigen::Ref<const Eigen::VectorXd>& q,
                       const Eigen::Ref<const Eigen::VectorXd>& v);

}  // namespace bimanual
