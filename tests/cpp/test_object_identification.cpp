// Online identification of the held object (object_identification.hpp) on constructed data with
// known answers, and Controller::setObject:
// - the regressor against the object's Newton-Euler equation written here (a second route);
// - the grasp wrenches of a Controller step (its virtual force sensor, eqs. (12), (2)) equal
//   Y pi of the true object moving as ObjectMotion says, at rest and in motion;
// - ObjectMotion against finite differences of the frame's pose along q(t);
// - noise-free exact recovery of the 10 parameters; with Gaussian noise of known std, errors
//   within the posterior's bounds over seeds; a pure translation does not reveal the CoM along
//   gravity (nor any inertia), and the report says so;
// - the consistent projection (pseudo-inertia PSD) and its identity on consistent input;
// - setObject(B) equals a fresh controller built with B; setObject, update, compute allocate
//   nothing; bad inputs are refused by name.
// This executable links the allocation counter (alloc_counter.cpp).
#include "alloc_counter.hpp"
#include "test_helpers.hpp"

#include <cmath>
#include <limits>
#include <random>

namespace bimanual::testing {
namespace {

using Matrix10d = Eigen::Matrix<double, 10, 10>;
const Eigen::Vector3d kGravity(0, 0, -9.81);
volatile double g_sink_model = 0;

/// Allocations plus frees while alive.
class AllocationCounter {
 public:
  AllocationCounter() { alloc_counter::start(); }
  ~AllocationCounter() { alloc_counter::stop(); }
  long stop() {
    alloc_counter::stop();
    return alloc_counter::allocations() + alloc_counter::frees();
  }
};

Eigen::Matrix3d skew(const Eigen::Vector3d& x) {
  Eigen::Matrix3d S;
  S << 0, -x.z(), x.y(), x.z(), 0, -x.x(), -x.y(), x.x(), 0;
  return S;
}

/// A rigid body written out here: mass, CoM c and inertia about the CoM I_c, both in the
/// reference frame's axes.
struct Body {
  double m;
  Eigen::Vector3d c;
  Eigen::Matrix3d I_c;
};

/// Its parameters, from the definition: (m, m c, entries of I_c + m (|c|^2 1 - c c^T)).
InertialParameters parametersOf(const Body& b) {
  const Eigen::Matrix3d I = b.I_c + b.m * (b.c.squaredNorm() * Eigen::Matrix3d::Identity() -
                                           b.c * b.c.transpose());
  InertialParameters pi;
  pi << b.m, b.m * b.c, I(0, 0), I(0, 1), I(1, 1), I(0, 2), I(1, 2), I(2, 2);
  return pi;
}

/// The wrench applied on the body (besides gravity) at the reference origin, reference axes:
/// Newton-Euler at the CoM in world axes, then moved to the origin.
Vector6d newtonEuler(const Body& b, const ObjectMotionState& s, const Eigen::Vector3d& g) {
  const Eigen::Vector3d r = s.R * b.c;
  const Eigen::Matrix3d Iw = s.R * b.I_c * s.R.transpose();
  const Eigen::Vector3d a_c = s.a_lin + s.alpha.cross(r) + s.omega.cross(s.omega.cross(r));
  const Eigen::Vector3d f = b.m * (a_c - g);
  const Eigen::Vector3d n = Iw * s.alpha + s.omega.cross(Iw * s.omega) + r.cross(f);
  Vector6d w;
  w << s.R.transpose() * f, s.R.transpose() * n;
  return w;
}

/// A box-like body: principal moments of a 0.4 x 0.3 x 0.2 m box of mass m, turned, off-centre.
Body trueBody() {
  const double m = 2.5;
  const Eigen::Vector3d d(0.4, 0.3, 0.2);
  Eigen::Vector3d moments(d.y() * d.y() + d.z() * d.z(), d.x() * d.x() + d.z() * d.z(),
                          d.x() * d.x() + d.y() * d.y());
  moments *= m / 12.0;
  const Eigen::Matrix3d Q = rotationExp({0.3, -0.2, 0.5});
  return {m, Eigen::Vector3d(0.05, -0.03, 0.08), Q * moments.asDiagonal() * Q.transpose()};
}

/// A prior off the truth: 2 kg, CoM at the reference origin, a cube's inertia.
ObjectModel priorObject() {
  ObjectModel o;
  o.mass = 2.0;
  o.inertia = 0.02 * Eigen::Matrix3d::Identity();
  o.grasp_a = Eigen::Matrix4d::Identity();
  o.grasp_a.topRightCorner<3, 1>() << 0, 0.2, 0;
  o.grasp_b = Eigen::Matrix4d::Identity();
  o.grasp_b.topRightCorner<3, 1>() << 0, -0.2, 0;
  o.grasp_b.topLeftCorner<3, 3>() = rotationExp({M_PI, 0, 0});
  return o;
}

/// An exciting motion: rotations about z then x (world R = Rz(t1) Rx(t2)) and translations
/// along all three axes, with its analytic derivatives.
ObjectMotionState excitingMotion(double t) {
  const double t1 = 0.9 * std::sin(1.3 * t), t1d = 0.9 * 1.3 * std::cos(1.3 * t),
               t1dd = -0.9 * 1.69 * std::sin(1.3 * t);
  const double t2 = 0.7 * std::sin(0.8 * t + 0.4), t2d = 0.7 * 0.8 * std::cos(0.8 * t + 0.4),
               t2dd = -0.7 * 0.64 * std::sin(0.8 * t + 0.4);
  const Eigen::Vector3d u1 = Eigen::Vector3d::UnitZ(), u2 = Eigen::Vector3d::UnitX();
  const Eigen::Matrix3d R1 = rotationExp(t1 * u1), R2 = rotationExp(t2 * u2);
  ObjectMotionState s;
  s.R = R1 * R2;
  const Eigen::Vector3d w1 = t1d * u1, axis2 = R1 * u2;
  s.omega = w1 + t2d * axis2;
  s.alpha = t1dd * u1 + t2dd * axis2 + w1.cross(t2d * axis2);
  const Eigen::Vector3d A(0.2, 0.15, 0.1), f(0.9, 1.7, 2.1), ph(0.0, 1.0, 0.3);
  for (int i = 0; i < 3; ++i) {
    s.p[i] = A[i] * std::sin(f[i] * t + ph[i]);
    s.v_lin[i] = A[i] * f[i] * std::cos(f[i] * t + ph[i]);
    s.a_lin[i] = -A[i] * f[i] * f[i] * std::sin(f[i] * t + ph[i]);
  }
  return s;
}

/// A pure translation with gravity along z: vertical oscillation and a constant horizontal
/// velocity, no rotation (R fixed). a - g stays along z.
ObjectMotionState pureTranslation(double t) {
  ObjectMotionState s;
  s.R = rotationExp({0.0, 0.0, 0.3});  // turned about the vertical: a - g still along z
  s.p << 0.3 * t, -0.1 * t, 0.1 * std::sin(2.0 * t);
  s.v_lin << 0.3, -0.1, 0.2 * std::cos(2.0 * t);
  s.a_lin << 0, 0, -0.4 * std::sin(2.0 * t);
  return s;
}

// --- conversions, regressor, wrench ------------------------------------------------------------

TEST(ObjectIdentification, ParametersFromObjectMatchDefinition) {
  const Body b = trueBody();
  // The object whose CoM frame has the reference frame's axes: reference = translation(c).
  ObjectModel obj = priorObject();
  obj.mass = b.m;
  obj.inertia = b.I_c;
  Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
  T.topRightCorner<3, 1>() = -b.c;  // the reference origin sits at -c in the CoM frame
  expectClose(parametersFromObject(obj, T), parametersOf(b), 1e-15, "pi of a translated frame");
  // A rotated reference frame: the inertia turns with it, c = R_r^T (-t_r).
  const Eigen::Matrix3d Rr = rotationExp({0.4, 0.1, -0.7});
  T.topLeftCorner<3, 3>() = Rr;
  const Body turned{b.m, Rr.transpose() * b.c, Rr.transpose() * b.I_c * Rr};
  expectClose(parametersFromObject(obj, T), parametersOf(turned), 1e-15, "pi of a turned frame");
  // The CoM frame itself: no first moment, the inertia about the CoM.
  const InertialParameters pi0 = parametersFromObject(obj);
  expectClose(pi0.segment<3>(1), Eigen::Vector3d::Zero(), 0.0, "m c in the CoM frame");
  // Back: the CoM frame is the reference frame moved by c, grasps moved with it.
  const ObjectModel ref = priorObject();
  const ObjectModel back = objectFromParameters(parametersOf(b), ref);
  EXPECT_DOUBLE_EQ(back.mass, b.m);
  expectClose(back.inertia, b.I_c, 1e-15, "inertia about the CoM (parallel axis)");
  expectClose(back.grasp_a.topRightCorner<3, 1>(), ref.grasp_a.topRightCorner<3, 1>() - b.c,
              1e-15, "grasp_a' = translation(-c) grasp_a");
  expectClose(back.grasp_b.topLeftCorner<3, 3>(), ref.grasp_b.topLeftCorner<3, 3>(), 0.0,
              "grasp_b's axes unchanged");
  // And the parameters of `back` in the reference frame (at -(-c) = +c... in back's CoM frame
  // the reference origin is at -c) are the ones we started from.
  Eigen::Matrix4d ref_in_back = Eigen::Matrix4d::Identity();
  ref_in_back.topRightCorner<3, 1>() = -b.c;
  expectClose(parametersFromObject(back, ref_in_back), parametersOf(b), 1e-15, "round trip");
}

TEST(ObjectIdentification, RegressorIsNewtonEuler) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  auto vec = [&]() { return Eigen::Vector3d(u(rng), u(rng), u(rng)); };
  for (int trial = 0; trial < 50; ++trial) {
    Body b = trueBody();
    b.m = 0.5 + std::abs(u(rng)) * 3.0;
    b.c = 0.2 * vec();
    const Eigen::Matrix3d Q = rotationExp(vec());
    b.I_c = Q * Eigen::Vector3d(0.05, 0.04, 0.07).asDiagonal() * Q.transpose();
    ObjectMotionState s;
    s.R = rotationExp(2.0 * vec());
    s.p = vec();
    s.v_lin = vec();
    s.omega = 2.0 * vec();
    s.a_lin = 3.0 * vec();
    s.alpha = 3.0 * vec();
    ObjectRegressorMatrix Y;
    objectRegressor(s, kGravity, Y);
    const Vector6d w = newtonEuler(b, s, kGravity);
    expectClose(Y * parametersOf(b), w, 1e-12 * (1.0 + w.cwiseAbs().maxCoeff()),
                "Y pi vs Newton-Euler, trial " + std::to_string(trial));
  }
}

// The regressor against the time derivative of the momentum: w = d/dt (R^T-free world momentum)
// minus the weight, by central differences along the exciting motion.
TEST(ObjectIdentification, RegressorIsMomentumRate) {
  const Body b = trueBody();
  const double eps = 1e-5;
  for (double t : {0.1, 0.7, 1.9}) {
    // World linear momentum m v_c and angular momentum about the world origin.
    auto momentum = [&](double tt) {
      const ObjectMotionState s = excitingMotion(tt);
      const Eigen::Vector3d r = s.R * b.c, p_c = s.p + r;
      const Eigen::Vector3d v_c = s.v_lin + s.omega.cross(r);
      const Eigen::Matrix3d Iw = s.R * b.I_c * s.R.transpose();
      Vector6d h;
      h << b.m * v_c, p_c.cross(b.m * v_c) + Iw * s.omega;
      return h;
    };
    const Vector6d rate = (momentum(t + eps) - momentum(t - eps)) / (2 * eps);
    const ObjectMotionState s = excitingMotion(t);
    // Applied wrench about the world origin = rate - weight (and its moment about the origin).
    const Eigen::Vector3d p_c = s.p + s.R * b.c;
    const Eigen::Vector3d f = rate.head<3>() - b.m * kGravity;
    const Eigen::Vector3d n_origin = rate.tail<3>() - p_c.cross(b.m * kGravity);
    // ... moved to the reference origin p, in its axes.
    Vector6d w;
    w << s.R.transpose() * f, s.R.transpose() * (n_origin - s.p.cross(f));
    ObjectRegressorMatrix Y;
    objectRegressor(s, kGravity, Y);
    expectClose(Y * parametersOf(b), w, fdTolerance(eps, w.cwiseAbs().maxCoeff()),
                "Y pi vs momentum rate at t = " + std::to_string(t));
  }
}

TEST(ObjectIdentification, WrenchOnObjectMovesMoments) {
  // Two known hand wrenches; the object feels their negatives, moved to p and turned.
  Vector6d la, lb;
  la << 1, -2, 3, 0.1, 0.2, -0.3;
  lb << -0.5, 4, 1, -0.2, 0.05, 0.4;
  const Eigen::Vector3d pa(0.3, 0.2, 1.0), pb(0.3, -0.2, 1.1), p(0.35, 0.0, 0.9);
  const Eigen::Matrix3d R = rotationExp({0.2, -0.4, 0.9});
  Vector6d w;
  objectWrenchOnObject(la, lb, pa, pb, R, p, w);
  const Eigen::Vector3d f = -(la.head<3>() + lb.head<3>());
  Eigen::Vector3d n = -(la.tail<3>() + lb.tail<3>());
  n -= skew(pa - p) * la.head<3>() + skew(pb - p) * lb.head<3>();
  expectClose(w.head<3>(), R.transpose() * f, 1e-15, "force");
  expectClose(w.tail<3>(), R.transpose() * n, 1e-15, "moment about p");
}

/// The controller's contact forces of one step equal Y pi of its own object moving with
/// a_des (ObjectMotion from hand a), at the object's CoM frame.
void checkVirtualSensor(const Case& c, const Eigen::VectorXd& v, const ObjectReference& ref,
                        const std::string& name) {
  SCOPED_TRACE(name);
  Controller ctrl(c.system);
  ctrl.step(c.q, v, ref);
  const ObjectModel& obj = c.system.object();
  ObjectMotion motion(c.system, inverseRigid(obj.grasp_a));
  const ObjectMotionState& s = motion.compute(c.q, v, ctrl.aDes());
  const Workspace& ws = ctrl.workspace();
  // The frame from hand a is the controller's object frame (from hand b) on a closed chain.
  expectClose(s.R, ws.grasp.R_o, 1e-9, "R from hand a vs R_o");
  Vector6d w;
  objectWrenchOnObject(ctrl.lambdaA(), ctrl.lambdaB(), ws.robot.p_a, ws.robot.p_b, s.R, s.p, w);
  ObjectRegressorMatrix Y;
  objectRegressor(s, c.system.gravity(), Y);
  const Vector6d Ypi = Y * parametersFromObject(obj);
  expectClose(w, Ypi, 1e-9 * (1.0 + Ypi.cwiseAbs().maxCoeff()), "hands' wrench vs Y pi");
}

TEST(ObjectIdentification, StaticHoldGivesYPi) {
  BIMANUAL_REQUIRE_BAXTER();
  for (const Case& c : baxterCases(2)) {
    const Eigen::VectorXd v = Eigen::VectorXd::Zero(c.system.nv());
    checkVirtualSensor(c, v, holdReference(c.system, c.q), c.name + " static hold");
  }
}

TEST(ObjectIdentification, ControllerForcesInMotionGiveYPi) {
  BIMANUAL_REQUIRE_BAXTER();
  for (const Case& c : baxterCases(2)) {
    const Scenario sc = makeScenario(c, 3);
    Case at = c;
    at.q = sc.q;
    checkVirtualSensor(at, sc.v, sc.reference, c.name + " moving");
  }
}

TEST(ObjectIdentification, ObjectMotionMatchesFiniteDifferences) {
  BIMANUAL_REQUIRE_BAXTER();
  const Case c = baxterCases(0).front();
  const int nv = c.system.nv();
  ASSERT_EQ(c.system.nq(), nv);  // revolute joints: q(t) = q0 + t v0 + t^2 / 2 a0
  std::mt19937 rng(3);
  std::normal_distribution<double> n(0.0, 1.0);
  Eigen::VectorXd v0(nv), a0(nv);
  for (int i = 0; i < nv; ++i) v0[i] = 0.5 * n(rng), a0[i] = n(rng);
  // A reference frame off hand a: the object's CoM frame.
  ObjectMotion motion(c.system, inverseRigid(c.system.object().grasp_a));
  const double eps = 1e-5;
  auto at = [&](double t, Eigen::Matrix4d& T, Vector6d& vel) {
    const Eigen::VectorXd q = c.q + t * v0 + 0.5 * t * t * a0, v = v0 + t * a0;
    const ObjectMotionState& s = motion.compute(q, v, a0);
    T.setIdentity();
    T.topLeftCorner<3, 3>() = s.R;
    T.topRightCorner<3, 1>() = s.p;
    vel << s.v_lin, s.omega;
  };
  Eigen::Matrix4d Tp, Tm, T0;
  Vector6d vp, vm, v_0;
  at(eps, Tp, vp);
  at(-eps, Tm, vm);
  at(0.0, T0, v_0);
  const ObjectMotionState s = motion.state();
  const Vector6d fd_vel = poseDifference(Tp, Tm) / (2 * eps);
  expectClose(v_0, fd_vel, fdTolerance(eps, v_0.cwiseAbs().maxCoeff()), "velocity vs FD");
  Vector6d acc;
  acc << s.a_lin, s.alpha;
  const Vector6d fd_acc = (vp - vm) / (2 * eps);
  expectClose(acc, fd_acc, fdTolerance(eps, acc.cwiseAbs().maxCoeff()),
              "classical acceleration vs FD");
  // The frame is the system's object frame (from hand b) at q: the chain is closed at c.q.
  const auto hands = c.system.handPoses(c.q);
  const Eigen::Matrix4d T_from_b = hands.second * inverseRigid(c.system.object().grasp_b);
  expectClose(T0, T_from_b, 1e-9, "pose from hand a vs from hand b");
}

// --- the identifier ----------------------------------------------------------------------------

ObjectIdentifierSettings weakPrior() {
  ObjectIdentifierSettings s;
  s.prior_mass_std = s.prior_com_std = s.prior_inertia_std = 1e6;  // information 1e-12
  return s;
}

void feed(ObjectIdentifier& id, ObjectMotionState (*motion)(double), const Body& b, int n,
          double dt, std::mt19937* rng = nullptr, double sf = 0, double sm = 0) {
  std::normal_distribution<double> noise(0.0, 1.0);
  ObjectRegressorMatrix Y;
  for (int i = 0; i < n; ++i) {
    const ObjectMotionState s = motion(i * dt);
    objectRegressor(s, kGravity, Y);
    Vector6d w = newtonEuler(b, s, kGravity);
    if (rng)
      for (int j = 0; j < 6; ++j) w[j] += (j < 3 ? sf : sm) * noise(*rng);
    id.update(Y, w);
  }
}

TEST(ObjectIdentification, NoiseFreeRecoversAllParameters) {
  const Body b = trueBody();
  ObjectIdentifier id(priorObject(), weakPrior());
  feed(id, excitingMotion, b, 400, 0.05);
  const InertialParameters truth = parametersOf(b);
  const InertialParameters err = (id.estimate() - truth).cwiseQuotient(truth.cwiseAbs());
  EXPECT_LT(err.cwiseAbs().maxCoeff(), 1e-9) << "relative errors " << err.transpose();
  const IdentificationReport& r = id.excitation();
  EXPECT_GT(r.information_eigenvalues.minCoeff(), 1.0) << "every direction excited";
  for (int i = 0; i < 10; ++i) EXPECT_TRUE(r.parameter_identified[i]) << inertialParameterName(i);
  // The truth is consistent: the projection leaves it, and the model is the true body.
  const ObjectModel model = id.objectModel();
  EXPECT_NEAR(model.mass, b.m, 1e-9 * b.m);
  expectClose(model.inertia, b.I_c, 1e-9, "inertia about the CoM");
  expectClose(model.grasp_a.topRightCorner<3, 1>(),
              priorObject().grasp_a.topRightCorner<3, 1>() - b.c, 1e-9, "grasp_a moved by -c");
  // The same motion with the default prior: the prior's pull is at most a few of its stds
  // scaled by the information ratio, far below the noise-free data's.
  ObjectIdentifier dflt(priorObject());
  feed(dflt, excitingMotion, b, 400, 0.05);
  EXPECT_LT((dflt.estimate() - truth).cwiseAbs().maxCoeff(), 1e-3);
}

TEST(ObjectIdentification, NoisyErrorsWithinPosteriorBounds) {
  // w = Y pi + noise of std (sf, sm) per axis, the identifier told the same stds. With beta = 1
  // and a negligible prior the error pi_hat - pi is Gaussian with covariance Lambda^-1 (linear
  // least squares, known noise), so e_i / std_i ~ N(0, 1) and e^T Lambda e ~ chi^2(10).
  // Bounds, over 20 seeds x 10 parameters: every |e_i| < 4 std_i (probability of a miss
  // 200 x 6.3e-5 = 1.3 %), at most 2 of the 200 beyond 3 std_i (expected 0.54), each chi^2 below
  // its 99.99 % quantile 35.56, and the mean chi^2 within 10 +- 3.2 (its std is sqrt(20 / 20) = 1;
  // too small would mean an over-pessimistic covariance).
  const Body b = trueBody();
  const InertialParameters truth = parametersOf(b);
  const double sf = 0.5, sm = 0.05;
  ObjectIdentifierSettings s = weakPrior();
  s.force_noise = sf;
  s.moment_noise = sm;
  int beyond3 = 0;
  double chi2_sum = 0;
  const int seeds = 20;
  for (int seed = 0; seed < seeds; ++seed) {
    std::mt19937 rng(1000 + seed);
    ObjectIdentifier id(priorObject(), s);
    feed(id, excitingMotion, b, 300, 0.05, &rng, sf, sm);
    const InertialParameters e = id.estimate() - truth;
    const InertialParameters sd = id.parameterStd();
    for (int i = 0; i < 10; ++i) {
      EXPECT_LT(std::abs(e[i]), 4.0 * sd[i]) << "seed " << seed << ", " << inertialParameterName(i);
      if (std::abs(e[i]) > 3.0 * sd[i]) ++beyond3;
    }
    const double chi2 = e.dot(id.information() * e);
    EXPECT_LT(chi2, 35.56) << "seed " << seed;
    chi2_sum += chi2;
    // The posterior std is the square root of the covariance's diagonal.
    expectClose(sd, id.covariance().diagonal().cwiseSqrt(), 0.0, "std vs covariance");
  }
  EXPECT_LE(beyond3, 2);
  EXPECT_NEAR(chi2_sum / seeds, 10.0, 3.2);
}

TEST(ObjectIdentification, PureTranslationDoesNotRevealComAlongGravity) {
  const Body b = trueBody();
  const ObjectModel prior = priorObject();
  ObjectIdentifier id(prior);  // default prior and noise
  feed(id, pureTranslation, b, 400, 0.02);
  const IdentificationReport& r = id.excitation();
  EXPECT_TRUE(r.mass_identified);
  EXPECT_TRUE(r.com_identified[0]);
  EXPECT_TRUE(r.com_identified[1]);
  EXPECT_FALSE(r.com_identified[2]) << "a - g along z never reveals m c_z";
  for (int i = 0; i < 6; ++i) EXPECT_FALSE(r.inertia_identified[i]) << "no rotation";
  // Exactly: m c_z and the six inertia entries have no information from the data (D's rows are
  // zero), so 7 eigenvalues of D vanish and those parameters keep the prior's std and value.
  const double top = r.information_eigenvalues.maxCoeff();
  EXPECT_EQ((r.information_eigenvalues.array() < 1e-12 * top).count(), 7);
  EXPECT_DOUBLE_EQ(r.parameter_std[3], r.prior_std[3]);
  EXPECT_EQ(id.estimate()[3], 0.0) << "m c_z stays at the prior's 0";
  // The identified part is right: m, c_x, c_y from noise-free data, up to the prior's pull
  // |m0 - m| Lambda0 / Lambda ~ 0.5 / 38400 = 1.3e-5 kg.
  EXPECT_NEAR(id.estimate()[0], b.m, 1e-4);
  // The model: the identified mass and horizontal CoM, the prior's CoM height and inertia
  // entries (about the reference origin).
  const ObjectModel model = id.objectModel();
  EXPECT_NEAR(model.mass, b.m, 1e-4);
  const Eigen::Vector3d shift =
      prior.grasp_a.topRightCorner<3, 1>() - model.grasp_a.topRightCorner<3, 1>();  // = c
  EXPECT_NEAR(shift.x(), b.c.x(), 1e-5);
  EXPECT_NEAR(shift.y(), b.c.y(), 1e-5);
  EXPECT_EQ(shift.z(), 0.0);
}

TEST(ObjectIdentification, ForgettingDecaysTowardsThePrior) {
  const Body b = trueBody();
  ObjectIdentifierSettings s;
  s.forgetting = 0.9;
  ObjectIdentifier id(priorObject(), s);
  feed(id, excitingMotion, b, 200, 0.05);
  // After the data stop coming (updates with zero regressor, zero wrench), the information
  // relaxes to the prior's: Lambda -> Lambda0, the estimate -> pi0.
  const ObjectRegressorMatrix Y0 = ObjectRegressorMatrix::Zero();
  for (int i = 0; i < 800; ++i) id.update(Y0, Vector6d::Zero());
  expectClose(id.estimate(), id.priorParameters(), 1e-12, "estimate back at the prior");
  const Matrix10d Lambda0 = id.excitation().prior_std.array().square().inverse().matrix().asDiagonal();
  expectClose(id.information(), Lambda0, 1e-9 * Lambda0.maxCoeff(), "information back at prior");
  EXPECT_LT(id.informationMatrix().cwiseAbs().maxCoeff(), 1e-20);
}

// --- consistency -------------------------------------------------------------------------------

TEST(ObjectIdentification, PseudoInertiaIsPsdExactlyForBodies) {
  const InertialParameters pi = parametersOf(trueBody());
  const Eigen::Matrix4d J = pseudoInertia(pi);
  EXPECT_GT(Eigen::SelfAdjointEigenSolver<Eigen::Matrix4d>(J).eigenvalues().minCoeff(), 0.0);
  expectClose(parametersFromPseudoInertia(J), pi, 1e-15, "J round trip");
  // A "body" breaking the triangle inequality (I3 > I1 + I2) has an indefinite J.
  Body bad = trueBody();
  bad.I_c = Eigen::Vector3d(0.01, 0.01, 0.05).asDiagonal();
  EXPECT_LT(Eigen::SelfAdjointEigenSolver<Eigen::Matrix4d>(pseudoInertia(parametersOf(bad)))
                .eigenvalues()
                .minCoeff(),
            0.0);
  EXPECT_FALSE(isConsistent(parametersOf(bad)));
}

TEST(ObjectIdentification, ProjectionIsConsistentAndIdentityOnConsistent) {
  const ConsistencySettings cs;
  // Identity, bit for bit, on consistent parameters.
  const InertialParameters good = parametersOf(trueBody());
  ASSERT_TRUE(isConsistent(good, cs));
  const InertialParameters same = consistentParameters(good, cs);
  EXPECT_TRUE((same.array() == good.array()).all());
  // Inconsistent inputs: random perturbations, a negative mass, a triangle violation.
  std::mt19937 rng(11);
  std::normal_distribution<double> n(0.0, 1.0);
  int inconsistent = 0;
  for (int trial = 0; trial < 200; ++trial) {
    InertialParameters pi = good;
    for (int i = 0; i < 10; ++i) pi[i] += (i == 0 ? 2.0 : 0.2) * n(rng);
    if (trial % 10 == 0) pi[0] = -std::abs(pi[0]);
    if (isConsistent(pi, cs)) continue;
    ++inconsistent;
    const InertialParameters p = consistentParameters(pi, cs);
    const double lmin =
        Eigen::SelfAdjointEigenSolver<Eigen::Matrix4d>(pseudoInertia(p)).eigenvalues().minCoeff();
    EXPECT_GE(lmin, cs.epsilon - 1e-14) << "trial " << trial;
    EXPECT_GE(p[0], cs.min_mass) << "trial " << trial;
    // A physical body: the ObjectModel accepts it.
    EXPECT_NO_THROW(objectFromParameters(p, priorObject())) << "trial " << trial;
    // Projecting again changes (next to) nothing.
    expectClose(consistentParameters(p, cs), p, 1e-12, "projection of a projection");
  }
  EXPECT_GT(inconsistent, 50) << "the test saw inconsistent inputs";
  // The nearest PSD J in Frobenius: clipping a single negative eigenvalue of a J moves it by
  // exactly that eigenvalue (minus epsilon) along its eigenvector.
  Body bad = trueBody();
  bad.I_c = Eigen::Vector3d(0.01, 0.01, 0.05).asDiagonal();
  const InertialParameters pb = parametersOf(bad);
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix4d> e(pseudoInertia(pb));
  const Eigen::Matrix4d moved = pseudoInertia(consistentParameters(pb, cs)) - pseudoInertia(pb);
  EXPECT_NEAR(moved.norm(), cs.epsilon - e.eigenvalues()[0], 1e-12);
}

// --- setObject -----------------------------------------------------------------------------------

/// B: the object of `s` with another mass and inertia and its CoM moved by c (grasps follow).
ObjectModel otherObject(const ObjectModel& a) {
  ObjectModel b = a;
  b.mass = a.mass * 1.4;
  const Eigen::Matrix3d Q = rotationExp({0.1, 0.3, -0.2});
  b.inertia = Q * Eigen::Vector3d(0.03, 0.05, 0.06).asDiagonal() * Q.transpose();
  const Eigen::Vector3d c(0.03, -0.02, 0.05);
  b.grasp_a.topRightCorner<3, 1>() -= c;
  b.grasp_b.topRightCorner<3, 1>() -= c;
  return b;
}

void checkSetObject(const Case& c, const ControllerSettings& settings, const std::string& name) {
  SCOPED_TRACE(name);
  const ObjectModel B = otherObject(c.system.object());
  SystemModel sB = c.system;
  sB.setObject(B);
  Controller fresh(sB, settings), changed(c.system, settings);
  const Scenario sc = makeScenario(c, 2);
  changed.step(sc.q, sc.v, sc.reference);  // with the old object
  changed.setObject(B);
  EXPECT_THROW(changed.computeTorque(changed.aDes()), CallOrderError)
      << "terms of the old object are not reused";
  changed.step(sc.q, sc.v, sc.reference);
  fresh.step(sc.q, sc.v, sc.reference);
  expectClose(changed.tau(), fresh.tau(), 1e-12 * (1.0 + fresh.tau().cwiseAbs().maxCoeff()), "tau");
  expectClose(changed.lambda(), fresh.lambda(), 1e-12 * (1.0 + fresh.lambda().cwiseAbs().maxCoeff()),
              "lambda");
  expectClose(changed.aDes(), fresh.aDes(), 1e-12 * (1.0 + fresh.aDes().cwiseAbs().maxCoeff()),
              "a_des");
  EXPECT_EQ(changed.system().object().mass, B.mass);
  expectClose(changed.internalForceFrame().e, fresh.internalForceFrame().e, 0.0, "if axes");
  if (settings.squeeze_des.size() > 0)
    expectClose(changed.internalForces(), fresh.internalForces(), 1e-9, "internal forces");
}

TEST(ObjectIdentification, SetObjectEqualsFreshController) {
  for (const Case& c : planarCases()) {
    checkSetObject(c, {}, c.name + " default");
    ControllerSettings paper;
    paper.route = Route::Paper;
    checkSetObject(c, paper, c.name + " paper's route");
    ControllerSettings squeeze;
    squeeze.squeeze_des = Eigen::VectorXd::Constant(1, 20.0);
    checkSetObject(c, squeeze, c.name + " squeeze setpoint");
  }
  if (!baxterAvailable()) return;
  for (const Case& c : baxterCases(1)) {
    checkSetObject(c, {}, c.name + " default");
    ControllerSettings squeeze;
    squeeze.squeeze_des = Eigen::VectorXd::Constant(1, 20.0);
    squeeze.cost = CostKind::ContactForce;
    checkSetObject(c, squeeze, c.name + " contact-force cost, squeeze setpoint");
  }
}

TEST(ObjectIdentification, SetObjectRefusesBadModelsAndKeepsTheOld) {
  const Case c = planarPaperCase();
  Controller ctrl(c.system);
  ObjectModel bad = c.system.object();
  bad.mass = -1.0;
  try {
    ctrl.setObject(bad);
    FAIL() << "a negative mass was accepted";
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("object.mass"), std::string::npos) << e.what();
  }
  bad = c.system.object();
  bad.inertia(0, 1) = 5.0;  // not symmetric
  EXPECT_THROW(ctrl.setObject(bad), InvalidArgument);
  EXPECT_EQ(ctrl.system().object().mass, c.system.object().mass);
  // Coinciding grasp points with a squeeze setpoint: no internal-force axes.
  ControllerSettings squeeze;
  squeeze.squeeze_des = Eigen::VectorXd::Constant(1, 5.0);
  Controller sq(c.system, squeeze);
  ObjectModel same = c.system.object();
  same.grasp_b = same.grasp_a;
  EXPECT_THROW(sq.setObject(same), InvalidArgument);
  EXPECT_TRUE(sq.system().object().grasp_b.isApprox(c.system.object().grasp_b));
}

TEST(ObjectIdentification, ModelFreeControllerUnaffected) {
  // The model-free controller keeps its rough object: built from the same system, its step is
  // the same before and after a Controller elsewhere changed its own copy's object.
  const Case c = planarPaperCase();
  ModelFreeController mf(c.system);
  const Scenario sc = makeScenario(c, 1);
  const Eigen::VectorXd a0 = Eigen::VectorXd::Zero(c.system.nv());
  const Eigen::VectorXd tau1 = mf.step(sc.q, sc.v, sc.reference, a0);
  Controller ctrl(c.system);
  ctrl.setObject(otherObject(c.system.object()));
  ModelFreeController mf2(c.system);
  const Eigen::VectorXd tau2 = mf2.step(sc.q, sc.v, sc.reference, a0);
  expectClose(tau1, tau2, 0.0, "model-free tau");
  EXPECT_EQ(c.system.object().mass, planarPaperCase().system.object().mass);
}

// --- real time -----------------------------------------------------------------------------------

TEST(ObjectIdentification, LoopAllocatesNothing) {
  const Body b = trueBody();
  ObjectIdentifier id(priorObject());
  ObjectRegressorMatrix Y;
  Vector6d w;
  objectRegressor(excitingMotion(0.0), kGravity, Y);
  w = newtonEuler(b, excitingMotion(0.0), kGravity);
  id.update(Y, w);  // warm-up
  const ObjectMotionState s = excitingMotion(0.3);
  const Vector6d wt = newtonEuler(b, s, kGravity);
  Vector6d la, lb;
  la << 1, 2, 3, 0.1, 0.2, 0.3;
  lb = -la;
  Y.setZero();
  ObjectRegressorMatrix Ybad = Y;
  Ybad(2, 3) = std::numeric_limits<double>::quiet_NaN();
  InertialParameters pc;
  ObjectModel model;
  long count = 0;
  bool ok_bad = true;
  {
    AllocationCounter counter;
    objectRegressor(s, kGravity, Y);
    objectWrenchOnObject(la, lb, s.p, s.p, s.R, s.p, w);
    id.update(Y, wt);
    ok_bad = id.tryUpdate(Ybad, wt);
    pc = id.consistentEstimate();
    model = id.objectModel();
    count = counter.stop();
  }
  EXPECT_EQ(count, 0) << "regressor, wrench, update, tryUpdate (failing), projection, model";
  EXPECT_FALSE(ok_bad);
  EXPECT_EQ(id.lastReport().check, Check::NonFiniteValue);
  {
    AllocationCounter counter;
    g_sink_model = model.mass + id.excitation().information_eigenvalues[0] + pc[0];
    count = counter.stop();
  }
  EXPECT_EQ(count, 0) << "excitation report";
}

TEST(ObjectIdentification, SetObjectAllocatesNothing) {
  for (const Case& c : planarCases()) {
    SCOPED_TRACE(c.name);
    ControllerSettings squeeze;
    squeeze.squeeze_des = Eigen::VectorXd::Constant(1, 10.0);
    for (const ControllerSettings& settings : {ControllerSettings{}, squeeze}) {
      Controller ctrl(c.system, settings);
      const Scenario sc = makeScenario(c, 1);
      ctrl.step(sc.q, sc.v, sc.reference);
      const ObjectModel B = otherObject(c.system.object());
      long count = 0;
      {
        AllocationCounter counter;
        ctrl.setObject(B);
        ctrl.step(sc.q, sc.v, sc.reference);
        count = counter.stop();
      }
      EXPECT_EQ(count, 0) << "setObject and the next step";
    }
  }
}

TEST(ObjectIdentification, ObjectMotionAllocatesNothing) {
  BIMANUAL_REQUIRE_BAXTER();
  const Case c = baxterCases(0).front();
  long count = 0;
  {
    AllocationCounter counter;  // the counter sees the construction's pinocchio::Data
    ObjectMotion built(c.system, Eigen::Matrix4d::Identity());
    count = counter.stop();
  }
  EXPECT_GT(count, 0);
  ObjectMotion motion(c.system, inverseRigid(c.system.object().grasp_a));
  const Eigen::VectorXd v = Eigen::VectorXd::Constant(c.system.nv(), 0.1);
  const Eigen::VectorXd a = Eigen::VectorXd::Constant(c.system.nv(), -0.2);
  motion.compute(c.q, v, a);  // warm-up
  {
    AllocationCounter counter;
    g_sink_model = motion.compute(c.q, v, a).a_lin[0];
    count = counter.stop();
  }
  EXPECT_EQ(count, 0);
}

// --- bad inputs ----------------------------------------------------------------------------------

template <typename F>
void expectMessage(F f, const std::string& needle) {
  try {
    f();
    ADD_FAILURE() << "no exception; expected one naming " << needle;
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
  }
}

TEST(ObjectIdentification, BadInputsNamed) {
  const ObjectModel prior = priorObject();
  auto with = [&](auto change) {
    ObjectIdentifierSettings s;
    change(s);
    return [s, prior]() { ObjectIdentifier id(prior, s); };
  };
  expectMessage(with([](auto& s) { s.forgetting = 0.0; }), "forgetting: expected a number in (0, 1]");
  expectMessage(with([](auto& s) { s.forgetting = 1.5; }), "forgetting");
  expectMessage(with([](auto& s) { s.forgetting = std::nan(""); }), "forgetting");
  expectMessage(with([](auto& s) { s.force_noise = -1.0; }), "force_noise: expected a number in (0");
  expectMessage(with([](auto& s) { s.moment_noise = 0.0; }), "moment_noise");
  expectMessage(with([](auto& s) { s.prior_com_std = -0.1; }), "prior_com_std");
  expectMessage(with([](auto& s) { s.identified_ratio = 1.0; }), "identified_ratio");
  expectMessage(with([](auto& s) { s.force_noise = 1e-200; }), "force_noise");  // 1/std^2 = inf
  ObjectModel bad = prior;
  bad.mass = 0.0;
  expectMessage([&]() { ObjectIdentifier id(bad); }, "prior: object.mass");

  ObjectIdentifier id(prior);
  ObjectRegressorMatrix Y = ObjectRegressorMatrix::Ones();
  Vector6d w = Vector6d::Ones();
  Y(4, 7) = std::numeric_limits<double>::infinity();
  expectMessage([&]() { id.update(Y, w); }, "Y: expected finite values, got inf at index (4, 7)");
  Y(4, 7) = 1.0;
  w[2] = std::nan("");
  expectMessage([&]() { id.update(Y, w); }, "w: expected finite values");
  EXPECT_EQ(id.samples(), 0) << "a refused sample changes nothing";
  expectClose(id.estimate(), id.priorParameters(), 0.0, "estimate untouched");

  Vector6d wr;
  const Eigen::VectorXd short_lambda = Eigen::VectorXd::Zero(3);
  expectMessage([&]() {
    objectWrenchOnObject(short_lambda, Vector6d::Zero(), Eigen::Vector3d::Zero(),
                         Eigen::Vector3d::Zero(), Eigen::Matrix3d::Identity(),
                         Eigen::Vector3d::Zero(), wr);
  }, "lambda_a: expected a vector of size 6");
  InertialParameters neg = parametersOf(trueBody());
  neg[0] = -1.0;
  expectMessage([&]() { objectFromParameters(neg, prior); }, "parameters: expected a positive mass");
  Body tri = trueBody();
  tri.I_c = Eigen::Vector3d(0.01, 0.01, 0.05).asDiagonal();
  expectMessage([&]() { objectFromParameters(parametersOf(tri), prior); }, "parameters");
  const Case planar = planarPaperCase();
  expectMessage([&]() { ObjectMotion m(planar.system, Eigen::Matrix4d::Identity()); },
                "system: the object's identification needs a spatial system");
  if (baxterAvailable()) {
    const Case c = baxterCases(0).front();
    Eigen::Matrix4d notRigid = Eigen::Matrix4d::Identity();
    notRigid(0, 0) = 2.0;
    expectMessage([&]() { ObjectMotion m(c.system, notRigid); }, "reference_in_grasp_a");
    ObjectMotion m(c.system, Eigen::Matrix4d::Identity());
    const Eigen::VectorXd v = Eigen::VectorXd::Zero(c.system.nv());
    expectMessage([&]() { m.compute(Eigen::VectorXd::Zero(3), v, v); }, "q: expected a vector of size");
    Eigen::VectorXd a = v;
    a[1] = std::nan("");
    expectMessage([&]() { m.compute(c.q, v, a); }, "a: expected finite values");
  }
}

}  // namespace
}  // namespace bimanual::testing
