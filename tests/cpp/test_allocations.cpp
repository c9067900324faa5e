// Real-time: after construction and one warm-up step, Controller::step and
// ModelFreeController::step allocate no heap memory, for both costs, on both systems.
//
// This executable links alloc_counter.cpp, which replaces malloc, free and operator new/delete
// with a counter that is switched on around the call under test. Shared libraries (Pinocchio)
// resolve malloc to these definitions too.
#include "alloc_counter.hpp"
#include "test_helpers.hpp"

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

void checkController(const Case& c, CostKind cost) {
  SCOPED_TRACE(c.name + (cost == CostKind::Torque ? ", torque cost" : ", contact-force cost"));
  ControllerSettings settings;
  settings.cost = cost;
  Controller ctl(c.system, settings);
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
}

// The split route of the benchmark: computeRobotTerms, then stepFromRobotTerms on its own.
void checkSplitController(const Case& c, CostKind cost) {
  SCOPED_TRACE(c.name + (cost == CostKind::Torque ? ", torque cost" : ", contact-force cost") +
               ", split route");
  ControllerSettings settings;
  settings.cost = cost;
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

void checkModelFree(const Case& c, int delay,
                    InitialEstimate initial_estimate = InitialEstimate::Zero) {
  SCOPED_TRACE(c.name + ", model-free, delay " + std::to_string(delay) +
               (initial_estimate == InitialEstimate::Zero ? ", H_0 = 0" : ", static-hold H_0"));
  SystemModel rough = c.system;
  rough.setObject(roughObjectMidway(c.system, c.q, 1.0, Eigen::Vector3d::Constant(0.1)));
  ModelFreeSettings settings;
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
  EXPECT_EQ(count, 0) << "heap allocations + frees in ModelFreeController::step";
}

TEST(Allocations, ControllerStepPlanar) {
  const Case c = planarPaperCase();
  checkController(c, CostKind::Torque);
  checkController(c, CostKind::ContactForce);
}

TEST(Allocations, ControllerStepBaxter) {
  BIMANUAL_REQUIRE_BAXTER();
  const Case c = baxterCases(0).front();
  checkController(c, CostKind::Torque);
  checkController(c, CostKind::ContactForce);
}

TEST(Allocations, ControllerSplitRoutePlanar) {
  const Case c = planarPaperCase();
  checkSplitController(c, CostKind::Torque);
  checkSplitController(c, CostKind::ContactForce);
}

TEST(Allocations, ControllerSplitRouteBaxter) {
  BIMANUAL_REQUIRE_BAXTER();
  const Case c = baxterCases(0).front();
  checkSplitController(c, CostKind::Torque);
  checkSplitController(c, CostKind::ContactForce);
}

TEST(Allocations, ModelFreeStepPlanar) {
  const Case c = planarPaperCase();
  for (InitialEstimate e : {InitialEstimate::Zero, InitialEstimate::StaticHold}) {
    checkModelFree(c, 1, e);
    checkModelFree(c, 3, e);
  }
}

TEST(Allocations, ModelFreeStepBaxter) {
  BIMANUAL_REQUIRE_BAXTER();
  const Case c = baxterCases(0).front();
  for (InitialEstimate e : {InitialEstimate::Zero, InitialEstimate::StaticHold}) {
    checkModelFree(c, 1, e);
    checkModelFree(c, 3, e);
  }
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

}  // namespace
}  // namespace bimanual::testing
