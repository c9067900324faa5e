#pragma once
/// The arms' own terms of [Shahbazi] eq. (1) at a state (q, v), from Pinocchio.

#include "bimanual/system_model.hpp"

#include <Eigen/Core>

#include <array>
#include <memory>

namespace bimanual {

/// Sequences of Pinocchio algorithms that fill RobotTerms. All give the same terms up to rounding
/// (tests/cpp/test_robot_terms.cpp compares them to 1e-13); they differ in what they compute
/// twice or compute without use. bench/bimanual_terms_bench times them.
enum class TermsAlgorithm {
  /// crba, nonLinearEffects, forwardKinematics(q, v, 0), computeJointJacobians, then per hand
  /// updateFramePlacement, getFrameJacobian, getFrameVelocity, getFrameClassicalAcceleration.
  /// Four passes over the tree, each computing the joint placements again; the reference of the
  /// tests and the bench.
  JointJacobians,
  /// computeAllTerms: M, nle, data.J, oMi, v and the drift accelerations data.a in one forward
  /// and one backward pass, plus what the step does not use (dJ, centroidal terms, CoM, energy).
  AllTerms,
  /// crba in Pinocchio's WORLD convention, which leaves oMi and the joint Jacobians data.J as
  /// by-products, then nonLinearEffects, whose data.v and data.a_gf (drift accelerations with
  /// the base accelerating at -g) give the hand velocities and Jdot v: no kinematics pass.
  CrbaWorldNle,
  /// As CrbaWorldNle with h from rnea(q, v, 0) (data.tau): the same passes. In Pinocchio 4.1
  /// rnea is 1-3 % faster than nonLinearEffects (its forward step forms I a_gf and v x (I v) in
  /// place; nonLinearEffects goes through Inertia::vxiv).
  CrbaWorldRnea,
  /// crba, nonLinearEffects, then computeFrameJacobian per hand (forward kinematics and the
  /// Jacobian over the hand's supporting joints only); drifts from data.a_gf as in CrbaWorldNle.
  FrameJacobians,
};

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
  Eigen::VectorXd q_copy;    ///< (nq) scratch: q as the plain vector computeFrameJacobian takes
  /// The algorithm of the last computeRobotTerms (computeFrameTerms reads the same passes).
  TermsAlgorithm algorithm = TermsAlgorithm::CrbaWorldRnea;
};

/// Every TermsAlgorithm, in declaration order.
inline constexpr std::array<TermsAlgorithm, 5> kTermsAlgorithms{
    TermsAlgorithm::JointJacobians, TermsAlgorithm::AllTerms, TermsAlgorithm::CrbaWorldNle,
    TermsAlgorithm::CrbaWorldRnea, TermsAlgorithm::FrameJacobians};

/// The one computeRobotTerms uses unless told otherwise: the fastest on the planar system, Baxter
/// and TALOS (bench/bimanual_terms_bench: 1.25x, 1.33x, 1.40x faster than JointJacobians).
inline constexpr TermsAlgorithm kDefaultTermsAlgorithm = TermsAlgorithm::CrbaWorldRnea;

/// snake_case name of an algorithm ("joint_jacobians", "all_terms", ...), as the bench prints it.
const char* termsAlgorithmName(TermsAlgorithm algorithm);

/// Fills `t` at (q, v) with `algorithm`. Allocates nothing. Inputs are not checked here (the
/// controller checks).
void computeRobotTerms(const SystemModel& system, RobotTerms& t,
                       const Eigen::Ref<const Eigen::VectorXd>& q,
                       const Eigen::Ref<const Eigen::VectorXd>& v,
                       TermsAlgorithm algorithm = kDefaultTermsAlgorithm);

/// The terms of one more frame `fid` after computeRobotTerms at the same (q, v): its k-row
/// Jacobian (world-aligned at the frame), Jdot v, velocity, position and orientation, from the
/// passes that computeRobotTerms ran. Allocates nothing.
void computeFrameTerms(const SystemModel& system, RobotTerms& t, pinocchio::FrameIndex fid,
                       Eigen::Ref<Eigen::MatrixXd> J, Eigen::Ref<Eigen::VectorXd> Jdot_v,
                       Eigen::Ref<Eigen::VectorXd> velocity, Eigen::Vector3d& position,
                       Eigen::Matrix3d& rotation);

/// The robot's centre of mass after computeRobotTerms at the same (q, v): position, velocity,
/// the (3, nv) Jacobian J_com and Jdot_com v (its acceleration at a = 0). One more
/// forward-kinematics pass. Allocates nothing.
void computeCenterOfMassTerms(const SystemModel& system, RobotTerms& t,
                              const Eigen::Ref<const Eigen::VectorXd>& q,
                              const Eigen::Ref<const Eigen::VectorXd>& v,
                              Eigen::Ref<Eigen::MatrixXd> J_com, Eigen::Vector3d& com,
                              Eigen::Vector3d& com_velocity, Eigen::Vector3d& Jdot_com_v);

/// Pinocchio's configuration difference: out (nv) = q1 minus q0 on the model's configuration
/// space (the velocity that moves q0 to q1 in unit time). Equal to q1 - q0 for revolute and
/// prismatic joints; a free flyer's base error is the SE(3) log in its local frame, a quaternion
/// is never subtracted. Inputs are not checked here. Allocates nothing.
void configurationDifference(const SystemModel& system, const Eigen::Ref<const Eigen::VectorXd>& q0,
                             const Eigen::Ref<const Eigen::VectorXd>& q1,
                             Eigen::Ref<Eigen::VectorXd> out);

}  // namespace bimanual
