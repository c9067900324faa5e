// Real-time: after construction and one warm-up step, Controller::step and
// ModelFreeController::step allocate no heap memory, for both costs, on both systems, on both
// routes (structured and paper's, with identity, diagonal and full weights and a non-identity S);
// nor does tryStep, also when it fails (bad input, singular configuration); nor does forming the
// inspection terms after a structured step. The joint-side estimators' updates (momentum
// observer, first-order filter, encoder Kalman filter) allocate nothing either.
//
// This executable links alloc_counter.cpp, which replaces malloc, free and operator new/delete
// with a counter that is switched on around the call under test. Shared libraries (Pinocchio)
// resolve malloc to these definitions too.
#include "alloc_counter.hpp"
#include "test_helpers.hpp"

#include <cmath>
#include <limits>

namespace bimanual::testing {
namespace {

/// Counts heap allocations and frees while alive.
class AllocationCounter {
 public:
  AllocationCounter() { alloc_counter::start(); }
  ~AllocationCounter() { alloc_counter::stop(); }
  long stop() {
    alloc_counter::stop();
    return alloc_counter::allocations() + alloc_counter::frees();
  }
};

volatile double g_sink = 0;

// The counter sees an allocation made on purpose: the check can fail.
TEST(Allocations, CounterSeesEigenAllocation) {
  long count = 0;
  {
    AllocationCounter counter;
    Eigen::VectorXd x = Eigen::VectorXd::LinSpaced(100, 0.0, 1.0);
    g_sink = x.sum();
    x.resize(0);  // frees
    count = counter.stop();
  }
  EXPECT_GE(count, 2) << "one allocation and one free";
  {
    AllocationCounter counter;
    auto* p = new double[8];
    p[3] = 1.0;
    g_sink = p[3];
    delete[] p;
    count = counter.stop();
  }
  EXPECT_GE(count, 2) << "operator new[] and delete[]";
  {
    AllocationCounter counter;
    g_sink = g_sink + 1.0;
    count = counter.stop();
  }
  EXPECT_EQ(count, 0) << "no allocation, none counted";
}

// Allocations inside the library and inside Pinocchio's shared library are seen too:
// SystemModel::handPoses builds a pinocchio::Data on purpose.
TEST(Allocations, CounterSeesLibraryAndPinocchioAllocations) {
  const Case c = planarPaperCase();
  long count = 0;
  {
    AllocationCounter counter;
    const auto poses = c.system.handPoses(c.q);
    g_sink = poses.first(0, 3);
    count = counter.stop();
  }
  EXPECT_GT(count, 0);
}

const char* routeName(Route route) { return toString(route); }

void checkController(const Case& c, CostKind cost, Route route,
                     ControllerSettings settings = {}, const std::string& variant = "") {
  SCOPED_TRACE(c.name + (cost == CostKind::Torque ? ", torque cost" : ", contact-force cost") +
               ", " + routeName(route) + " route" + variant);
  settings.cost = cost;
  settings.route = route;
  Controller ctl(c.system, settings);
  EXPECT_EQ(ctl.activeRoute(), route);
  const Scenario s1 = makeScenario(c, 1);
  const Scenario s2 = makeScenario(c, 2);
  const Eigen::VectorXd q2 = c.q + 1e-3 * s2.v;  // another nearby state
  ctl.step(s1.q, s1.v, s1.reference);            // warm-up
  long count = 0;
  {
    AllocationCounter counter;
    ctl.step(q2, s2.v, s2.reference);
    ctl.step(s1.q, s1.v, s1.reference);
    count = counter.stop();
  }
  EXPECT_EQ(count, 0) << "heap allocations + frees in Controller::step";
  EXPECT_TRUE(ctl.tau().allFinite());
  {
    AllocationCounter counter;
    ctl.formInspectionTerms();
    g_sink = ctl.weight()(0, 0) + ctl.tau0()[0] + ctl.workspace().dynamics.M_hat(0, 0);
    count = counter.stop();
  }
  EXPECT_EQ(count, 0) << "heap allocations + frees in forming the inspection terms";
}

// The split route of the benchmark: computeRobotTerms, then stepFromRobotTerms on its own.
void checkSplitController(const Case& c, CostKind cost, Route route) {
  SCOPED_TRACE(c.name + (cost == CostKind::Torque ? ", torque cost" : ", contact-force cost") +
               ", split point, " + routeName(route) + " route");
  ControllerSettings settings;
  settings.cost = cost;
  settings.route = route;
  Controller ctl(c.system, settings);
  const Scenario s1 = makeScenario(c, 1);
  const Scenario s2 = makeScenario(c, 2);
  const Eigen::VectorXd q2 = c.q + 1e-3 * s2.v;
  ctl.computeRobotTerms(s1.q, s1.v);  // warm-up
  ctl.stepFromRobotTerms(s1.reference);
  long count_robot = 0, count_rest = 0;
  for (int i = 0; i < 2; ++i) {
    const Scenario& sc = i == 0 ? s2 : s1;
    const Eigen::VectorXd& q = i == 0 ? q2 : s1.q;
    {
      AllocationCounter counter;
      ctl.computeRobotTerms(q, sc.v);
      count_robot += counter.stop();
    }
    {
      AllocationCounter counter;
      ctl.stepFromRobotTerms(sc.reference);
      count_rest += counter.stop();
    }
  }
  EXPECT_EQ(count_robot, 0) << "heap allocations + frees in Controller::computeRobotTerms";
  EXPECT_EQ(count_rest, 0) << "heap allocations + frees in Controller::stepFromRobotTerms";
  EXPECT_TRUE(ctl.tau().allFinite());
}

void checkModelFree(const Case& c, int delay, InitialEstimate initial_estimate, Route route,
                    const Eigen::MatrixXd& W_tau = Eigen::MatrixXd()) {
  SCOPED_TRACE(c.name + ", model-free, delay " + std::to_string(delay) +
               (initial_estimate == InitialEstimate::Zero ? ", H_0 = 0" : ", static-hold H_0") +
               ", " + routeName(route) + " route" + (W_tau.size() ? ", full W" : ""));
  SystemModel rough = c.system;
  rough.setObject(roughObjectMidway(c.system, c.q, 1.0, Eigen::Vector3d::Constant(0.1)));
  ModelFreeSettings settings;
  settings.controller.route = route;
  settings.controller.W_tau = W_tau;
  settings.delay_steps = delay;
  settings.initial_estimate = initial_estimate;
  ModelFreeController mf(rough, settings);
  const Scenario sc = makeScenario({c.name, rough, c.q}, 3);
  const Eigen::VectorXd a_measured = Eigen::VectorXd::LinSpaced(c.system.nv(), -0.2, 0.3);
  mf.step(sc.q, sc.v, sc.reference, a_measured);  // warm-up
  mf.reset();  // the steps below start before the estimate is ready (H_0) and go past it
  long count = 0;
  {
    AllocationCounter counter;
    for (int t = 0; t < delay + 2; ++t) mf.step(sc.q, sc.v, sc.reference, a_measured);
    count = counter.stop();
  }
  EXPECT_TRUE(mf.estimateReady());
  EXPECT_EQ(mf.activeRoute(), route);
  EXPECT_EQ(count, 0) << "heap allocations + frees in ModelFreeController::step";
}

void checkControllerVariants(const Case& c) {
  const int nv = c.system.nv(), k = c.system.k();
  for (Route route : {Route::Structured, Route::Paper}) {
    checkController(c, CostKind::Torque, route);
    checkController(c, CostKind::ContactForce, route);
  }
  // The structured route's other kernels: diagonal and full W' (with b_tau), full W_lambda, and
  // a non-identity invertible S (S^-T applied).
  ControllerSettings diagonal, full, S_weights;
  diagonal.W_tau = Eigen::VectorXd::LinSpaced(nv, 0.5, 2.0).asDiagonal();
  diagonal.b_tau = Eigen::VectorXd::LinSpaced(nv, -1.0, 1.0);
  full.W_tau = randomSpd(nv, 7);
  full.b_tau = diagonal.b_tau;
  full.W_lambda = randomSpd(2 * k, 8);
  checkController(c, CostKind::Torque, Route::Structured, diagonal, ", diagonal W");
  checkController(c, CostKind::Torque, Route::Structured, full, ", full W");
  checkController(c, CostKind::ContactForce, Route::Structured, full, ", full W_lambda");
  Case scaled = c;
  Eigen::MatrixXd S = Eigen::MatrixXd::Identity(nv, nv);
  S(0, 1) = 0.3;
  S(nv - 1, 0) = -0.2;
  S.diagonal() = Eigen::VectorXd::LinSpaced(nv, 0.8, 1.5);
  scaled.system.setActuation(S);
  checkController(scaled, CostKind::Torque, Route::Structured, full, ", S != I");
  checkController(scaled, CostKind::ContactForce, Route::Structured, full, ", S != I");
}

TEST(Allocations, ControllerStepPlanar) { checkControllerVariants(planarPaperCase()); }

TEST(Allocations, ControllerStepBaxter) {
  BIMANUAL_REQUIRE_BAXTER();
  checkControllerVariants(baxterCases(0).front());
}

TEST(Allocations, ControllerStepTalos) {
  BIMANUAL_REQUIRE_TALOS();
  checkControllerVariants(talosCases(0).front());
}

TEST(Allocations, ControllerSplitRoutePlanar) {
  const Case c = planarPaperCase();
  for (Route route : {Route::Structured, Route::Paper}) {
    checkSplitController(c, CostKind::Torque, route);
    checkSplitController(c, CostKind::ContactForce, route);
  }
}

TEST(Allocations, ControllerSplitRouteBaxter) {
  BIMANUAL_REQUIRE_BAXTER();
  const Case c = baxterCases(0).front();
  for (Route route : {Route::Structured, Route::Paper}) {
    checkSplitController(c, CostKind::Torque, route);
    checkSplitController(c, CostKind::ContactForce, route);
  }
}

void checkModelFreeVariants(const Case& c) {
  for (Route route : {Route::Structured, Route::Paper})
    for (InitialEstimate e : {InitialEstimate::Zero, InitialEstimate::StaticHold}) {
      checkModelFree(c, 1, e, route);
      checkModelFree(c, 3, e, route);
    }
  checkModelFree(c, 2, InitialEstimate::StaticHold, Route::Structured,
                 randomSpd(c.system.nv(), 9));
}

TEST(Allocations, ModelFreeStepPlanar) { checkModelFreeVariants(planarPaperCase()); }

TEST(Allocations, ModelFreeStepBaxter) {
  BIMANUAL_REQUIRE_BAXTER();
  checkModelFreeVariants(baxterCases(0).front());
}

// The posture task (nv > 2k) is part of the real-time path too.
TEST(Allocations, ControllerStepWithPostureTaskBaxter) {
  BIMANUAL_REQUIRE_BAXTER();
  const Case c = baxterCases(0).front();
  ControllerSettings settings;
  settings.gains.posture_kp = 10.0;
  settings.gains.posture_kd = 2.0;
  settings.gains.q_posture = c.q;
  Controller ctl(c.system, settings);
  const Scenario sc = makeScenario(c, 4);
  ctl.step(sc.q, sc.v, sc.reference);
  long count = 0;
  {
    AllocationCounter counter;
    ctl.step(sc.q, sc.v, sc.reference);
    count = counter.stop();
  }
  EXPECT_EQ(count, 0);
}

// tryStep allocates nothing, on success and on failure: a NaN, an overflowing value, a wrong
// size, a bad rotation, and the exact singularity of the stretched arm a (K = [J_g; J_ob] of
// eq. (21) of rank 5 < 2k).
SystemModel stretchedArmSystem() {
  PlanarPaperParameters p = PlanarPaperParameters::paper();
  p.q0 << M_PI / 2, 0.0, 0.0, 2 * M_PI / 3, -M_PI / 3, M_PI / 3;
  return paperPlanarSystem(p);
}

void checkTryStep(const Case& c, CostKind cost, Route route) {
  SCOPED_TRACE(c.name + (cost == CostKind::Torque ? ", torque cost" : ", contact-force cost") +
               ", tryStep, " + routeName(route) + " route");
  ControllerSettings settings;
  settings.cost = cost;
  settings.route = route;
  Controller ctl(c.system, settings);
  const Scenario sc = makeScenario(c, 1);
  Eigen::VectorXd q_nan = sc.q, v_big = sc.v, q_short = sc.q.head(sc.q.size() - 1);
  q_nan[1] = std::numeric_limits<double>::quiet_NaN();
  v_big[0] = 1e300;
  ObjectReference bad_ref = sc.reference;
  bad_ref.rotation *= 3.0;
  ASSERT_EQ(ctl.tryStep(sc.q, sc.v, sc.reference), Status::Ok);  // warm-up
  long count = 0;
  Status st[5];
  {
    AllocationCounter counter;
    st[0] = ctl.tryStep(sc.q, sc.v, sc.reference);
    st[1] = ctl.tryStep(q_nan, sc.v, sc.reference);
    st[2] = ctl.tryStep(sc.q, v_big, sc.reference);
    st[3] = ctl.tryStep(q_short, sc.v, sc.reference);
    st[4] = ctl.tryStep(sc.q, sc.v, bad_ref);
    count = counter.stop();
  }
  EXPECT_EQ(count, 0) << "heap allocations + frees in Controller::tryStep";
  EXPECT_EQ(st[0], Status::Ok);
  for (int i = 1; i < 5; ++i) EXPECT_EQ(st[i], Status::InvalidInput) << i;
}

TEST(Allocations, TryStepPlanar) {
  const Case c = planarPaperCase();
  for (Route route : {Route::Structured, Route::Paper}) {
    checkTryStep(c, CostKind::Torque, route);
    checkTryStep(c, CostKind::ContactForce, route);
  }
}

TEST(Allocations, TryStepBaxter) {
  BIMANUAL_REQUIRE_BAXTER();
  const Case c = baxterCases(0).front();
  for (Route route : {Route::Structured, Route::Paper}) {
    checkTryStep(c, CostKind::Torque, route);
    checkTryStep(c, CostKind::ContactForce, route);
  }
}

TEST(Allocations, TryStepAtASingularityPlanar) {
  const SystemModel s = stretchedArmSystem();
  const Eigen::VectorXd q_sing = s.referenceConfiguration(), v = Eigen::VectorXd::Zero(6);
  Eigen::VectorXd q_ok = q_sing;
  q_ok[1] += 0.2;  // arm a bent: regular
  const ObjectReference ref = holdReference(s, q_sing);
  for (Route route : {Route::Structured, Route::Paper}) {
    for (CostKind cost : {CostKind::Torque, CostKind::ContactForce}) {
      SCOPED_TRACE(std::string(routeName(route)) + " route");
      ControllerSettings settings;
      settings.cost = cost;
      settings.route = route;
      Controller ctl(s, settings);
      ASSERT_EQ(ctl.tryStep(q_ok, v, ref), Status::Ok) << describe(ctl.lastReport());
      long count = 0;
      Status st_sing, st_ok;
      {
        AllocationCounter counter;
        st_sing = ctl.tryStep(q_sing, v, ref);
        st_ok = ctl.tryStep(q_ok, v, ref);
        count = counter.stop();
      }
      EXPECT_EQ(count, 0) << "heap allocations + frees in Controller::tryStep at a singularity";
      EXPECT_EQ(st_sing, Status::Singular);
      EXPECT_EQ(st_ok, Status::Ok);
    }
  }
  ModelFreeController mf(s);
  ASSERT_EQ(mf.tryStep(q_ok, v, ref, v), Status::Ok) << describe(mf.lastReport());
  Eigen::VectorXd a_nan = v;
  a_nan[3] = std::numeric_limits<double>::quiet_NaN();
  Eigen::VectorXd q_nan = q_ok;
  q_nan[0] = std::numeric_limits<double>::quiet_NaN();
  long count = 0;
  Status st[4];
  {
    AllocationCounter counter;
    st[0] = mf.tryStep(q_ok, v, ref, v);
    st[1] = mf.tryStep(q_sing, v, ref, v);
    st[2] = mf.tryStep(q_ok, v, ref, a_nan);
    st[3] = mf.tryStep(q_nan, v, ref, v);
    count = counter.stop();
  }
  EXPECT_EQ(count, 0) << "heap allocations + frees in ModelFreeController::tryStep";
  EXPECT_EQ(st[0], Status::Ok);
  EXPECT_EQ(st[1], Status::Singular);
  EXPECT_EQ(st[2], Status::InvalidInput);
  EXPECT_EQ(st[3], Status::InvalidInput);
}

TEST(Allocations, ModelFreeTryStepBaxter) {
  BIMANUAL_REQUIRE_BAXTER();
  const Case c = baxterCases(0).front();
  SystemModel rough = c.system;
  rough.setObject(roughObjectMidway(c.system, c.q, 1.0, Eigen::Vector3d::Constant(0.1)));
  ModelFreeController mf(rough);
  const Scenario sc = makeScenario({c.name, rough, c.q}, 3);
  const Eigen::VectorXd a = Eigen::VectorXd::Zero(c.system.nv());
  Eigen::VectorXd q_nan = sc.q;
  q_nan[2] = std::numeric_limits<double>::quiet_NaN();
  ASSERT_EQ(mf.tryStep(sc.q, sc.v, sc.reference, a), Status::Ok);
  long count = 0;
  Status st[3];
  {
    AllocationCounter counter;
    st[0] = mf.tryStep(sc.q, sc.v, sc.reference, a);
    st[1] = mf.tryStep(q_nan, sc.v, sc.reference, a);
    st[2] = mf.tryStep(sc.q, sc.v, sc.reference, a);
    count = counter.stop();
  }
  EXPECT_EQ(count, 0);
  EXPECT_EQ(st[0], Status::Ok);
  EXPECT_EQ(st[1], Status::InvalidInput);
  EXPECT_EQ(st[2], Status::Ok);
}

}  // namespace
}  // namespace bimanual::testing

namespace bimanual::testing {
namespace {

// The limits on the real-time path: a squeeze setpoint, torque bounds that bind (the QP over the
// internal forces, solved again with the same pattern of rows) and the relaxation of a_des
// allocate nothing after the first step of each kind.
void checkLimitsStep(const Case& c, double bound_fraction, Status expected) {
  Controller free(c.system);
  const Scenario sc = makeScenario(c, 2);
  const Eigen::VectorXd tau_free = free.step(sc.q, sc.v, sc.reference);
  ControllerSettings settings;
  settings.squeeze_des = Eigen::VectorXd::Constant(1, 5.0);
  settings.limits.tau_max = bound_fraction * tau_free.cwiseAbs().maxCoeff() *
                            Eigen::VectorXd::Ones(c.system.nu());
  settings.limits.tau_min = -settings.limits.tau_max;
  Controller ctl(c.system, settings);
  ASSERT_EQ(ctl.tryStep(sc.q, sc.v, sc.reference), expected) << describe(ctl.lastReport());
  long count = 0;
  Status status = Status::Ok;
  {
    AllocationCounter counter;
    status = ctl.tryStep(sc.q, sc.v, sc.reference);
    count = counter.stop();
  }
  EXPECT_EQ(status, expected);
  EXPECT_EQ(count, 0) << "heap allocations + frees in a step with limits";
  EXPECT_LE((ctl.tau().cwiseAbs().array() / settings.limits.tau_max.array()).maxCoeff(),
            1.0 + 1e-9);
}

TEST(Allocations, LimitsSetpointOnlyPlanar) { checkLimitsStep(planarPaperCase(), 100.0, Status::Ok); }

TEST(Allocations, LimitsConstrainedBaxter) {
  BIMANUAL_REQUIRE_BAXTER();
  checkLimitsStep(baxterCases(0).front(), 0.95, Status::Constrained);
}

TEST(Allocations, LimitsRelaxedBaxter) {
  BIMANUAL_REQUIRE_BAXTER();
  checkLimitsStep(baxterCases(0).front(), 0.3, Status::Relaxed);
}

// --- joint-side estimators (joint_estimation.hpp) ----------------------------------------------

void checkMomentumObserver(const SystemModel& s, const Eigen::VectorXd& q) {
  MomentumObserver obs(s, 50.0, 1e-3);
  const Eigen::VectorXd v = Eigen::VectorXd::LinSpaced(s.nv(), -0.3, 0.4);
  const Eigen::VectorXd tau = Eigen::VectorXd::LinSpaced(s.nu(), 1.0, -1.0);
  const Eigen::MatrixXd Sigma = Eigen::MatrixXd::Identity(s.nv(), s.nv());
  Eigen::MatrixXd cov(2 * s.k(), 2 * s.k());
  obs.reset(q, v);
  obs.update(q, v, tau);  // warm-up
  long count = 0;
  bool identifiable = false;
  {
    AllocationCounter counter;
    obs.reset(q, v);
    for (int i = 0; i < 3; ++i) obs.update(q, v, tau);
    identifiable = obs.lambdaCovariance(Sigma, cov);
    count = counter.stop();
  }
  EXPECT_EQ(count, 0) << "heap allocations + frees in MomentumObserver reset/update/covariance";
  EXPECT_TRUE(identifiable);
  EXPECT_TRUE(obs.residual().allFinite());
  g_sink = obs.lambdaEstimate().sum() + cov.sum();
}

TEST(Allocations, MomentumObserverUpdatePlanar) {
  const Case c = planarPaperCase();
  checkMomentumObserver(c.system, c.q);
}

TEST(Allocations, MomentumObserverUpdateBaxter) {
  BIMANUAL_REQUIRE_BAXTER();
  const Case c = baxterCases(0).front();
  checkMomentumObserver(c.system, c.q);
}

TEST(Allocations, FilterAndJointStateEstimatorUpdate) {
  FirstOrderFilter filter(20.0, 1e-3, 14);
  EncoderModel encoder;
  encoder.noise = 1e-4;
  encoder.resolution = 1e-4;
  encoder.jerk_density = 1e2;
  JointStateEstimator est(14, 1e-3, encoder);
  const Eigen::VectorXd z = Eigen::VectorXd::LinSpaced(14, -1.0, 1.0);
  est.reset(z);
  long count = 0;
  {
    AllocationCounter counter;
    for (int i = 0; i < 3; ++i) {
      filter.update(z);
      est.update(z);
    }
    count = counter.stop();
  }
  EXPECT_EQ(count, 0) << "heap allocations + frees in FirstOrderFilter / JointStateEstimator";
  g_sink = filter.value().sum() + est.v().sum();
}

}  // namespace
}  // namespace bimanual::testing

// Wrench fusion and the residual monitor (wrench_monitor.hpp): predict, update (both, one and no
// valid sensor), nees, and monitor updates through every branch (quiet, a sensor's decision, an
// external wrench, an object change with its fit and absorption) allocate nothing.
namespace bimanual::testing {
namespace {

TEST(Allocations, WrenchFusionPredictUpdate) {
  for (int k : {3, 6}) {
    WrenchFusionSettings settings;
    settings.k = k;
    WrenchFusion fusion(settings);
    const Eigen::VectorXd x0 = Eigen::VectorXd::Zero(2 * k), y = Eigen::VectorXd::Ones(2 * k);
    Eigen::VectorXd lambda_hat = Eigen::VectorXd::LinSpaced(2 * k, -1.0, 1.0);
    fusion.reset(x0, Eigen::MatrixXd::Identity(2 * k, 2 * k));
    long count = 0;
    double nees = 0;
    {
      AllocationCounter counter;
      for (int t = 0; t < 5; ++t) {
        lambda_hat[0] += 0.1;
        fusion.predict(lambda_hat);
        fusion.update(y, {true, true});
        fusion.predict(lambda_hat);
        fusion.update(y, {false, true});
        fusion.predict(lambda_hat);
        fusion.update(y, {false, false});
        nees += fusion.nees(y);
      }
      count = counter.stop();
    }
    g_sink = nees + fusion.nis();
    EXPECT_EQ(count, 0) << "k = " << k << ": heap allocations + frees in predict/update";
  }
}

TEST(Allocations, WrenchMonitorUpdate) {
  WrenchMonitorSettings settings;
  settings.settle_time = 0.002;
  settings.isolation_window = 0.001;  // the offset of b at 30 ms is not about the object
  Eigen::Matrix<double, 10, 1> pi;
  pi << 2.0, 0.02, 0.01, -0.04, 0.05, 0.0, 0.06, 0.0, 0.0, 0.07;
  WrenchMonitor monitor(settings, pi, 1e-6 * Eigen::MatrixXd::Identity(10, 10));
  WrenchMonitorInput in(6);
  in.object_valid = true;
  in.Y.setZero();
  in.Y(2, 0) = 9.81;  // static hold: w = (0, 0, m g; m c x g)
  in.Y(3, 2) = 9.81;
  in.Y(3, 3) = 0.0;
  in.Y(4, 1) = -9.81;
  in.Sigma_w = 0.01 * Eigen::Matrix<double, 6, 6>::Identity();
  long count = 0;
  std::array<ObjectEventKind, 2> kinds{};
  bool faulty = false;
  {
    AllocationCounter counter;
    for (int t = 0; t < 40; ++t) {
      in.t = 1e-3 * t;
      in.w = in.Y * pi;
      if (t >= 5 && t < 15) in.w[0] += 5.0;             // a push: external wrench
      if (t >= 25) in.w[2] += 9.81 * 0.5;               // 0.5 kg added: object change
      in.y_filtered[7] = t >= 30 ? 10.0 : 0.0;          // sensor b offset
      in.missing[0] = t == 35;                          // a dropout of a
      const WrenchMonitorState& s = monitor.update(in);
      if (t == 10) kinds[0] = s.object.kind;
      if (t == 39) kinds[1] = s.object.kind;
      faulty = s.sensors[1].faulty && s.sensors[0].faulty;
    }
    count = counter.stop();
  }
  EXPECT_EQ(count, 0) << "heap allocations + frees in WrenchMonitor::update";
  EXPECT_EQ(kinds[0], ObjectEventKind::ExternalWrench);
  EXPECT_EQ(kinds[1], ObjectEventKind::ObjectChange);
  EXPECT_TRUE(faulty);
}

}  // namespace
}  // namespace bimanual::testing
