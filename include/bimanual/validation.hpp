#pragma once
/// Physical validity and consistency of the models, checked once at construction (never in the
/// step). Every check throws InvalidArgument (ModelFileError for a robot description) whose
/// message names the argument, link or joint and the received value.

#include <pinocchio/multibody/fwd.hpp>

#include <Eigen/Core>

#include <string>
#include <vector>

namespace bimanual {

/// The object's rotational inertia about its CoM: finite, symmetric, positive definite and
/// physical, its principal moments I1 <= I2 <= I3 satisfying the triangle inequality I3 <= I1 + I2
/// (to a relative 1e-9): a rigid body's mass cannot be distributed otherwise.
void validateObjectInertia(const Eigen::Matrix3d& inertia, const char* name);

/// A pinocchio::Model fit for the library, before any algorithm runs on it: the sizes of its
/// arrays agree (njoints names, parents, placements and inertias; nq and nv the sums of the
/// joints' nq and nv; the joints' index ranges inside them), parents precede their children,
/// frames' parents are joints of the model, placements are finite rigid transforms, and every
/// link's inertia is physical: mass finite and >= 0 (massless links exist, e.g. TALOS),
/// finite lever, rotational inertia symmetric positive semidefinite. Throws ModelFileError naming
/// the link (its body frame) and joint. `source` says where the model came from, e.g. "robot".
void validateRobotModel(const pinocchio::Model& model, const std::string& source);

/// The <inertial> elements of a URDF's text: each link's <mass value> and <inertia> attributes
/// are numbers (urdfdom reads a mass "nan", "inf" or "heavy" as no inertial at all, i.e. 0 kg),
/// finite, the mass >= 0 and the inertia positive semidefinite. Throws ModelFileError naming the
/// link and the received text. A text that is not XML is left to the URDF parser.
void validateUrdfInertials(const std::string& xml, const std::string& source);

/// Joint names to lock: names of joints of `model` (not "universe"), each once.
void validateLockedJoints(const pinocchio::Model& model, const std::vector<std::string>& names);

/// The joint-space inertia M(q) (with the rotor armature) is symmetric positive definite at `q`:
/// otherwise a joint moves no mass and eq. (1) has no solution. Throws InvalidArgument naming the
/// degree of freedom with the smallest diagonal entry. One CRBA evaluation.
void validateMassMatrixAt(const pinocchio::Model& model, const Eigen::VectorXd& q,
                          const char* where);

}  // namespace bimanual
