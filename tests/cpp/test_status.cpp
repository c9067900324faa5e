// The error model of the real-time step (status.hpp): tryStep returns a Status and records a
// StepReport, never throws; step() throws the library's exception built from the report. And
// the one rank test (the diagonal of a QR's R) makes the singularity check monotone.
#include "test_helpers.hpp"

#include <cmath>
#include <limits>
#include <regex>
#include <type_traits>

namespace bimanual::testing {
namespace {

static_assert(std::is_trivially_copyable_v<StepReport>, "a report is plain data, no heap");

const double kNaN = std::numeric_limits<double>::quiet_NaN();

/// Arm a stretched straight up: q = [pi/2, 0, 0, 2pi/3, -pi/3, pi/3]. The object is built at q
/// (the chain is closed there). J_g keeps rank 3, but K = [J_g; J_ob] of eq. (21) has rank 5.
Eigen::Matrix<double, 6, 1> singularQ() {
  Eigen::Matrix<double, 6, 1> q;
  q << M_PI / 2, 0.0, 0.0, 2 * M_PI / 3, -M_PI / 3, M_PI / 3;
  return q;
}

SystemModel singularSystem() {
  PlanarPaperParameters p = PlanarPaperParameters::paper();
  p.q0 = singularQ();
  return paperPlanarSystem(p);
}

/// A fixed direction away from the singularity (not along a null direction of K).
Eigen::VectorXd direction() {
  Eigen::VectorXd d(6);
  d << 1.0, -0.7, 0.4, 0.3, -0.2, 0.5;
  return d.normalized();
}

void expectMatches(const std::string& text, const std::string& pattern) {
  EXPECT_TRUE(std::regex_search(text, std::regex(pattern)))
      << "message\n  " << text << "\ndoes not match /" << pattern << "/";
}

bool allNaN(const Eigen::VectorXd& x) { return x.array().isNaN().all(); }

TEST(Status, OkAtTheReferenceConfigurations) {
  for (const Case& c : planarCases()) {
    SCOPED_TRACE(c.name);
    for (CostKind cost : {CostKind::Torque, CostKind::ContactForce}) {
      ControllerSettings settings;
      settings.cost = cost;
      Controller ctl(c.system, settings);
      const Scenario sc = makeScenario(c, 1);
      ASSERT_EQ(ctl.tryStep(sc.q, sc.v, sc.reference), Status::Ok)
          << describe(ctl.lastReport());
      EXPECT_TRUE(ctl.lastReport().ok());
      EXPECT_EQ(ctl.lastReport().check, Check::None);
      EXPECT_TRUE(ctl.tau().allFinite());
      EXPECT_TRUE(ctl.lambda().allFinite());
      EXPECT_LE(ctl.closureResidual(), 1e-9);
      // The throwing layer gives the same torque.
      const Eigen::VectorXd tau = ctl.tau();
      expectClose(ctl.step(sc.q, sc.v, sc.reference), tau, 0.0, "step == tryStep");
    }
  }
}

TEST(Status, InvalidInputIsReportedByName) {
  const Case c = planarPaperCase();
  Controller ctl(c.system);
  const Scenario sc = makeScenario(c, 1);
  ASSERT_EQ(ctl.tryStep(sc.q, sc.v, sc.reference), Status::Ok);

  Eigen::VectorXd q = sc.q;
  q[2] = kNaN;
  EXPECT_EQ(ctl.tryStep(q, sc.v, sc.reference), Status::InvalidInput);
  StepReport r = ctl.lastReport();
  EXPECT_EQ(r.check, Check::NonFiniteValue);
  EXPECT_STREQ(r.what, "q");
  EXPECT_EQ(r.index, 2);
  EXPECT_TRUE(allNaN(ctl.tau())) << "tau is NaN-poisoned after a failure";
  EXPECT_TRUE(allNaN(ctl.lambda()));
  expectMatches(describe(r), R"(^q: expected finite values, got -?nan at index 2$)");

  // Overflow: v = 1e300 would give NaN in h; rejected by name with the bound.
  Eigen::VectorXd v = sc.v;
  v[4] = 1e300;
  EXPECT_EQ(ctl.tryStep(sc.q, v, sc.reference), Status::InvalidInput);
  r = ctl.lastReport();
  EXPECT_EQ(r.check, Check::Overflow);
  EXPECT_STREQ(r.what, "v");
  EXPECT_EQ(r.index, 4);
  EXPECT_EQ(r.value, 1e300);
  EXPECT_EQ(r.bound, kInputBound);
  expectMatches(describe(r), R"(^v: expected \|x\| <= 1e\+100 .*got 1e\+300 at index 4$)");
  EXPECT_THROW(ctl.step(sc.q, v, sc.reference), InvalidArgument);
  v[4] = -2e100;
  EXPECT_EQ(ctl.tryStep(sc.q, v, sc.reference), Status::InvalidInput);

  // Sizes.
  EXPECT_EQ(ctl.tryStep(Eigen::VectorXd::Zero(5), sc.v, sc.reference), Status::InvalidInput);
  r = ctl.lastReport();
  EXPECT_EQ(r.check, Check::Size);
  EXPECT_EQ(r.expected, 6);
  EXPECT_EQ(r.received, 5);
  expectMatches(describe(r), R"(^q: expected a vector of size 6 \(model\.nq\), got size 5$)");

  // The reference.
  ObjectReference ref = sc.reference;
  ref.velocity = Eigen::VectorXd::Zero(6);
  EXPECT_EQ(ctl.tryStep(sc.q, sc.v, ref), Status::InvalidInput);
  EXPECT_STREQ(ctl.lastReport().what, "reference.velocity");
  ref = sc.reference;
  ref.acceleration[1] = 1e200;
  EXPECT_EQ(ctl.tryStep(sc.q, sc.v, ref), Status::InvalidInput);
  EXPECT_STREQ(ctl.lastReport().what, "reference.acceleration");
  EXPECT_EQ(ctl.lastReport().index, 1);
  ref = sc.reference;
  ref.rotation(0, 1) = kNaN;
  EXPECT_EQ(ctl.tryStep(sc.q, sc.v, ref), Status::InvalidInput);
  r = ctl.lastReport();
  EXPECT_STREQ(r.what, "reference.rotation");
  EXPECT_EQ(r.index, 0);
  EXPECT_EQ(r.col, 1);
  ref = sc.reference;
  ref.rotation *= 2.0;
  EXPECT_EQ(ctl.tryStep(sc.q, sc.v, ref), Status::InvalidInput);
  EXPECT_EQ(ctl.lastReport().check, Check::NotRotation);
  ref.rotation = -Eigen::Matrix3d::Identity();
  EXPECT_EQ(ctl.tryStep(sc.q, sc.v, ref), Status::InvalidInput);
  EXPECT_EQ(ctl.lastReport().check, Check::NotRightHanded);

  // A good step after failures: Ok again, the report cleared.
  EXPECT_EQ(ctl.tryStep(sc.q, sc.v, sc.reference), Status::Ok);
  EXPECT_EQ(ctl.lastReport().check, Check::None);
  EXPECT_TRUE(ctl.tau().allFinite());
}

TEST(Status, ModelFreeInvalidInputKeepsTheEstimates) {
  const Case c = planarPaperCase();
  ModelFreeController mf(c.system);
  const Scenario sc = makeScenario(c, 1);
  const Eigen::VectorXd a = Eigen::VectorXd::Zero(6);
  ASSERT_EQ(mf.tryStep(sc.q, sc.v, sc.reference, a), Status::Ok);
  EXPECT_TRUE(mf.lastReport().ok());
  Eigen::VectorXd bad = a;
  bad[0] = std::numeric_limits<double>::infinity();
  EXPECT_EQ(mf.tryStep(sc.q, sc.v, sc.reference, bad), Status::InvalidInput);
  EXPECT_STREQ(mf.lastReport().what, "a_measured");
  EXPECT_TRUE(allNaN(mf.tau()));
  EXPECT_THROW(mf.step(sc.q, sc.v, sc.reference, bad), InvalidArgument);
  // The ring was not touched: the next good step completes the delay of 1 as usual.
  EXPECT_EQ(mf.tryStep(sc.q, sc.v, sc.reference, a), Status::Ok);
  EXPECT_TRUE(mf.estimateReady());
  EXPECT_TRUE(mf.tau().allFinite());
}

// The exact singularity where a Cholesky of K K^T let a finite tau through whose acceleration
// violated J_g a + Jdot_g v = 0 by 0.69.
TEST(Status, SingularAtTheStretchedArm) {
  const SystemModel s = singularSystem();
  const Eigen::VectorXd q = singularQ(), v = Eigen::VectorXd::Zero(6);
  const ObjectReference ref = holdReference(s, q);
  for (CostKind cost : {CostKind::Torque, CostKind::ContactForce}) {
    SCOPED_TRACE(cost == CostKind::Torque ? "torque cost" : "contact-force cost");
    ControllerSettings settings;
    settings.cost = cost;
    Controller ctl(s, settings);
    EXPECT_EQ(ctl.tryStep(q, v, ref), Status::Singular) << describe(ctl.lastReport());
    const StepReport& r = ctl.lastReport();
    EXPECT_EQ(r.check, Check::TaskRank);
    EXPECT_STREQ(r.what, "K = [J_g; J_ob] (eq. 21)");
    EXPECT_EQ(r.expected, 6);
    EXPECT_EQ(r.received, 5);
    EXPECT_LT(r.value, 1e-9);
    EXPECT_TRUE(allNaN(ctl.tau()));
    EXPECT_TRUE(allNaN(ctl.aDes()));
    expectMatches(describe(r), R"(rank 2k = 6 .*smallest pivot .*singular configuration)");
    try {
      ctl.step(q, v, ref);
      ADD_FAILURE() << "step did not throw at the singularity";
    } catch (const SingularConfiguration& e) {
      EXPECT_EQ(std::string(e.what()), describe(ctl.lastReport()));
    }
  }
  ModelFreeController mf(s);
  EXPECT_EQ(mf.tryStep(q, v, ref, v), Status::Singular) << describe(mf.lastReport());
  EXPECT_EQ(mf.lastReport().check, Check::TaskRank);
  EXPECT_TRUE(allNaN(mf.tau()));
  EXPECT_THROW(mf.step(q, v, ref, v), SingularConfiguration);
}

// Once flagged, a configuration closer to the singularity stays flagged; far away it is Ok; and
// whatever is Ok satisfies the closure constraint. On both routes.
TEST(Status, DetectionIsMonotoneInTheDistanceToTheSingularity) {
  const SystemModel s = singularSystem();
  const Eigen::VectorXd q_sing = singularQ(), d = direction(), v = Eigen::VectorXd::Zero(6);
  const ObjectReference ref = holdReference(s, q_sing);
  for (int variant = 0; variant < 6; ++variant) {
    const Route route = variant < 3 ? Route::Structured : Route::Paper;
    SCOPED_TRACE(std::string(variant % 3 == 0   ? "torque cost"
                             : variant % 3 == 1 ? "contact-force cost"
                                                : "model-free") +
                 ", " + toString(route) + " route");
    ControllerSettings settings;
    settings.cost = variant % 3 == 1 ? CostKind::ContactForce : CostKind::Torque;
    settings.route = route;
    Controller ctl(s, settings);
    ModelFreeSettings mf_settings;
    mf_settings.controller.route = route;
    ModelFreeController mf(s, mf_settings);
    bool flagged = false;
    int n_ok = 0, n_flagged = 0;
    for (double e = -1; e >= -15; e -= 0.25) {
      const double eps = std::pow(10.0, e);
      const Eigen::VectorXd q = q_sing + eps * d;
      const Status st = variant % 3 < 2 ? ctl.tryStep(q, v, ref) : mf.tryStep(q, v, ref, v);
      const StepReport& r = variant % 3 < 2 ? ctl.lastReport() : mf.lastReport();
      if (flagged) {
        EXPECT_NE(st, Status::Ok) << "eps = " << eps << ": flagged farther away, Ok here";
      }
      if (st == Status::Ok) {
        ++n_ok;
        const Eigen::VectorXd& tau = variant % 3 < 2 ? ctl.tau() : mf.tau();
        EXPECT_TRUE(tau.allFinite()) << "eps = " << eps;
        // What is Ok satisfies what it claims: J_g a_des + Jdot_g v = 0 (eq. (6) differentiated).
        const Workspace& ws = variant % 3 < 2 ? ctl.workspace() : mf.base().workspace();
        const Eigen::VectorXd& a = variant % 3 < 2 ? ctl.aDes() : mf.aDes();
        const GraspJacobian& gj = ws.grasp_jacobian;
        const Eigen::VectorXd closure = gj.J_g * a + gj.Jdot_g_v;
        const double scale =
            gj.J_g.cwiseAbs().rowwise().sum().maxCoeff() * a.cwiseAbs().maxCoeff() +
            gj.Jdot_g_v.cwiseAbs().maxCoeff();
        EXPECT_LE(closure.cwiseAbs().maxCoeff(), 1e-6 * scale) << "eps = " << eps;
      } else {
        ++n_flagged;
        flagged = true;
        EXPECT_EQ(st, Status::Singular) << "eps = " << eps << ": " << describe(r);
      }
    }
    EXPECT_GT(n_ok, 0);
    EXPECT_GT(n_flagged, 0);
  }
}

// The closure check after a step: with a bound below rounding, every step is flagged, naming the
// residual and the smallest pivot.
TEST(Status, ClosureCheckFlagsAViolatedConstraint) {
  const Case c = planarPaperCase();
  ControllerSettings settings;
  settings.closure_tolerance = 1e-300;
  Controller ctl(c.system, settings);
  const Scenario sc = makeScenario(c, 1);
  EXPECT_EQ(ctl.tryStep(sc.q, sc.v, sc.reference), Status::Singular);
  const StepReport& r = ctl.lastReport();
  EXPECT_EQ(r.check, Check::Closure);
  EXPECT_GT(r.value, r.bound);
  EXPECT_GT(r.pivot, 0.0);
  EXPECT_TRUE(allNaN(ctl.tau()));
  expectMatches(describe(r), R"(^closure: .*J_g a \+ Jdot_g v = 0.*smallest pivot)");
  EXPECT_THROW(ctl.step(sc.q, sc.v, sc.reference), SingularConfiguration);
  settings.closure_tolerance = 0.0;
  EXPECT_THROW(Controller(c.system, settings), InvalidArgument);
}

TEST(Status, ThrowingLayerMapsTheStatus) {
  StepReport r;
  EXPECT_NO_THROW(throwIfFailed(r));
  r.status = Status::InvalidInput;
  r.check = Check::Size;
  r.what = "q";
  r.expected_words = "model.nq";
  r.expected = 6;
  r.received = 5;
  EXPECT_THROW(throwIfFailed(r), InvalidArgument);
  r.status = Status::Singular;
  r.check = Check::GraspJacobianRank;
  EXPECT_THROW(throwIfFailed(r), SingularConfiguration);
  r.status = Status::NonFinite;
  r.check = Check::NonFiniteResult;
  r.what = "tau";
  EXPECT_THROW(throwIfFailed(r), SingularConfiguration);
  EXPECT_STREQ(toString(Status::Singular), "Singular");
}

}  // namespace
}  // namespace bimanual::testing
