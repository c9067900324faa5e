// Object-model-free control by time-delayed estimation, [Shahbazi] eqs. (17)-(20): a controller
// that knows only a rough object (midway between the hands, diagonal inertia) estimates the
// missing object terms H from the previous step's torque and measured acceleration.
//
// The "plant" here is the true closed chain solved as two bodies (test_helpers' KKT system with
// the true object), at a constant state: after each step, the acceleration that the true system
// would have under the applied tau is fed back as the measurement. The fixed point of eqs.
// (19)-(20) is a tau under which the true system realises a_des; with the torque cost (tau0 = 0)
// it is the full-model controller's tau for that a_des. (Feeding back a_des itself instead makes
// H = 0 by construction: see NominalPlantGivesZeroEstimate.)
#include "test_helpers.hpp"

#include <cstdio>

namespace bimanual::testing {
namespace {

struct ModelFreeRun {
  std::vector<double> error;          ///< |tau_mf - tau_full| per step
  std::vector<double> estimate_norm;  ///< |H| per step
  double tau_scale = 0;               ///< |tau_full|
  Eigen::VectorXd lambda_hat, lambda_full;  ///< last step: prediction (14) and full model
};

// Runs the model-free controller at the constant state (q, v) of the case. Its reference is its
// own (rough) object's pose: a static hold when `hold`, else the offset reference. The full-model
// torque is the full-model controller's tau for the same a_des (the model-free controller's).
ModelFreeRun runConstantState(const Case& c, const Eigen::VectorXd& v, bool hold,
                              double rough_mass, const Eigen::Vector3d& rough_inertia, int delay,
                              int steps) {
  const SystemModel& truth = c.system;
  SystemModel rough = truth;
  rough.setObject(roughObjectMidway(truth, c.q, rough_mass, rough_inertia));
  ModelFreeSettings settings;
  settings.delay_steps = delay;
  ModelFreeController mf(rough, settings);
  const ObjectReference ref = hold ? holdReference(rough, c.q) : offsetReference(rough, c.q);
  Controller full(truth);
  full.computeTerms(c.q, v);

  ModelFreeRun run;
  Eigen::VectorXd a_measured = Eigen::VectorXd::Zero(truth.nv());
  for (int t = 0; t < steps; ++t) {
    const Eigen::VectorXd tau = mf.step(c.q, v, ref, a_measured);
    full.computeTorque(mf.aDes());
    run.error.push_back((tau - full.tau()).norm());
    run.estimate_norm.push_back(mf.estimate().norm());
    EXPECT_EQ(mf.estimateReady(), t >= delay) << "step " << t;
    // The true system's response to tau over this control period.
    a_measured = solveClosedChain(truth, full.workspace(), v, tau).a;
  }
  run.tau_scale = full.tau().norm();
  run.lambda_hat = mf.lambdaPredicted();
  run.lambda_full = full.lambda();
  return run;
}

// Tolerance of the agreement after the stated number of steps: 1e-6 relative to |tau_full|.
constexpr double kRelTol = 1e-6;

void checkConvergence(const Case& c, const Eigen::VectorXd& v, bool hold, double rough_mass,
                      const Eigen::Vector3d& rough_inertia, int delay, int steps) {
  SCOPED_TRACE(c.name + (hold ? ", static hold" : ", moving") + ", delay " +
               std::to_string(delay));
  const ModelFreeRun run = runConstantState(c, v, hold, rough_mass, rough_inertia, delay, steps);
  // Until the first measurement arrives, H = 0 and tau is the nominal torque of eq. (17): it
  // misses the object's terms and differs from the full model.
  EXPECT_EQ(run.estimate_norm.front(), 0.0);
  EXPECT_GT(run.error.front(), 1e-2 * run.tau_scale);
  // Then H is estimated (nonzero) and tau converges to the full-model tau.
  EXPECT_GT(run.estimate_norm.back(), 1e-2 * run.tau_scale);
  EXPECT_LT(run.error.back(), kRelTol * run.tau_scale)
      << "first error " << run.error.front() << ", last " << run.error.back() << ", |tau_full| "
      << run.tau_scale;
  // The force prediction of eq. (14) converges to the full model's lambda.
  expectClose(run.lambda_hat, run.lambda_full, 1e-5 * std::max(1.0, run.lambda_full.norm()),
              "lambda_hat vs full-model lambda");
  int steps_to_tol = -1;
  for (std::size_t t = 0; t < run.error.size() && steps_to_tol < 0; ++t)
    if (run.error[t] < kRelTol * run.tau_scale) steps_to_tol = static_cast<int>(t);
  char buffer[160];
  std::snprintf(buffer, sizeof buffer, "first %.2e, last %.2e, below 1e-6 from step %d",
                run.error.front() / run.tau_scale, run.error.back() / run.tau_scale, steps_to_tol);
  ::testing::Test::RecordProperty(c.name + (hold ? " hold" : " moving") + " delay " +
                                      std::to_string(delay) + " relative tau error",
                                  buffer);
}

TEST(TimeDelayEstimation, ConvergesToFullModelTorquePlanar) {
  // The paper's rough object: M_bar_o = diag(1 kg, 1 kg, 0.1 kg m^2), CoM midway.
  const Eigen::Vector3d inertia = Eigen::Vector3d::Constant(0.1);
  for (const Case& c : planarCases()) {
    const Eigen::VectorXd v = consistentVelocity(c.system, c.q, 2);
    if (c.system.gravity().norm() > 0) {  // a static hold is trivial without gravity
      checkConvergence(c, Eigen::VectorXd::Zero(6), true, 1.0, inertia, 1, 60);
      checkConvergence(c, Eigen::VectorXd::Zero(6), true, 1.0, inertia, 3, 180);
    }
    checkConvergence(c, v, false, 1.0, inertia, 1, 60);
  }
}

TEST(TimeDelayEstimation, ConvergesToFullModelTorqueBaxter) {
  BIMANUAL_REQUIRE_BAXTER();
  const Eigen::Vector3d inertia = Eigen::Vector3d::Constant(0.05);
  for (const Case& c : baxterCases(1)) {
    checkConvergence(c, Eigen::VectorXd::Zero(14), true, 1.0, inertia, 1, 60);
    checkConvergence(c, consistentVelocity(c.system, c.q, 2), false, 1.0, inertia, 2, 120);
  }
}

// The delay: at a constant state with a constant measurement a_m, eq. (19) gives
// H(t) = tau(t - 1) - n with n = tau_nom(a_m) constant, and eq. (20) uses H(t - L + 1), the
// estimate of the measurement L steps back. So tau(t) = tau(0) + floor(t / L) (tau(L) - tau(0)):
// a staircase with steps of L control periods.
TEST(TimeDelayEstimation, EstimateIsDelayedByLSteps) {
  const Case c = planarPaperCase();
  SystemModel rough = c.system;
  rough.setObject(roughObjectMidway(c.system, c.q, 1.0, Eigen::Vector3d::Constant(0.1)));
  const Scenario sc = makeScenario({c.name, rough, c.q}, 5);
  const Eigen::VectorXd a_m = Eigen::VectorXd::LinSpaced(6, -0.5, 0.4);
  for (int delay : {1, 2, 3}) {
    SCOPED_TRACE("delay " + std::to_string(delay));
    ModelFreeSettings settings;
    settings.delay_steps = delay;
    ModelFreeController mf(rough, settings);
    std::vector<Eigen::VectorXd> tau;
    for (int t = 0; t <= 3 * delay; ++t) tau.push_back(mf.step(sc.q, sc.v, sc.reference, a_m));
    const Eigen::VectorXd stair = tau[delay] - tau[0];
    EXPECT_GT(stair.norm(), 1e-3);
    for (int t = 0; t <= 3 * delay; ++t)
      expectClose(tau[t], tau[0] + (t / delay) * stair, 1e-9 * std::max(1.0, tau[t].norm()),
                  "tau(" + std::to_string(t) + ")");
  }
}

// A plant that realises exactly the nominal model's acceleration (a_measured = a_des) gives
// H = 0 by eq. (19): the estimate only sees what the nominal model misses.
TEST(TimeDelayEstimation, NominalPlantGivesZeroEstimate) {
  const Case c = planarPaperCase();
  SystemModel rough = c.system;
  rough.setObject(roughObjectMidway(c.system, c.q, 1.0, Eigen::Vector3d::Constant(0.1)));
  ModelFreeController mf(rough);
  const Scenario sc = makeScenario({c.name, rough, c.q}, 3);
  Eigen::VectorXd a = Eigen::VectorXd::Zero(6);
  mf.step(sc.q, sc.v, sc.reference, a);
  const Eigen::VectorXd tau_first = mf.tau();
  for (int t = 0; t < 3; ++t) {
    a = mf.aDes();
    mf.step(sc.q, sc.v, sc.reference, a);
    EXPECT_TRUE(mf.estimateReady());
    expectClose(mf.estimate(), Eigen::VectorXd::Zero(6), 1e-10, "H");
    expectClose(mf.tau(), tau_first, 1e-10, "tau = nominal tau");
  }
  EXPECT_EQ(mf.delaySteps(), 1);
  // reset() forgets the estimate.
  mf.reset();
  EXPECT_FALSE(mf.estimateReady());
}

// Eq. (14) in the model-free step: lambda_hat = C (M a_des + h - S^T tau), no object model.
TEST(TimeDelayEstimation, ForcePredictionUsesArmsDynamicsOnly) {
  const Case c = planarPaperCase();
  SystemModel rough = c.system;
  rough.setObject(roughObjectMidway(c.system, c.q, 1.0, Eigen::Vector3d::Constant(0.1)));
  ModelFreeController mf(rough);
  const Scenario sc = makeScenario({c.name, rough, c.q}, 4);
  mf.step(sc.q, sc.v, sc.reference, Eigen::VectorXd::Zero(6));
  mf.step(sc.q, sc.v, sc.reference, Eigen::VectorXd::LinSpaced(6, -1.0, 1.0));
  const RobotTerms& r = mf.base().workspace().robot;
  const Eigen::VectorXd lambda =
      r.J.transpose().colPivHouseholderQr().solve(r.M * mf.aDes() + r.h - mf.tau());
  expectClose(mf.lambdaPredicted(), lambda, 1e-9, "lambda_hat, eq. (14)");
}

// --- the first estimate, before delay_steps measurements have arrived ---------------------------

/// A^# P y with A = P S^T and the weight W = I, written densely: A^T (A A^T)^-1 P y.
Eigen::VectorXd weightedInverseTimesP(const Workspace& ws, const SystemModel& s,
                                      const Eigen::VectorXd& y) {
  const Eigen::MatrixXd& P = ws.projector.P;
  const Eigen::MatrixXd A = P * s.actuation().transpose();
  return A.transpose() * (A * A.transpose()).ldlt().solve(P * y);
}

// InitialEstimate::StaticHold with the rough object equal to the true one, at rest (v = 0): the
// first tau = A^# P (M_hat a_des + h) + A^# P J_ob^T h_o = A^# P (M_hat a_des + h_hat), the
// full-model torque-cost tau at a = a_des, because h_hat - h = J_ob^T h_o at v = 0 (eq. (8) without
// Jdot_ob v and without the gyroscopic term). On a static hold, fed the true system's
// acceleration, it then stays there: no start-up transient.
void checkStaticHoldStart(const Case& c, bool hold) {
  SCOPED_TRACE(c.name + (hold ? ", static hold" : ", offset reference at rest"));
  const SystemModel& s = c.system;
  const Eigen::VectorXd v0 = Eigen::VectorXd::Zero(s.nv());
  ModelFreeSettings settings;
  settings.initial_estimate = InitialEstimate::StaticHold;
  ModelFreeController mf(s, settings);
  EXPECT_EQ(mf.initialEstimate(), InitialEstimate::StaticHold);
  const ObjectReference ref = hold ? holdReference(s, c.q) : offsetReference(s, c.q);
  Controller full(s);
  full.computeTerms(c.q, v0);
  const Workspace& ws = full.workspace();
  const Eigen::VectorXd H_0 = weightedInverseTimesP(ws, s, ws.dynamics.h_hat - ws.robot.h);
  EXPECT_GT(H_0.norm(), 1e-2) << "the object's weight needs torque";
  Eigen::VectorXd a_measured = v0;
  for (int t = 0; t < (hold ? 5 : 1); ++t) {
    SCOPED_TRACE("step " + std::to_string(t));
    mf.step(c.q, v0, ref, a_measured);
    EXPECT_EQ(mf.estimateReady(), t >= 1);
    full.computeTorque(mf.aDes());
    const double scale = std::max(1.0, full.tau().norm());
    if (t == 0) expectClose(mf.estimate(), H_0, 1e-10 * scale, "H_0 = A^# P (h_hat - h) at v = 0");
    expectClose(mf.tau(), full.tau(), 1e-10 * scale, "tau vs the full-model tau at a_des");
    a_measured = solveClosedChain(s, ws, v0, mf.tau()).a;
  }
}

TEST(TimeDelayEstimation, StaticHoldStartIsFullModelTorquePlanar) {
  const Case c = planarPaperCase();  // the printed system has gravity
  ASSERT_GT(c.system.gravity().norm(), 0.0);
  checkStaticHoldStart(c, true);
  checkStaticHoldStart(c, false);
}

TEST(TimeDelayEstimation, StaticHoldStartIsFullModelTorqueBaxter) {
  BIMANUAL_REQUIRE_BAXTER();
  for (const Case& c : baxterCases(1)) {
    checkStaticHoldStart(c, true);
    checkStaticHoldStart(c, false);
  }
}

// With a rough object, H_0 is the rough model's static-hold term at the current q with v = 0,
// whatever the current v: A^# P (h_bar_hat(q, 0) - h(q, 0)), from a controller of the rough system
// at rest. Zero (the default) keeps H = 0 exactly until the estimate is ready; both start from the
// same nominal torque of eq. (17).
void checkInitialEstimates(const Case& c, int delay) {
  SCOPED_TRACE(c.name + ", delay " + std::to_string(delay));
  SystemModel rough = c.system;
  rough.setObject(roughObjectMidway(c.system, c.q, 1.0, Eigen::Vector3d::Constant(0.05)));
  ModelFreeSettings zero_settings, hold_settings;
  EXPECT_EQ(zero_settings.initial_estimate, InitialEstimate::Zero) << "the default";
  zero_settings.delay_steps = hold_settings.delay_steps = delay;
  hold_settings.initial_estimate = InitialEstimate::StaticHold;
  ModelFreeController zero(rough, zero_settings), hold(rough, hold_settings);
  Controller rest(rough);
  for (int t = 0; t < delay; ++t) {
    SCOPED_TRACE("step " + std::to_string(t));
    const Scenario sc = makeScenario({c.name, rough, c.q}, 10 + t);  // v != 0
    const Eigen::VectorXd a_m = Eigen::VectorXd::LinSpaced(rough.nv(), -0.3, 0.2);
    zero.step(sc.q, sc.v, sc.reference, a_m);
    hold.step(sc.q, sc.v, sc.reference, a_m);
    EXPECT_FALSE(zero.estimateReady());
    EXPECT_TRUE((zero.estimate().array() == 0.0).all()) << "H = 0 exactly";
    rest.computeTerms(sc.q, Eigen::VectorXd::Zero(rough.nv()));
    const Workspace& ws = rest.workspace();
    const Eigen::VectorXd H_0 = weightedInverseTimesP(ws, rough, ws.dynamics.h_hat - ws.robot.h);
    const double scale = std::max(1.0, hold.tau().norm());
    expectClose(hold.estimate(), H_0, 1e-10 * scale, "H_0 of the rough model at v = 0");
    expectClose(hold.tau() - hold.estimate(), zero.tau(), 1e-12 * scale, "the same tau_nom");
    EXPECT_TRUE(hold.aDes() == zero.aDes());
  }
  // From then on both follow eq. (19) with their own torque histories.
  const Scenario sc = makeScenario({c.name, rough, c.q}, 3);
  hold.step(sc.q, sc.v, sc.reference, Eigen::VectorXd::Zero(rough.nv()));
  EXPECT_TRUE(hold.estimateReady());
  hold.reset();
  hold.step(sc.q, sc.v, sc.reference, Eigen::VectorXd::Zero(rough.nv()));
  EXPECT_GT(hold.estimate().norm(), 1e-2) << "after reset() H_0 again";
}

TEST(TimeDelayEstimation, InitialEstimatesPlanar) {
  const Case c = planarPaperCase();
  checkInitialEstimates(c, 1);
  checkInitialEstimates(c, 3);
}

TEST(TimeDelayEstimation, InitialEstimatesBaxter) {
  BIMANUAL_REQUIRE_BAXTER();
  checkInitialEstimates(baxterCases(0).front(), 2);
}

TEST(TimeDelayEstimation, DelayMustBeAtLeastOneStep) {
  const SystemModel s = paperPlanarSystem();
  for (int delay : {0, -2}) {
    ModelFreeSettings settings;
    settings.delay_steps = delay;
    try {
      ModelFreeController mf(s, settings);
      ADD_FAILURE() << "delay_steps = " << delay << " accepted";
    } catch (const InvalidArgument& e) {
      EXPECT_EQ(std::string(e.what()),
                "delay_steps: expected an integer in [1, " + std::to_string(kMaxDelaySteps) +
                    "] (L in control periods), got " + std::to_string(delay));
    }
  }
  ModelFreeController mf(s);
  const Eigen::VectorXd q = s.referenceConfiguration();
  EXPECT_THROW(mf.step(q, Eigen::VectorXd::Zero(6), holdReference(s, q), Eigen::VectorXd::Zero(5)),
               InvalidArgument);
}

// The delay is bounded: a delay of 10^8 periods once allocated gigabytes before failing.
TEST(TimeDelayEstimation, DelayIsBounded) {
  const Case c = planarPaperCase();
  ModelFreeSettings settings;
  settings.delay_steps = kMaxDelaySteps;
  EXPECT_NO_THROW(ModelFreeController(c.system, settings));
  for (const int delay : {0, -1, kMaxDelaySteps + 1, 100000000}) {
    settings.delay_steps = delay;
    EXPECT_THROW(ModelFreeController(c.system, settings), InvalidArgument) << delay;
  }
}

}  // namespace
}  // namespace bimanual::testing
