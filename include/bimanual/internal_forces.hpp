#pragma once
/// Internal-force (squeeze) coordinates of a two-hand grasp and the affine family of torques and
/// contact forces that realise one constraint-consistent acceleration.
///
/// The internal forces of two grasps are the contact forces the object does not feel: the null
/// space of G_o^T (eq. 2), of dimension k. Eq. (16) splits lambda with the unweighted
/// pseudo-inverse of G_o^T, which adds forces [N] and moments [N m] in one norm, so its squeeze
/// part depends on the units and on where the CoM lies. The coordinates here follow the virtual
/// linkage of Williams and Khatib (1993): a virtual link joins the two grasp points, and its
/// internal loads are the axial force along it and the moments at its ends. With e the unit
/// vector from grasp point a to grasp point b, e1 and e2 two unit vectors perpendicular to it and
/// fixed in the object (e1 the object axis least aligned with e, made perpendicular; e2 = e x e1),
/// and w_i = -lambda_i = (f_i, m_i) the wrench hand i applies on the object at its grasp point:
///
///   spatial (k = 6): z = (squeeze, twist, bend_a1, bend_a2, bend_b1, bend_b2)
///     squeeze = (f_a - f_b).e / 2 [N]   (> 0: the hands press the object, compression)
///     twist   = (m_a - m_b).e / 2 [N m] (equal and opposite moments about the line)
///     bend_i1 = m_i.e1, bend_i2 = m_i.e2 [N m] (the moments at each grasp across the line)
///   planar (k = 3): z = (squeeze, moment_a, moment_b) [N, N m, N m], moment_i = m_i (about z).
///
/// Every coordinate is read off the wrenches at the grasp points alone: it does not depend on
/// the CoM, on the object's inertia or on the units of the others. The map lambda -> (object
/// wrench -G_o^T lambda, z) is invertible when the grasp points are distinct, so the coordinates
/// split every lambda into a motion part (z = 0: the weight and inertia carried by equal axial
/// shares and by shear forces, with no squeeze, no twist and no moment at the grasps) and
/// internal parts with a physical meaning.
///
/// On the family of torques realising one acceleration a (structured_route.hpp: S^T tau =
/// b - J_g^T lambda_a), tau and lambda are affine in z:
///   lambda = lambda_0 + V z,   tau = tau_0 + T z,
/// V = E (Z E)^-1 with E = [I; -G_ab^T] (the internal directions, G_o^T E = 0) and T =
/// -S^-T J_g^T V_a, V_a the first k rows of V. The costs (13) and (14) are quadratics in z with
/// Hessian H = T^T W_tau T or V^T W_lambda V; the step's optimum z* is where their gradient
/// vanishes, so each reads 1/2 (z - z*)^T H (z - z*) + const on the family. A squeeze setpoint
/// fixes the leading coordinates of z and minimises the cost over the others in closed form.

#include "bimanual/object_model.hpp"
#include "bimanual/task_space.hpp"

#include <Eigen/Core>

namespace bimanual {

/// The virtual-linkage axes of the grasp pair, in the object frame (constant for a rigid grasp).
struct InternalForceFrame {
  Eigen::Vector3d e = Eigen::Vector3d::UnitY();   ///< from grasp point a to grasp point b
  Eigen::Vector3d e1 = Eigen::Vector3d::UnitX();  ///< across the line, fixed in the object
  Eigen::Vector3d e2 = -Eigen::Vector3d::UnitZ(); ///< e x e1 (planar: unused)
  double length = 1.0;                            ///< distance between the grasp points [m]
};

/// The axes from the object's grasp placements. Throws InvalidArgument naming object.grasp_a /
/// object.grasp_b when the grasp points (planar: their x, y) are closer than 1e-9 m, where the
/// squeeze has no direction.
InternalForceFrame internalForceFrame(TaskSpace space, const ObjectModel& object);

/// Name and unit of internal-force coordinate i ("squeeze", "N"; "twist", "N m"; ...).
const char* internalForceName(TaskSpace space, int i);
const char* internalForceUnit(TaskSpace space, int i);

/// Z (k x 2k): z = Z lambda for lambda in the task space (world axes), with the object's
/// orientation R_o (world). Allocates nothing.
void internalForceMap(TaskSpace space, const InternalForceFrame& frame, const Eigen::Matrix3d& R_o,
                      Eigen::Ref<Eigen::MatrixXd> Z);

/// The affine family of one step: lambda = lambda_0 + V z, tau = tau_0 + T z over the internal
/// forces z, all at the step's state and acceleration.
struct ForceFamily {
  ForceFamily(int k, int nu);
  Eigen::MatrixXd Z;         ///< (k, 2k) z = Z lambda
  Eigen::MatrixXd V;         ///< (2k, k) G_o^T V = 0, Z V = I
  Eigen::MatrixXd T;         ///< (nu, k) d tau / d z
  Eigen::VectorXd lambda_0;  ///< (2k) lambda at z = 0
  Eigen::VectorXd tau_0;     ///< (nu) tau at z = 0
  Eigen::MatrixXd H;         ///< (k, k) Hessian of the step's cost in z (SPD)
  Eigen::VectorXd z_opt;     ///< (k) the cost's optimum on the family, z* (no setpoint, no limit)
  Eigen::VectorXd z;         ///< (k) the internal forces of the step's solution
  // scratch
  Eigen::MatrixXd ZE;        ///< (k, k) Z E, then its LU
  Eigen::MatrixXd WT;        ///< (nu, k) W_tau T or (2k, k) W_lambda V
  Eigen::MatrixXd Hff;       ///< (k, k) the free block of H, then its Cholesky factor
  Eigen::VectorXd kv, kv2;   ///< (k)
};

/// V = E (Z E)^-1 from Z and G_ab, by an LU with partial pivoting of the k x k matrix Z E;
/// returns false when it is singular to the relative `rank_tolerance` (coincident grasp
/// points). Allocates nothing.
bool internalForceBasis(const Eigen::Ref<const Eigen::MatrixXd>& G_ab, double rank_tolerance,
                        ForceFamily& family);

/// The closed-form optimum with the leading m = z_des.size() coordinates fixed:
///   z_S = z_des,  z_F = z*_F - H_FF^-1 H_FS (z_des - z*_S),
/// written into family.z (from family.z_opt and family.H). Returns false if H_FF is not
/// positive definite. Allocates nothing.
bool internalForceSetpoint(const Eigen::Ref<const Eigen::VectorXd>& z_des, ForceFamily& family);

}  // namespace bimanual
