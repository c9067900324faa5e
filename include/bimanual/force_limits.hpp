#pragma once
/// Limits on the torques and the contact forces of a step, and how the controller meets them.
///
/// Limits (each optional):
///   - joint torques tau_min <= tau <= tau_max (e.g. the URDF's `effort`);
///   - per grasp, a contact model: Rigid (a weld: any wrench) or Surface, a flat rectangular pad
///     with friction (contact_limits.hpp: friction pyramid, centre of pressure, torsion, and the
///     normal force between f_min and f_max, the grip force bound). The pad of grasp a presses
///     along e (internal_forces.hpp: from grasp point a towards b), the pad of grasp b along -e;
///     the pads' x and y axes are e1 and e2 (grasp b: e1 and -e2, a right-handed frame), fixed in
///     the object.
/// Joint position and velocity limits act on the acceleration, not on the forces: they are not
/// handled here.
///
/// The solution, in order (Status of the step, status.hpp):
///   1. Ok (analytic): the closed-form optimum (with the squeeze setpoint, if any) meets every
///      limit. Checking costs O(nu + rows), the family is not formed.
///   2. Constrained: the QP over the k internal-force coordinates z only,
///        min 1/2 (z - z*)^T H (z - z*)   s.t. the limits, affine in z (internal_forces.hpp),
///      and z_S = squeeze_des when set. If that has no solution the setpoint is dropped (reported
///      as a binding "squeeze_des") and the QP is solved without it. eiquadprog's dual active-set
///      method (small_qp.hpp): a few microseconds at k = 6, no heap allocation in a repeated solve,
///      infeasibility reported; it starts from the unconstrained minimum (no warm start).
///   3. Relaxed: no internal force meets the limits at a_des. a_des changes by N y within the
///      null space of J_g (the grasp constraints are kept), N = [N_o, N_p] from the QR of
///      K^T = [J_g; J_ob]^T: N_p spans null(K) (the posture task), N_o the object's acceleration.
///      First only the posture part, min 1/2 |y_p|^2 + (eps/2) cost(z); then both,
///      min 1/2 (w_o |y_o|^2 + |y_p|^2) + (eps/2) cost(z), w_o = 1e3, eps = 1e-6 (the cost scaled
///      to a unit Hessian): least squares in the acceleration, approximately lexicographic.
///   4. Infeasible: not even that meets the limits; tau, lambda and a_des are NaN.
/// A limit is never violated silently: after every QP the returned tau and lambda are checked
/// against every row to `feasibility_tolerance` (relative to max(1, |bound|)).

#include "bimanual/contact_limits.hpp"
#include "bimanual/status.hpp"

#include <Eigen/Core>

#include <vector>

namespace bimanual {

/// How a grasp holds the object.
enum class ContactModel {
  Rigid,    ///< a weld: any wrench (the paper's rigid grasp)
  Surface,  ///< a flat pad with friction (contact_limits.hpp)
};

struct GraspContact {
  ContactModel model = ContactModel::Rigid;
  SurfaceContact surface;  ///< used when model == Surface
  /// Distance from the grasp point to the centre of the pad's contact face along the pad's
  /// normal [m]: the contact wrench cone applies to the wrench about that centre, the moment
  /// about the grasp point shifted by offset n x f.
  double offset = 0.0;
};

struct LimitSettings {
  Eigen::VectorXd tau_min;  ///< (nu) lower torque bounds; empty = none; -inf allowed
  Eigen::VectorXd tau_max;  ///< (nu) upper torque bounds; empty = none; +inf allowed
  GraspContact contact_a, contact_b;
  /// Relax a_des when no internal force meets the limits (Status Relaxed); false: Infeasible.
  bool relax = true;
  /// A row counts as met when it is violated by at most this times max(1, |bound|).
  double feasibility_tolerance = 1e-9;

  bool hasTorqueLimits() const { return tau_min.size() > 0 || tau_max.size() > 0; }
  bool any() const {
    return hasTorqueLimits() || contact_a.model == ContactModel::Surface ||
           contact_b.model == ContactModel::Surface;
  }
};

/// One limit that binds at the step's solution (its row within feasibility_tolerance of its
/// bound), or the setpoint the QP dropped.
struct BindingLimit {
  const char* limit = "";  ///< "tau_min", "tau_max", "grasp_a", "grasp_b", "squeeze_des"
  const char* row = "";    ///< the contact row's name (contact_limits.hpp), else ""
  int index = -1;          ///< the joint (torque), the contact row, or the coordinate
  double slack = 0;        ///< bound minus value (>= -tolerance)
};

/// What the limits did in the last step. Fixed capacity (reserved at construction): filling it
/// allocates nothing.
struct LimitReport {
  Status status = Status::Ok;   ///< Ok (analytic), Constrained, Relaxed or Infeasible
  std::vector<BindingLimit> binding;
  int qp_solves = 0;            ///< QPs solved this step
  int qp_iterations = 0;        ///< their solver iterations (eiquadprog)
  double max_violation = 0;     ///< of the analytic optimum (> 0: why the QP ran) [N, N m]
  const char* worst = "";       ///< the limit of that largest violation
  int worst_index = -1;
  double max_ratio = 0;         ///< max |tau_i| / bound_i over the torque limits, at the solution
  double relax_posture = 0;     ///< |N_p y_p|: the posture part of the change of a_des
  double relax_object = 0;      ///< |N_o y_o|: the object part of the change of a_des
  bool setpoint_dropped = false;
};

/// "analytic", "constrained", "relaxed", "infeasible" (the status words of the limits' reports
/// and of bimanual simulate's summary); "" for the statuses of a failed step.
const char* limitStatusName(Status status);

/// Checks `s` for a system with nu actuators and task space `space`: sizes, tau_min <= tau_max,
/// no NaN, the contacts' fields (SurfaceContact::validate naming contact_a / contact_b),
/// feasibility_tolerance in (0, 1e-3]. Throws InvalidArgument naming the field.
void validateLimitSettings(const LimitSettings& s, int nu, TaskSpace space);

}  // namespace bimanual
