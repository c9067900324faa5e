#pragma once
/// The assembly of [Shahbazi] sections II-III: at each control step, from (q, v) and an object
/// reference, the terms of section II, the desired acceleration (21), the torque (10) under the
/// chosen cost (13) or (14)-(15), the contact forces (12) and (2), and their split (16).
/// After construction a step allocates no heap memory.
///
/// Error model (status.hpp): tryStep returns a Status and records a StepReport (lastReport()),
/// never throws and allocates nothing, also when it fails. On failure tau, lambda (and its
/// parts) and a_des are NaN: an unset value cannot pass for a torque. step(...) is the throwing
/// convenience layer: tryStep, then throwIfFailed(lastReport()) (InvalidArgument for
/// InvalidInput, SingularConfiguration for Singular and NonFinite). A step checks, in order:
/// the inputs (sizes, finite, |x| <= kInputBound, a rotation matrix), the rank of J_g (eq. 11)
/// and of K = [J_g; J_ob] (eq. 21), both by the diagonal of a QR's R against rank_tolerance
/// (qrDiagonalRank), the factorisations of the torque (eqs. 10, 14-15), then the results: the
/// closure J_g a_des + Jdot_g v = 0 to closure_tolerance (relative to the scale of its terms,
/// O(nk)) and finite tau, lambda.
///
/// Two routes compute the same tau, lambda (and its split) and a_des (ControllerSettings::route):
/// the structured route of structured_route.hpp (the default; O(nv^2 + nv k^2) after the
/// Pinocchio terms, no nv x nv matrix beyond M) whenever S is square and invertible, and the
/// paper's route (eqs. (10)-(12), (15) with the projector P) otherwise or on request. An
/// underactuated S always takes the paper's route; Route::Structured then falls back to it
/// without error, and activeRoute() says which route runs. On the structured route the step does
/// not form the paper's inspection terms (M_hat, h_hat, the projector, the contact-force cost's
/// W_c and weight of eq. (15)): workspace(), weight() and tau0() form them on request, outside
/// the step (once per step; they allocate nothing either, but cost the paper's O(nv^3)).
/// Both routes test the same ranks in the same order (J_g, then K) by the same QR diagonal; the
/// paper's route adds the test of P S^T (ActuationRank) and, for the contact-force cost, the
/// conditioning of J (HandJacobianConditioning), which the structured route does not need.
///
/// With a squeeze setpoint or limits (ControllerSettings::squeeze_des, ::limits; S square and
/// invertible), the step then moves along the family of torques that realise a_des, parametrised
/// by the internal forces z (internal_forces.hpp): the setpoint in closed form, the limits by
/// the stages of force_limits.hpp. The status of a step that succeeds is then Ok (analytic),
/// Constrained or Relaxed; Infeasible when no torque meets the limits.

#include "bimanual/combined_dynamics.hpp"
#include "bimanual/contact_force.hpp"
#include "bimanual/costs.hpp"
#include "bimanual/force_decomposition.hpp"
#include "bimanual/force_limits.hpp"
#include "bimanual/grasp_jacobian.hpp"
#include "bimanual/grasp_map.hpp"
#include "bimanual/internal_forces.hpp"
#include "bimanual/inverse_dynamics.hpp"
#include "bimanual/object_task.hpp"
#include "bimanual/projector.hpp"
#include "bimanual/robot_terms.hpp"
#include "bimanual/status.hpp"
#include "bimanual/structured_route.hpp"
#include "bimanual/system_model.hpp"

#include <Eigen/Core>

#include <memory>

namespace bimanual {

struct ControllerSettings {
  CostKind cost = CostKind::Torque;
  Eigen::MatrixXd W_tau;     ///< (nu, nu) torque weight, eq. (13); empty = identity
  Eigen::VectorXd b_tau;     ///< (nu) linear torque cost, eq. (13); empty = zero
  Eigen::MatrixXd W_lambda;  ///< (2k, 2k) contact-force weight, eq. (14); empty = identity
  ObjectTaskGains gains;     ///< eq. (21); empty Kp, Kd = 100 I and 20 I
  double rank_tolerance = 1e-9;  ///< relative threshold of the rank checks (qrDiagonalRank)
  /// Relative bound of the closure check after a step: |J_g a_des + Jdot_g v|_inf must not
  /// exceed closure_tolerance * (|J_g|_inf (|a_des|_inf + 1) + |Jdot_g v|_inf); in (0, 1).
  double closure_tolerance = 1e-6;
  /// Route::Structured (default): the k-dimensional route when S is square and invertible, else
  /// the paper's route; Route::Paper: always the paper's route (the reference).
  Route route = Route::Structured;
  /// Internal-force setpoint (internal_forces.hpp): the leading coordinates of z that the step
  /// holds, e.g. (20) for a squeeze of 20 N, or (20, 0) for 20 N without twist; the cost is
  /// minimised over the others in closed form. Empty (default): none. At most k entries
  /// [N, then N m]; needs S square and invertible.
  Eigen::VectorXd squeeze_des;
  /// Torque limits and contact models (force_limits.hpp); none by default. Need S square and
  /// invertible.
  LimitSettings limits;
};

/// Every buffer of one control step, named after the paper's symbols.
struct Workspace {
  explicit Workspace(const SystemModel& system);
  RobotTerms robot;            ///< M, h, J_a, J_b, Jdot_i v: eq. (1)
  GraspMap grasp;              ///< z_o, v_o, G_oa, G_ob, Gdot_ob, G_o: eqs. (2)-(5)
  GraspJacobian grasp_jacobian;  ///< J_g, Jdot_g v, J_ob: eqs. (5)-(7)
  CombinedDynamics dynamics;   ///< M_o, h_o, M_hat, h_hat: eq. (8)
  Projector projector;         ///< Q_hat, R_hat, P_QR: eq. (11)
  ObjectTask task;             ///< a_des: eq. (21)
  HandJacobianQR hand_qr;      ///< J^T = Q [R; 0], C: eq. (14)
  ContactForceCost contact_cost;  ///< W_c, W_tau, b_tau: eq. (15)
  InverseDynamics inverse_dynamics;  ///< tau: eq. (10)
  ContactForce contact;        ///< lambda_a, lambda_b: eqs. (12), (2)
  ForceDecomposition split;    ///< lambda_m, lambda_s: eq. (16)
  Eigen::VectorXd tau0;        ///< (nu) tau0 of eq. (10) under the torque cost: -b_tau
  StructuredRoute structured;  ///< QR of K^T and the k-sized solves of the structured route
};

class Controller {
 public:
  /// Copies `system`. Throws InvalidArgument for weights that are not symmetric positive
  /// definite or of the wrong size.
  explicit Controller(const SystemModel& system, const ControllerSettings& settings = {});
  ~Controller();

  const SystemModel& system() const { return *system_; }
  /// Replaces the object of the controller's own copy of the system (mass, inertia, grasp
  /// placements), e.g. with an identified model (object_identification.hpp), and recomputes what
  /// depends on it (the internal-force axes); the next step uses the new object (its terms are
  /// recomputed: call step, or computeTerms before computeTorque). Throws InvalidArgument naming
  /// the field (ObjectModel::validate), or for grasp points that coincide when a squeeze setpoint
  /// or limits need the internal-force axes; the controller is unchanged then. Allocates nothing
  /// when it succeeds: it can run in the control loop between two steps.
  void setObject(const ObjectModel& object);
  const ControllerSettings& settings() const { return settings_; }
  /// The route the steps take: settings().route, or Route::Paper when S is not square and
  /// invertible (decided once, at construction).
  Route activeRoute() const { return active_route_; }
  /// The step's buffers. On the structured route, the paper's inspection terms (M_hat, h_hat,
  /// the projector Q_hat, R_hat, P, task.K, and for the contact-force cost hand_qr and
  /// contact_cost) are formed here on the first call after a step (see formInspectionTerms).
  const Workspace& workspace() const;
  /// Forms the paper's inspection terms at the last step's state and a_des when the structured
  /// route ran (nothing on the paper's route, which forms them in the step). Not needed for the
  /// control itself; workspace(), weight() and tau0() call it. Allocates nothing.
  void formInspectionTerms() const;

  /// Section II at (q, v): M, h, J_a, J_b, Jdot v, G_oa, G_ob, Gdot_ob, G_o, J_g, M_hat, h_hat,
  /// z_o, v_o, and the projector of eq. (11). Checks sizes, finiteness and |x| <= kInputBound.
  /// Same as computeRobotTerms(q, v) followed by the rest of section II.
  void computeTerms(const Eigen::Ref<const Eigen::VectorXd>& q,
                    const Eigen::Ref<const Eigen::VectorXd>& v);
  /// The Pinocchio part of section II at (q, v) alone: the arms' M, h, J_a, J_b, J, Jdot_i v of
  /// eq. (1) (workspace().robot). Checks sizes, finiteness and |x| <= kInputBound. The split
  /// point of a step:
  /// step(q, v, r) is computeRobotTerms(q, v) then stepFromRobotTerms(r).
  void computeRobotTerms(const Eigen::Ref<const Eigen::VectorXd>& q,
                         const Eigen::Ref<const Eigen::VectorXd>& v);
  /// Everything of a step after the Pinocchio terms of the last computeRobotTerms: grasp map
  /// (2)-(5), grasp Jacobian (7), combined dynamics (8), projector (11), a_des of eq. (21), the
  /// torque (10) and the forces (12), (2), (16), with the checks of tryStep after the inputs
  /// (reference, ranks, closure, finite results). Returns tau. Throws CallOrderError before a
  /// computeRobotTerms (or computeTerms), else as step(). Allocates nothing on success.
  const Eigen::VectorXd& stepFromRobotTerms(const ObjectReference& reference);
  /// Eq. (21) at the state of the last computeTerms.
  const Eigen::VectorXd& computeDesiredAcceleration(const ObjectReference& reference);
  /// Eqs. (10), (12), (2), (16) [and (14)-(15) for the contact-force cost] for the caller's
  /// a_des, which must satisfy the closure J_g a_des + Jdot_g v = 0 (the check of a step;
  /// SingularConfiguration naming a_des otherwise).
  const Eigen::VectorXd& computeTorque(const Eigen::Ref<const Eigen::VectorXd>& a_des);
  /// One control step: computeTerms, computeDesiredAcceleration, computeTorque (as
  /// computeRobotTerms, stepFromRobotTerms). Returns tau.
  /// Throws the exception of the failing check (see tryStep and throwIfFailed).
  const Eigen::VectorXd& step(const Eigen::Ref<const Eigen::VectorXd>& q,
                              const Eigen::Ref<const Eigen::VectorXd>& v,
                              const ObjectReference& reference);
  /// One control step without exceptions: the checks listed at the top of this file, then the
  /// computation of step(). Returns lastReport().status; on failure tau, lambda and a_des are
  /// NaN. Allocates nothing, also on failure.
  Status tryStep(const Eigen::Ref<const Eigen::VectorXd>& q,
                 const Eigen::Ref<const Eigen::VectorXd>& v, const ObjectReference& reference);
  /// What the last step (tryStep, step, or one of its stages) found; status Ok after success.
  const StepReport& lastReport() const { return report_; }
  /// |J_g a_des + Jdot_g v|_inf at the last closure check (after a step).
  double closureResidual() const { return closure_residual_; }

  /// Results of the last computeTorque / step.
  const Eigen::VectorXd& tau() const { return ws_.inverse_dynamics.tau; }
  const Eigen::VectorXd& aDes() const { return a_des_; }
  const Eigen::VectorXd& lambda() const { return ws_.contact.lambda; }
  const Eigen::VectorXd& lambdaA() const { return ws_.contact.lambda_a; }
  const Eigen::VectorXd& lambdaB() const { return ws_.contact.lambda_b; }
  const Eigen::VectorXd& lambdaMotion() const { return ws_.split.lambda_m; }
  const Eigen::VectorXd& lambdaSqueeze() const { return ws_.split.lambda_s; }
  /// The weight W and tau0 that eq. (10) used in the last computeTorque (for the contact-force
  /// cost on the structured route: those the paper's route would use, eq. (15), formed on request).
  const Eigen::MatrixXd& weight() const;
  const Eigen::VectorXd& tau0() const;

  /// The internal-force axes of the grasp pair (object frame), from the object's grasp
  /// placements. Throws InvalidArgument when the grasp points coincide.
  const InternalForceFrame& internalForceFrame() const;
  /// The internal forces z = Z lambda of the last step (internal_forces.hpp; squeeze, twist and
  /// grasp moments in N and N m). Formed on request when the step did not need them (no
  /// setpoint, no limit). Throws CallOrderError before a successful step.
  const Eigen::VectorXd& internalForces() const;
  /// The affine family of the last step: lambda = lambda_0 + V z, tau = tau_0 + T z, the cost's
  /// Hessian H in z and its optimum z* (internal_forces.hpp). Formed on request like
  /// internalForces(). Throws CallOrderError before a successful step (or after new terms),
  /// InvalidArgument when S is not square and invertible (no such family). After a Relaxed step
  /// it is the family at the relaxed a_des, and its z_opt is the step's z (not an optimum).
  const ForceFamily& forceFamily() const;

  /// What the limits did in the last step (force_limits.hpp): status (Ok = analytic,
  /// Constrained, Relaxed, Infeasible), the binding limits, QP solves. Empty without limits.
  const LimitReport& limitReport() const;

  /// Checks an object reference (sizes, finite values, |x| <= kInputBound, rotation matrix).
  void checkReference(const ObjectReference& reference) const;
  /// The same without exceptions: false and the detail in `report`. Allocates nothing.
  bool tryCheckReference(const ObjectReference& reference, StepReport& report) const;
  /// The validation of a step alone, as tryStep runs it: the inputs (sizes, finite, |x| <=
  /// kInputBound, a rotation matrix) and, after a step, the closure of its a_des (O(nk)). What
  /// the checks cost beside the step (bimanual bench times them). Allocate nothing.
  bool tryCheckInputs(const Eigen::Ref<const Eigen::VectorXd>& q,
                      const Eigen::Ref<const Eigen::VectorXd>& v, const ObjectReference& reference,
                      StepReport& report) const;
  bool tryCheckClosure(StepReport& report);

 private:
  friend class ModelFreeController;  // chains the same stages with its own torque

  // The stages of a step, without exceptions: each returns false and fills `report`.
  bool checkState(const Eigen::Ref<const Eigen::VectorXd>& q,
                  const Eigen::Ref<const Eigen::VectorXd>& v, StepReport& report) const;
  void robotTerms(const Eigen::Ref<const Eigen::VectorXd>& q,
                  const Eigen::Ref<const Eigen::VectorXd>& v);  // inputs checked
  /// Section II after the Pinocchio terms: grasp map, grasp Jacobian, combined dynamics, projector.
  bool termsFromRobotTerms(StepReport& report);
  bool desiredAcceleration(const ObjectReference& reference, StepReport& report);
  bool torque(StepReport& report);  // eqs. (10), (12), (2), (16) for a_des_
  bool paperTorque(StepReport& report);       // eqs. (10), (12), (2) by the projector
  bool structuredTorque(StepReport& report);  // the same on the family S^T tau = b - J_g^T lambda
  bool structured() const { return active_route_ == Route::Structured; }
  /// Closure of ws_.task.a_des: |J_g a + Jdot_g v| small relative to its terms.
  bool checkClosure(const Eigen::Ref<const Eigen::VectorXd>& a, StepReport& report);
  Status stepFromRobotTermsNoThrow(const ObjectReference& reference, bool reference_checked);
  Status fail(StepReport& report);  // poisons the outputs with NaN, returns report.status
  /// The affine family at the last step's solution (ws_ results): Z, V, T, H, z* and z = z*;
  /// false with the detail in `report` when Z E is singular. Allocates nothing.
  bool formFamily(StepReport& report) const;
  /// The internal-force stage of a step: the family, the setpoint, then tau and lambda of the
  /// chosen z. Allocates nothing.
  bool internalForceStage(StepReport& report);
  /// The limits stage of a step (force_limits.hpp): check, then the QP over z, then the
  /// relaxation of a_des. Sets report.status to Constrained / Relaxed, or fails (Infeasible).
  bool limitStage(StepReport& report);
  struct LimitWorkspace;
  struct LimitWorkspaceDelete {
    void operator()(LimitWorkspace* p) const;  // where LimitWorkspace is complete
  };
  void makeLimits();
  bool limitsQp(StepReport& report, bool with_setpoint);
  bool limitsRelax(StepReport& report);
  /// Largest relative violation of the limits at (tau, lambda); with `record`, the binding rows
  /// into the limit report.
  /// With `name_worst`, the limit of the largest violation goes into the report (the analytic
  /// optimum's check).
  double limitViolation(const Eigen::VectorXd& tau, const Eigen::VectorXd& lambda, bool record,
                        bool name_worst);
  void computeTermsFromRobotTerms();

  std::shared_ptr<SystemModel> system_;  ///< the controller's own copy (setObject changes it)
  ControllerSettings settings_;
  StructuredSetup structured_setup_;  ///< constant part of the structured route
  Route active_route_ = Route::Paper;
  /// mutable: workspace() and weight() form the inspection terms on request (not thread-safe,
  /// as the step itself).
  mutable Workspace ws_;
  mutable bool inspection_ready_ = false;  ///< the inspection terms hold the last step's values
  bool grasp_ready_ = false;               ///< grasp map and J_g at (q_, v_)
  Eigen::VectorXd q_, v_;  ///< state of the last computeRobotTerms / computeTerms
  Eigen::VectorXd a_des_;
  bool robot_terms_ready_ = false;  ///< ws_.robot holds the terms at (q_, v_)
  bool terms_ready_ = false;        ///< all of section II at (q_, v_)
  StepReport report_;               ///< of the last step or stage
  Eigen::VectorXd closure_;         ///< (k) J_g a_des + Jdot_g v
  double closure_residual_ = 0;
  /// The internal-force coordinates: the axes (when the grasp points are distinct), S^-T for
  /// the family (empty when S = I), and whether a step needs them (a setpoint is set).
  InternalForceFrame if_frame_;
  bool if_frame_ok_ = false;
  bool family_capable_ = false;  ///< S square and invertible
  Eigen::MatrixXd S_inv_T_;
  bool uses_family_ = false;
  mutable ForceFamily family_;
  mutable bool family_ready_ = false;  ///< family_ holds the last step's family
  bool step_ok_ = false;               ///< the last step succeeded
  std::unique_ptr<LimitWorkspace, LimitWorkspaceDelete> lim_;  ///< buffers and solvers of the limits (when set)
};

}  // namespace bimanual
