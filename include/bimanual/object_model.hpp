#pragma once
/// The rigidly held object: its inertia and where the two grasp frames sit on it.

#include <Eigen/Core>

namespace bimanual {

/// The object held by both hands. Its frame has its origin at the centre of mass (CoM).
struct ObjectModel {
  double mass = 1.0;                                        ///< m_o [kg]
  Eigen::Matrix3d inertia = Eigen::Matrix3d::Identity();    ///< about the CoM, object frame [kg m^2]
  /// Placement of grasp frame a in the object frame (4x4 homogeneous): the rigid grasp of hand a.
  Eigen::Matrix4d grasp_a = Eigen::Matrix4d::Identity();
  /// Placement of grasp frame b in the object frame (4x4 homogeneous).
  Eigen::Matrix4d grasp_b = Eigen::Matrix4d::Identity();

  /// The object whose CoM frame is at `object_pose` (4x4, world) while the hands are at
  /// `hand_a_pose` and `hand_b_pose` (4x4, world): grasp_i = object_pose^-1 hand_i_pose.
  static ObjectModel fromPoses(double mass, const Eigen::Matrix3d& inertia,
                               const Eigen::Matrix4d& object_pose,
                               const Eigen::Matrix4d& hand_a_pose,
                               const Eigen::Matrix4d& hand_b_pose);

  /// A planar object (rotation about z) with rotational inertia `izz` about its CoM; the other
  /// principal moments are set to `izz` too (they do not enter planar motion).
  static ObjectModel planar(double mass, double izz, const Eigen::Vector3d& grasp_a_xytheta,
                            const Eigen::Vector3d& grasp_b_xytheta);

  /// Throws InvalidArgument naming the field if the mass is not positive, the inertia not
  /// symmetric positive definite, or a grasp placement not a rigid transform.
  void validate() const;
};

/// 4x4 homogeneous transform of a planar pose (x, y, theta): rotation theta about z.
Eigen::Matrix4d planarPose(double x, double y, double theta);

/// Inverse of a rigid 4x4 transform.
Eigen::Matrix4d inverseRigid(const Eigen::Matrix4d& T);

}  // namespace bimanual
