#pragma once
/// The contacts of a whole-body system: N >= 2 grasps of the one object and M >= 0 contacts with
/// the world, each a frame of the robot. Every contact constrains some rows of its frame's
/// world-aligned twist (linear first, angular second, at the frame's origin):
///   rigid and surface contacts all k rows, point contacts the linear rows only.
/// A rigid contact is bilateral (a weld); a surface contact has the same rows but is unilateral,
/// with Coulomb friction and its centre of pressure inside a rectangle; a point contact transmits
/// a force inside a friction cone (CENTAURO's locked wheels). The rows are equalities in the
/// dynamics; the unilateral, friction and centre-of-pressure conditions are checked on the
/// computed forces (WholeBodyReport).

#include "bimanual/task_space.hpp"

#include <pinocchio/multibody/fwd.hpp>

#include <Eigen/Core>

#include <string>

namespace bimanual {

enum class ContactType {
  Rigid,    ///< all k rows, bilateral (a welded grasp or foot)
  Surface,  ///< all k rows, unilateral along the frame's z, friction and centre of pressure
  Point,    ///< the linear rows (3; planar 2), unilateral along the frame's z, friction
};

/// "rigid", "surface", "point".
const char* toString(ContactType type);

/// Rows a contact of `type` adds to J_c: k for rigid and surface, 3 (planar 2) for point.
constexpr int contactDimension(TaskSpace space, ContactType type) {
  return type == ContactType::Point ? (space == TaskSpace::Planar ? 2 : 3) : taskDimension(space);
}

/// A grasp of the object beyond a and b.
struct GraspSpec {
  std::string frame;
  Eigen::Matrix4d placement = Eigen::Matrix4d::Identity();  ///< of the frame in the object frame
  ContactType type = ContactType::Rigid;
  pinocchio::FrameIndex frame_id = 0;  ///< set by SystemModel::addGrasp
};

/// A contact with the world, held still (J_c v = 0 on its rows). Surface and point contacts:
/// the frame's z axis is the contact normal, pointing from the ground into the robot.
struct WorldContactSpec {
  std::string frame;
  ContactType type = ContactType::Surface;
  double friction = 0.7;  ///< Coulomb coefficient mu (surface and point) > 0
  /// Surface: half-lengths of the rectangular sole along the frame's x and y [m] (> 0), centred
  /// on the frame's origin: the centre of pressure must stay inside.
  double half_length_x = 0.1, half_length_y = 0.05;
  pinocchio::FrameIndex frame_id = 0;  ///< set by SystemModel::addWorldContact
};

}  // namespace bimanual
