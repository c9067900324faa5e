#pragma once
/// The task space of the grasp: planar (k = 3: x, y, theta about z) or spatial (k = 6).
/// Every k-vector (velocities, forces) is expressed in the world-aligned frame at its point
/// (Pinocchio's LOCAL_WORLD_ALIGNED), linear part first, angular part second.

#include <Eigen/Core>

namespace bimanual {

enum class TaskSpace {
  Planar,   ///< k = 3: (x, y, theta); motion in the world's x-y plane, rotations about z
  Spatial,  ///< k = 6: (x, y, z, rx, ry, rz)
};

/// Number of constrained directions per hand, k.
constexpr int taskDimension(TaskSpace space) { return space == TaskSpace::Planar ? 3 : 6; }

/// Row of the 6-D (linear; angular) spatial vector that holds task coordinate i:
/// planar {0, 1, 5} (vx, vy, wz), spatial {0..5}.
constexpr int spatialRow(TaskSpace space, int i) {
  return space == TaskSpace::Planar ? (i < 2 ? i : 5) : i;
}

/// Skew-symmetric matrix [p]x with [p]x w = p x w.
inline Eigen::Matrix3d skew(const Eigen::Vector3d& p) {
  Eigen::Matrix3d S;
  S << 0, -p.z(), p.y(), p.z(), 0, -p.x(), -p.y(), p.x(), 0;
  return S;
}

}  // namespace bimanual
