#pragma once
/// The error model of the real-time step. Exceptions allocate, so Controller::tryStep and
/// ModelFreeController::tryStep never throw: they return a Status and record a StepReport, a
/// fixed-size record of static strings and numbers that can be read after the step without
/// allocating. The throwing step(...) is a convenience layer over tryStep: throwReport turns a bad
/// report into the library's exception (errors.hpp) with a message built from the report.

#include <Eigen/Core>

#include <string>

namespace bimanual {

/// Outcome of a step. Ok, Constrained and Relaxed give valid tau, lambda and a_des; the others
/// leave them NaN.
enum class Status {
  Ok,            ///< tau, lambda and a_des are valid; no limit bound (or none is set): analytic
  Singular,      ///< a rank test failed, or a_des violates the closure constraint: no valid tau
  InvalidInput,  ///< an argument of the wrong size, non-finite, overflowing, or not a rotation
  NonFinite,     ///< the computation gave non-finite tau or lambda from valid inputs
  /// The analytic optimum broke a limit (torque, friction cone, grip force): tau and lambda are
  /// the optimum of the k-variable QP over the internal forces within all limits.
  Constrained,
  /// No internal force satisfies the limits at a_des: a_des was changed in least squares (first
  /// its posture part in the null space of K, then the object's acceleration), the grasp
  /// constraints kept, and tau, lambda and a_des satisfy every limit.
  Relaxed,
  /// Not even a relaxed a_des satisfies the limits: no valid tau (the report names the limit).
  Infeasible,
};

/// True for the statuses with a valid tau, lambda and a_des: Ok, Constrained, Relaxed.
inline bool succeeded(Status s) {
  return s == Status::Ok || s == Status::Constrained || s == Status::Relaxed;
}

/// Which test failed; selects the message of describe().
enum class Check {
  None,              ///< nothing failed
  Size,              ///< `what` has `received` entries, `expected` wanted (`expected_words`)
  NonFiniteValue,    ///< `what`[index] (or (index, col)) = `value` is NaN or infinite
  Overflow,          ///< |`what`[index]| = |`value`| > `bound` (kInputBound)
  NotRotation,       ///< `what`: max |R^T R - I| = `value` > `bound`
  NotRightHanded,    ///< `what`: det R = `value` < 0
  GraspJacobianRank, ///< J_g (k x nv): rank `received` < `expected` = k, eq. (11)
  TaskRank,          ///< K = [J_g; J_ob] (2k x nv): rank `received` < `expected` = 2k, eq. (21)
  HandJacobianRank,  ///< J = [J_a; J_b] (2k x nv): rank `received` < `expected` = 2k, eq. (14)
  /// The contact-force cost, eq. (15), on the paper's route: W_c = C^T W_lambda C squares the
  /// condition number of J, so J's QR pivots are held to `bound` = rank_tolerance^(1/2); `value`
  /// = smallest |diag(R)|. The structured route forms no W_c and has no such test.
  HandJacobianConditioning,
  /// P S^T (eq. 10, the paper's route): rank `received` < `expected` = nv - k; `value` = smallest
  /// |diag(R)| of the QR of W^-1/2 (P S^T)^T, `bound` = the relative rank_tolerance.
  ActuationRank,
  /// The contact-force cost is not strictly convex: the weight of eq. (15) (paper's route) or the
  /// least-squares matrix W_lambda^(1/2) [I; -G_ab^T] (structured route) has rank below full.
  NotConvex,
  /// |J_g a_des + Jdot_g v|_inf = `value` > `bound`, eq. (6) differentiated: status Singular
  /// for the step's own a_des, InvalidInput for a caller's (Controller::computeTorque)
  Closure,
  NonFiniteResult,   ///< `what` (tau or lambda) has a non-finite entry `index`
  /// The internal-force coordinates (internal_forces.hpp) are undefined: Z E singular
  /// (`value` = its pivot, `bound` the relative rank_tolerance), or the cost's Hessian over the
  /// coordinates a squeeze setpoint leaves free is not positive definite.
  InternalForces,
  /// Status Infeasible: limit `what` (row `index`) cannot be met; `value` = the smallest
  /// violation the solver reached, `bound` its tolerance.
  Limits,
  /// The stacked contact constraints J_c (n_c x nv) of a whole-body step have rank `received` <
  /// `expected` = n_c: grasps and world contacts constrain dependent directions, or an arm or a
  /// leg is singular.
  ConstraintRank,
};

/// Detail of the last step's failure (all fields valid until the next step). Fixed size, no heap:
/// strings are static literals.
struct StepReport {
  Status status = Status::Ok;
  Check check = Check::None;
  /// The argument or matrix at fault, e.g. "q", "reference.velocity", "K = [J_g; J_ob] (eq. 21)".
  const char* what = "";
  /// For Check::Size, the expected size in words, e.g. "model.nq"; otherwise "".
  const char* expected_words = "";
  int index = -1;     ///< entry of `what` (row for a matrix); -1 when not an entry
  int col = -1;       ///< column of a matrix entry; -1 for a vector
  int expected = -1;  ///< Size: the expected size; rank checks: the full rank
  int received = -1;  ///< Size: the received size; rank checks: the measured rank
  double value = 0;   ///< the offending number (entry, residual, smallest |diag(R)| or pivot)
  double bound = 0;   ///< the bound it broke (input bound, relative rank tolerance, closure bound)
  /// Smallest |diag(R)| over the QRs of J_g^T and K^T at this step (the pivot that the closure
  /// and non-finite checks name); 0 before the factorisations ran.
  double pivot = 0;

  bool ok() const { return succeeded(status); }
};

/// Inputs above this magnitude are rejected by name (Check::Overflow), in the step and in every
/// model and setting: the dynamics multiply up to three of them (a link's mass times the square
/// of its length in an inertia, M v^2 in the Coriolis terms), and (1e100)^3 = 1e300 still is a
/// double (DBL_MAX = 1.8e308). No physical quantity of a robot comes near it in SI units.
inline constexpr double kInputBound = 1e100;

/// "Ok", "Singular", "InvalidInput", "NonFinite", "Constrained", "Relaxed", "Infeasible".
const char* toString(Status status);

/// The message of a failed report, as the throwing layer raises it (allocates).
std::string describe(const StepReport& report);

/// Throws the library's exception for a failed report: InvalidArgument for InvalidInput,
/// SingularConfiguration for Singular, NonFinite and Infeasible. Does nothing for the statuses
/// that succeeded (Ok, Constrained, Relaxed).
void throwIfFailed(const StepReport& report);

}  // namespace bimanual

namespace bimanual::detail {

/// Non-throwing twins of checkVector / checkRotation (errors.hpp): return true when `x` has
/// `expected` entries, all finite and of magnitude <= kInputBound (`R` a 3x3 rotation);
/// otherwise fill `report` (status InvalidInput) and return false. Allocate nothing.
bool tryCheckVector(const Eigen::Ref<const Eigen::VectorXd>& x, Eigen::Index expected,
                    const char* name, const char* what, StepReport& report);
bool tryCheckRotation(const Eigen::Matrix3d& R, const char* name, StepReport& report);

}  // namespace bimanual::detail
