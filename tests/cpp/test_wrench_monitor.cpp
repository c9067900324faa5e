// Wrench fusion and the residual monitor (wrench_monitor.hpp) on constructed data: chi-square
// functions against tabulated values and closed forms; the Kalman filter's bias removal,
// consistency (NEES and NIS within their chi-square bounds when the data follow the filter's own
// Q and R), coasting and its complementary-filter bandwidth; the monitor's false-alarm rate,
// isolation of sensor faults (offset, dropout, saturation), external wrenches and object changes.
#include "test_helpers.hpp"

#include <pinocchio/spatial/inertia.hpp>

#include <cmath>
#include <functional>
#include <random>

namespace bimanual::testing {
namespace {

template <typename E>
void expectThrowWith(const std::function<void()>& f, const std::string& text) {
  try {
    f();
    ADD_FAILURE() << "expected an exception whose message contains '" << text << "'";
  } catch (const E& e) {
    EXPECT_NE(std::string(e.what()).find(text), std::string::npos) << e.what();
  }
}

// --- chi-square -----------------------------------------------------------------------------------

// Tabulated quantiles (scipy.stats.chi2.ppf, which uses the Cephes routines: another code).
TEST(ChiSquare, TabulatedQuantiles) {
  struct Row { int dof; double p, x; };
  const Row rows[] = {{1, 0.95, 3.841458820694124},   {6, 0.999, 22.457744484825326},
                      {12, 0.99, 26.216967305535853}, {1, 0.5, 0.454936423119572},
                      {2, 0.05, 0.10258658877510107}, {10, 0.025, 3.246972780236841},
                      {30, 0.9, 40.2560237387118},    {3, 1e-6, 0.00024181048720124264}};
  for (const Row& r : rows) {
    EXPECT_NEAR(chiSquareQuantile(r.dof, r.p), r.x, 1e-12 * r.x) << "dof " << r.dof << " p " << r.p;
    EXPECT_NEAR(chiSquareCdf(r.dof, r.x), r.p, 1e-13) << "dof " << r.dof;
  }
  // The monitor's thresholds: chi2_6 and chi2_2 at alpha = 1e-7 (scipy chi2.isf).
  EXPECT_NEAR(chiSquareUpperQuantile(6, 1e-7), 43.337757113294245, 1e-11 * 43.3);
  EXPECT_NEAR(chiSquareUpperQuantile(2, 1e-7), 32.236191301916634, 1e-11 * 32.2);
}

// Closed forms: dof 2 has Q = exp(-x/2); dof 4 has Q = exp(-x/2)(1 + x/2); dof 1 has
// P = erf(sqrt(x/2)).
TEST(ChiSquare, ClosedForms) {
  for (double x : {1e-8, 0.01, 0.5, 1.0, 3.0, 10.0, 40.0, 200.0}) {
    EXPECT_NEAR(chiSquareSurvival(2, x), std::exp(-0.5 * x), 1e-14 * std::exp(-0.5 * x)) << x;
    const double q4 = std::exp(-0.5 * x) * (1 + 0.5 * x);
    EXPECT_NEAR(chiSquareSurvival(4, x), q4, 1e-13 * q4) << x;
    EXPECT_NEAR(chiSquareCdf(1, x), std::erf(std::sqrt(0.5 * x)), 1e-14) << x;
  }
  for (double q : {0.9, 0.5, 1e-3, 1e-7, 1e-12, 1e-30})
    EXPECT_NEAR(chiSquareUpperQuantile(2, q), -2 * std::log(q), 1e-13 * -2 * std::log(q)) << q;
}

// The quantile inverts the distribution function (residual of its defining equation), in both
// tails, for small and large dof.
TEST(ChiSquare, QuantileInvertsTheCdf) {
  for (int dof : {1, 2, 3, 5, 6, 12, 50, 400, 5000}) {
    for (double p : {1e-10, 1e-3, 0.1, 0.5, 0.9, 0.999}) {
      const double x = chiSquareQuantile(dof, p);
      // The prefactor e^-x x^a / Gamma(a) rounds at ~1e-16 a log a relative: dof in the hundreds
      // and thousands keep ~1e-12 of it.
      const double tol = (dof > 100 ? 1e-11 : 1e-12) * std::max(p, 1e-3);
      EXPECT_NEAR(chiSquareCdf(dof, x), p, tol) << dof << " " << p;
    }
    for (double q : {1e-14, 1e-7, 1e-3}) {
      const double x = chiSquareUpperQuantile(dof, q);
      EXPECT_NEAR(chiSquareSurvival(dof, x) / q, 1.0, 1e-10) << dof << " " << q;
    }
  }
  EXPECT_EQ(chiSquareCdf(3, 0.0), 0.0);
  EXPECT_EQ(chiSquareCdf(3, std::numeric_limits<double>::infinity()), 1.0);
}

TEST(ChiSquare, BadArguments) {
  expectThrowWith<InvalidArgument>([] { chiSquareQuantile(0, 0.5); }, "dof: expected an integer in [1, 1000000]");
  expectThrowWith<InvalidArgument>([] { chiSquareQuantile(3, 1.0); }, "p: expected a probability in (0, 1), got 1");
  expectThrowWith<InvalidArgument>([] { chiSquareQuantile(3, 0.0); }, "p: expected a probability");
  expectThrowWith<InvalidArgument>([] { chiSquareQuantile(3, std::nan("")); }, "p: expected");
  expectThrowWith<InvalidArgument>([] { chiSquareUpperQuantile(3, -1.0); }, "q: expected a probability");
  expectThrowWith<InvalidArgument>([] { chiSquareCdf(3, -1.0); }, "x: expected a number >= 0");
  expectThrowWith<InvalidArgument>([] { chiSquareCdf(3, std::nan("")); }, "x: expected a number >= 0");
}

// --- fusion ---------------------------------------------------------------------------------------

using Vec = Eigen::VectorXd;
using Mat = Eigen::MatrixXd;

Vec gaussian(std::mt19937& rng, const Vec& std) {
  std::normal_distribution<double> n01;
  Vec x(std.size());
  for (Eigen::Index i = 0; i < x.size(); ++i) x[i] = std[i] * n01(rng);
  return x;
}

Vec axes(int k, double f, double m) {
  Vec v(2 * k);
  for (int i = 0; i < 2; ++i)
    for (int r = 0; r < k; ++r) v[i * k + r] = (k == 6 ? r < 3 : r < 2) ? f : m;
  return v;
}

// A truth that is constant with steps; a model with the right increments and a bias (a wrong
// mass): the fused estimate loses the bias, and its error is smaller than the sensor's and the
// model's.
TEST(WrenchFusion, RemovesTheModelsBias) {
  WrenchFusionSettings s;
  s.k = 6;
  s.force_noise = 0.5;
  s.moment_noise = 0.05;
  s.q_abs_force = 0.02;
  s.q_abs_moment = 0.002;
  s.q_rel = 0.05;
  WrenchFusion fusion(s);
  const Vec sensor_std = axes(6, s.force_noise, s.moment_noise);
  Vec base(12);
  base << 1, -2, 9.8, 0.1, -0.2, 0.05, -1, 2, 9.8, -0.1, 0.2, -0.05;
  Vec bias(12);  // 0.3 kg too heavy: the weight's share of each hand
  bias.setZero();
  bias[2] = bias[8] = 0.3 * 9.81 / 2;
  bias[3] = 0.05;
  std::mt19937 rng(7);
  fusion.reset(base + bias, 4.0 * Mat::Identity(12, 12));
  const int steps = 20000;
  double sq_fused = 0, sq_sensor = 0, sq_model = 0;
  Vec mean_error = Vec::Zero(12);
  int counted = 0;
  for (int t = 0; t < steps; ++t) {
    Vec truth = base;
    if (t >= 5000) truth.segment<3>(0) += Eigen::Vector3d(5, 0, -3);   // steps
    if (t >= 12000) truth.segment<3>(6) += Eigen::Vector3d(-4, 2, 0);
    const Vec lambda_hat = truth + bias;
    const Vec y = truth + gaussian(rng, sensor_std);
    fusion.predict(lambda_hat);
    fusion.update(y, {true, true});
    if (t > 2000) {  // after the initial transient (a few filter time constants)
      const Vec e = fusion.state() - truth;
      mean_error += e;
      sq_fused += e.head<3>().squaredNorm();
      sq_sensor += (y - truth).head<3>().squaredNorm();
      sq_model += bias.head<3>().squaredNorm();
      ++counted;
    }
  }
  mean_error /= counted;
  const double rms_fused = std::sqrt(sq_fused / (3 * counted));
  const double rms_sensor = std::sqrt(sq_sensor / (3 * counted));
  const double rms_model = std::sqrt(sq_model / (3 * counted));
  // The bias is gone: |mean error| well under the bias (1.47 N) and under the sensor's noise.
  EXPECT_LT(std::abs(mean_error[2]), 0.1) << mean_error.transpose();
  EXPECT_LT(std::abs(mean_error[8]), 0.1) << mean_error.transpose();
  EXPECT_LT(std::abs(mean_error[3]), 0.01) << mean_error.transpose();
  EXPECT_LT(rms_fused, 0.5 * rms_sensor);
  EXPECT_LT(rms_fused, 0.5 * rms_model);
  // The truth follows the model's increments exactly: the error is the sensor noise through the
  // steady-state low-pass K / (1 - (1 - K) z^-1), variance K r / (2 - K) (P_post = K r also
  // carries the random walk the filter assumes).
  const FusionBandwidth b = fusion.bandwidth(true);
  const double expected = std::sqrt(b.gain * s.force_noise * s.force_noise / (2 - b.gain));
  EXPECT_NEAR(rms_fused, expected, 0.1 * expected);
  EXPECT_LT(rms_fused, std::sqrt(b.posterior_variance));
}

// Data generated with the filter's own Q and R: NEES averaged over independent runs and time
// lies within the two-sided 95 % chi-square bounds, and NIS too [Bar-Shalom 2001, sec. 5.4].
TEST(WrenchFusion, ConsistentOnItsOwnModel) {
  for (int k : {3, 6}) {
    SCOPED_TRACE("k = " + std::to_string(k));
    WrenchFusionSettings s;
    s.k = k;
    s.force_noise = 0.4;
    s.moment_noise = 0.03;
    s.q_abs_force = 0.05;
    s.q_abs_moment = 0.004;
    s.q_rel = 0.2;
    const int n = 2 * k;
    const Vec r_std = axes(k, s.force_noise, s.moment_noise);
    const Vec q_abs = axes(k, s.q_abs_force, s.q_abs_moment);
    const int runs = 40, steps = 400, stride = 20, skip = 100;
    std::mt19937 rng(1234 + k);
    std::normal_distribution<double> n01;
    double nees_sum = 0, nis_sum = 0;
    int nees_count = 0, nis_dof = 0;
    for (int run = 0; run < runs; ++run) {
      WrenchFusion fusion(s);
      const Mat P0 = Mat::Identity(n, n);
      Vec x = gaussian(rng, Vec::Ones(n));  // truth drawn from the prior
      fusion.reset(Vec::Zero(n), P0);
      Vec lambda_prev = Vec::Zero(n);
      bool first = true;
      for (int t = 0; t < steps; ++t) {
        Vec lambda_hat(n);
        for (int i = 0; i < n; ++i) lambda_hat[i] = 3.0 * std::sin(0.01 * t * (i + 1) + run);
        const Vec delta = first ? Vec::Zero(n) : Vec(lambda_hat - lambda_prev);
        Vec q_std(n);
        for (int i = 0; i < n; ++i)
          q_std[i] = std::sqrt(q_abs[i] * q_abs[i] + std::pow(s.q_rel * delta[i], 2));
        x += delta + gaussian(rng, q_std);
        lambda_prev = lambda_hat;
        first = false;
        fusion.predict(lambda_hat);
        // Sensor b drops out on a tenth of the steps: the filter's R stays its own.
        const std::array<bool, 2> valid{{true, t % 10 != 3}};
        const Vec y = x + gaussian(rng, r_std);
        fusion.update(y, valid);
        if (t >= skip) {
          nis_sum += fusion.nis();
          nis_dof += fusion.innovationDof();
        }
        if (t >= skip && t % stride == 0) {
          nees_sum += fusion.nees(x);
          ++nees_count;
        }
      }
    }
    const int nees_dof = nees_count * n;
    EXPECT_GT(nees_sum, chiSquareQuantile(nees_dof, 0.025));
    EXPECT_LT(nees_sum, chiSquareQuantile(nees_dof, 0.975));
    // NIS: the innovations of a consistent filter are white, the sum over all steps is chi2.
    EXPECT_GT(nis_sum, chiSquareQuantile(nis_dof, 0.025));
    EXPECT_LT(nis_sum, chiSquareQuantile(nis_dof, 0.975));
  }
}

// Without a valid sensor the estimate follows the model's increments and P grows by Q exactly;
// an invalid sensor's rows are not read (NaN allowed).
TEST(WrenchFusion, CoastsOnTheModel) {
  WrenchFusionSettings s;
  s.k = 3;
  WrenchFusion fusion(s);
  fusion.reset(Vec::Constant(6, 1.0), 0.5 * Mat::Identity(6, 6));
  Vec lambda(6);
  lambda << 1, 2, 3, 4, 5, 6;
  fusion.predict(lambda);
  const Vec x0 = fusion.state();
  const Mat P0 = fusion.covariance();
  const Vec lambda2 = lambda + Vec::LinSpaced(6, 0.1, 0.6);
  fusion.predict(lambda2);
  Vec y = Vec::Constant(6, std::nan(""));
  fusion.update(y, {false, false});
  expectClose(fusion.state(), x0 + (lambda2 - lambda), 1e-14, "x after coasting");
  expectClose(fusion.covariance(), P0 + fusion.processNoise(), 1e-14, "P after coasting");
  EXPECT_EQ(fusion.innovationDof(), 0);
  EXPECT_EQ(fusion.nis(), 0.0);
  Mat Q = Mat::Zero(6, 6);  // Q = diag(q_abs^2) + diag((q_rel delta)^2)
  const Vec q_abs = axes(3, s.q_abs_force, s.q_abs_moment);
  for (int i = 0; i < 6; ++i)
    Q(i, i) = q_abs[i] * q_abs[i] + std::pow(s.q_rel * (lambda2 - lambda)[i], 2);
  expectClose(fusion.processNoise(), Q, 1e-16, "Q");
  // Only sensor a: its rows move towards y, b's rows keep the prediction.
  y.head<3>() = fusion.state().head<3>() + Eigen::Vector3d(1, 1, 1);
  const Vec before = fusion.state();
  fusion.update(y, {true, false});
  EXPECT_TRUE(fusion.state().allFinite());
  EXPECT_EQ(fusion.innovationDof(), 3);
  EXPECT_GT(fusion.state()[0], before[0]);
  expectClose(fusion.innovation().tail<3>(), Vec::Zero(3), 0, "b's innovation");
}

// Constant Q and R: the gain converges to the complementary filter's K of fusionBandwidth, the
// two paths sum to one (y = lambda_hat gives x = y), and a sinusoid at the cutoff comes through
// at 1/sqrt(2).
TEST(WrenchFusion, ComplementaryFilterBandwidth) {
  WrenchFusionSettings s;
  s.k = 3;
  s.q_rel = 0;
  s.force_noise = 0.5;
  s.q_abs_force = 0.01;
  WrenchFusion fusion(s);
  const FusionBandwidth b = fusion.bandwidth(true);
  EXPECT_NEAR(b.gain, std::sqrt(1e-4 / 0.25), 0.02 * b.gain);  // K ~ sqrt(q / r)
  EXPECT_NEAR(b.posterior_variance, b.prior_variance - 1e-4, 1e-15);
  EXPECT_NEAR(b.time_constant, -s.period / std::log(1 - b.gain), 1e-15);
  fusion.reset(Vec::Zero(6), Mat::Identity(6, 6));
  for (int t = 0; t < 5000; ++t) {
    fusion.predict(Vec::Zero(6));
    fusion.update(Vec::Zero(6), {true, true});
  }
  EXPECT_NEAR(fusion.covariance()(0, 0), b.posterior_variance, 1e-12);
  // Complementary: a sensor that agrees with the model gives back that signal exactly.
  Vec signal(6);
  auto at = [&](int t) {
    for (int i = 0; i < 6; ++i) signal[i] = std::sin(0.37 * t + i) + 0.01 * t;
    return signal;
  };
  fusion.reset(at(0), Mat::Identity(6, 6));
  fusion.predict(at(0));
  for (int t = 1; t < 300; ++t) {
    fusion.predict(at(t));
    fusion.update(at(t), {true, true});
  }
  expectClose(fusion.state(), at(299), 1e-12, "x for y = lambda_hat");
  // The sensor's path at the cutoff: amplitude 1/sqrt(2) with a constant prediction.
  const double w = 2 * M_PI * b.cutoff_hz * s.period;
  fusion.reset(Vec::Zero(6), fusion.covariance());
  double peak = 0;
  for (int t = 0; t < 20000; ++t) {
    fusion.predict(Vec::Zero(6));
    fusion.update(Vec::Constant(6, std::sin(w * t)), {true, true});
    if (t > 10000) peak = std::max(peak, std::abs(fusion.state()[0]));
  }
  EXPECT_NEAR(peak, 1 / std::sqrt(2.0), 2e-3);
}

TEST(WrenchFusion, BadArguments) {
  WrenchFusionSettings s;
  s.k = 4;
  expectThrowWith<InvalidArgument>([&] { WrenchFusion f(s); }, "k: expected 3 (planar) or 6 (spatial), got 4");
  s.k = 6;
  s.force_noise = -1;
  expectThrowWith<InvalidArgument>([&] { WrenchFusion f(s); }, "force_noise: expected a finite positive number, got -1");
  s.force_noise = 1;
  s.q_rel = std::nan("");
  expectThrowWith<InvalidArgument>([&] { WrenchFusion f(s); }, "q_rel: expected a finite number >= 0");
  s.q_rel = 0.1;
  WrenchFusion f(s);
  expectThrowWith<CallOrderError>([&] { f.predict(Vec::Zero(12)); }, "before reset");
  expectThrowWith<InvalidArgument>([&] { f.reset(Vec::Zero(6), Mat::Identity(12, 12)); }, "x0: expected a vector of size 12");
  expectThrowWith<InvalidArgument>([&] { f.reset(Vec::Zero(12), -Mat::Identity(12, 12)); }, "P0: expected a positive definite");
  f.reset(Vec::Zero(12), Mat::Identity(12, 12));
  Vec y = Vec::Zero(12);
  y[8] = std::nan("");
  expectThrowWith<InvalidArgument>([&] { f.update(y, {true, true}); }, "y: expected finite values");
  f.update(y, {true, false});  // b's rows are not read
  expectThrowWith<InvalidArgument>([&] { f.nees(Vec::Zero(3)); }, "truth: expected a vector of size 12");
}

// --- monitor --------------------------------------------------------------------------------------

/// The object's wrench w = I a + v x* (I v) for the parameters pi (linear in pi), reference frame:
/// the hands' wrench on the object at motion (v, a), gravity included in a as an upward
/// acceleration. Written from the momentum (m v - h x w, I_o w + h x v), h = m c.
Eigen::Matrix<double, 6, 1> objectWrench(const Eigen::Matrix<double, 10, 1>& pi,
                                         const Eigen::Matrix<double, 6, 1>& v,
                                         const Eigen::Matrix<double, 6, 1>& a) {
  const double m = pi[0];
  const Eigen::Vector3d h = pi.segment<3>(1);
  Eigen::Matrix3d I;
  I << pi[4], pi[5], pi[7], pi[5], pi[6], pi[8], pi[7], pi[8], pi[9];
  const Eigen::Vector3d vl = v.head<3>(), w = v.tail<3>(), al = a.head<3>(), dw = a.tail<3>();
  const Eigen::Vector3d pl = m * vl - h.cross(w), pa = I * w + h.cross(vl);
  Eigen::Matrix<double, 6, 1> f;
  f.head<3>() = m * al - h.cross(dw) + w.cross(pl);
  f.tail<3>() = I * dw + h.cross(al) + w.cross(pa) + vl.cross(pl);
  return f;
}

/// Y with w = Y pi, column by column.
Eigen::Matrix<double, 6, 10> regressor(const Eigen::Matrix<double, 6, 1>& v,
                                       const Eigen::Matrix<double, 6, 1>& a) {
  Eigen::Matrix<double, 6, 10> Y;
  for (int j = 0; j < 10; ++j)
    Y.col(j) = objectWrench(Eigen::Matrix<double, 10, 1>::Unit(j), v, a);
  return Y;
}

Eigen::Matrix<double, 10, 1> boxParameters(double mass, const Eigen::Vector3d& com) {
  const Eigen::Matrix3d Ic = Eigen::Vector3d(0.02, 0.03, 0.04).asDiagonal();
  return pinocchio::Inertia(mass, com, Ic).toDynamicParameters();
}

// The hand-written regressor is Pinocchio's: I a + v x* I v of pinocchio::Inertia.
TEST(WrenchMonitor, RegressorOfTheTestsIsPinocchios) {
  const Eigen::Matrix<double, 10, 1> pi = boxParameters(2.0, Eigen::Vector3d(0.05, -0.02, 0.1));
  Eigen::Matrix<double, 6, 1> v, a;
  v << 0.3, -0.2, 0.1, 0.5, -0.4, 0.7;
  a << 1.0, 2.0, 9.81, -0.3, 0.2, 0.6;
  const pinocchio::Inertia I = pinocchio::Inertia::FromDynamicParameters(pi);
  const pinocchio::Motion vm(v), am(a);
  const Eigen::Matrix<double, 6, 1> f = (I * am + vm.cross(I * vm)).toVector();
  expectClose(regressor(v, a) * pi, f, 1e-13, "Y pi");
}

/// Constructed data at 1 kHz. The true grasp wrenches lambda(t) reach the monitor through the
/// caller's first-order filter (coefficient g per step, time constant ~ dt / g) twice: the wrist
/// readings y = lambda + bias + noise_y and the joint side's lambda + noise_j. The object's w =
/// Y pi_true + noise_w - w_ext at a slow motion.
struct Harness {
  int k = 6;
  double dt = 1e-3, g = 0.1;
  double sy_f = 1.0, sy_m = 0.1;  // raw sensor noise std [N], [N m]
  double sj_f = 1.0, sj_m = 0.1;  // joint side before the filter
  double sw_f = 0.5, sw_m = 0.05; // noise of w
  bool moving = true;
  std::mt19937 rng{2024};
  std::normal_distribution<double> n01;
  Vec yf, jf;
  bool started = false;
  WrenchMonitorInput in{6};
  Eigen::Matrix<double, 10, 1> pi_true = boxParameters(2.0, Eigen::Vector3d(0.02, 0.01, -0.03));

  explicit Harness(int k_ = 6, double g_ = 0.1) : k(k_), g(g_), in(k_) {
    const double c = g / (2 - g);  // stationary variance of the filtered white noise / raw
    in.Sigma_y = Mat(axes(k, c * sy_f * sy_f, c * sy_m * sy_m).asDiagonal());
    in.Sigma_j = Mat(axes(k, c * sj_f * sj_f, c * sj_m * sj_m).asDiagonal());
    in.b_j.setZero(2 * k);
    in.Sigma_w = Eigen::Matrix<double, 6, 1>(sw_f * sw_f, sw_f * sw_f, sw_f * sw_f, sw_m * sw_m,
                                             sw_m * sw_m, sw_m * sw_m).asDiagonal();
  }
  Vec lambda(double t) const {
    Vec l(2 * k);
    for (int i = 0; i < 2 * k; ++i) l[i] = 10.0 * std::sin(0.7 * t + i) + (i % 3 == 2 ? 10 : 0);
    return l;
  }
  /// Fills `in` for time t.
  void step(double t, const Vec& sensor_bias, const Eigen::Matrix<double, 6, 1>& w_ext,
            std::array<bool, 2> missing = {false, false}, double clip = INFINITY,
            const Vec& lambda_extra = Vec(), const Eigen::Matrix<double, 10, 1>* pi = nullptr) {
    Vec l = lambda(t);
    if (lambda_extra.size()) l += lambda_extra;
    // The sensor clips at its range; the caller filters what it reads.
    const Vec y_raw =
        (l + sensor_bias + gaussian(rng, axes(k, sy_f, sy_m))).cwiseMax(-clip).cwiseMin(clip);
    const Vec j_raw = l + gaussian(rng, axes(k, sj_f, sj_m));
    if (!started) {
      yf = l;
      jf = l;
      started = true;
    }
    yf += g * (y_raw - yf);
    jf += g * (j_raw - jf);
    in.t = t;
    in.y = y_raw;
    in.y_filtered = yf;
    in.lambda_j = jf;
    in.missing = missing;
    for (int i = 0; i < 2; ++i)
      if (missing[i]) in.y.segment(i * k, k).setConstant(std::nan(""));
    Eigen::Matrix<double, 6, 1> v = Eigen::Matrix<double, 6, 1>::Zero(), a;
    a << 0, 0, 9.81, 0, 0, 0;
    if (moving) {
      for (int i = 0; i < 6; ++i) {
        v[i] = 0.1 * std::sin(1.3 * t + i);
        a[i] += 0.13 * std::cos(1.3 * t + i);
      }
    }
    in.object_valid = true;
    in.Y = regressor(v, a);
    Eigen::Matrix<double, 6, 1> noise;
    for (int i = 0; i < 6; ++i) noise[i] = (i < 3 ? sw_f : sw_m) * n01(rng);
    in.w = in.Y * (pi ? *pi : pi_true) + noise - w_ext;
  }
};

WrenchMonitorSettings monitorSettings(int k = 6) {
  WrenchMonitorSettings s;
  s.k = k;
  return s;
}

const Eigen::Matrix<double, 6, 1> kNoPush = Eigen::Matrix<double, 6, 1>::Zero();

// 1e5 fault-free samples (100 s at 1 kHz) with Gaussian noise at the stated levels: no alarm at
// alpha = 1e-7, n = 3, planar and spatial.
TEST(WrenchMonitor, NoFalseAlarmOnFaultFreeData) {
  for (int k : {6, 3}) {
    Harness h(k);
    WrenchMonitor monitor(monitorSettings(k), h.pi_true, Mat::Zero(10, 10));
    double max_d = 0, max_do = 0;
    for (int t = 0; t < 100000; ++t) {
      h.step(t * h.dt, Vec::Zero(2 * k), kNoPush);
      const WrenchMonitorState& s = monitor.update(h.in);
      max_d = std::max({max_d, s.sensors[0].statistic, s.sensors[1].statistic});
      max_do = std::max(max_do, s.d_o);
    }
    const WrenchMonitorState& s = monitor.state();
    EXPECT_EQ(s.event_count, 0) << "k " << k << ": max d_i " << max_d << ", max d_o " << max_do;
    EXPECT_FALSE(s.sensors[0].faulty);
    EXPECT_FALSE(s.sensors[1].faulty);
    EXPECT_EQ(s.object.kind, ObjectEventKind::None);
    EXPECT_LT(max_d, s.threshold_sensor);
    EXPECT_GT(max_d, 0.3 * s.threshold_sensor);  // the statistics are alive
  }
}

// With alpha = 1e-2 the fraction of samples over the threshold is alpha (white residuals: the
// filter coefficient 1), within 5 binomial standard deviations.
TEST(WrenchMonitor, FalseAlarmRateMatchesAlpha) {
  Harness h(6, 1.0);
  WrenchMonitorSettings s = monitorSettings();
  s.alpha = 1e-2;
  s.persistence = 1000000;  // count exceedances, decide nothing
  WrenchMonitor monitor(s, h.pi_true, Mat::Zero(10, 10));
  const int N = 100000;
  int over_a = 0, over_b = 0, over_o = 0;
  for (int t = 0; t < N; ++t) {
    h.step(t * h.dt, Vec::Zero(12), kNoPush);
    const WrenchMonitorState& st = monitor.update(h.in);
    over_a += st.sensors[0].statistic > st.threshold_sensor;
    over_b += st.sensors[1].statistic > st.threshold_sensor;
    over_o += st.d_o > st.threshold_object;
  }
  const double expected = s.alpha * N, tol = 5 * std::sqrt(N * s.alpha * (1 - s.alpha));
  EXPECT_NEAR(over_a, expected, tol);
  EXPECT_NEAR(over_b, expected, tol);
  EXPECT_NEAR(over_o, expected, tol);
}

// A bias jump on sensor b's force (10 standard deviations of the residual on one axis) is
// isolated to b, as an offset, within 50 ms (filter lag included), and no object event stays.
TEST(WrenchMonitor, BiasJumpIsolatedToSensorB) {
  Harness h;
  WrenchMonitor monitor(monitorSettings(), h.pi_true, Mat::Zero(10, 10));
  const double sigma_e = std::sqrt(h.in.Sigma_y(6, 6) + h.in.Sigma_j(6, 6));
  Vec bias = Vec::Zero(12);
  const double t0 = 2.0;
  for (int t = 0; t < 4000; ++t) {
    const double time = t * h.dt;
    if (time >= t0 - 1e-9) bias[7] = 10 * sigma_e;
    h.step(time, bias, kNoPush);
    // The caller computes w from the sensors it trusts: b's bias enters w until b is flagged.
    if (!monitor.state().sensors[1].faulty) h.in.w[1] -= bias[7];
    monitor.update(h.in);
  }
  const WrenchMonitorState& s = monitor.state();
  EXPECT_FALSE(s.sensors[0].faulty);
  ASSERT_TRUE(s.sensors[1].faulty);
  EXPECT_EQ(s.sensors[1].kind, SensorFaultKind::Offset);
  EXPECT_GE(s.sensors[1].detected_time, t0);
  EXPECT_LE(s.sensors[1].detected_time - t0, 0.05);
  EXPECT_FALSE(s.joint_side_suspect);
  EXPECT_NE(s.object.kind, ObjectEventKind::ExternalWrench);
  EXPECT_NE(s.object.kind, ObjectEventKind::ObjectChange);
}

// An error of the joint side on both hands at once: both residuals decide on one sample, and the
// monitor says the joint side is the likelier culprit.
TEST(WrenchMonitor, BothSensorsAtOnceSuspectTheJointSide) {
  Harness h(6, 1.0);
  WrenchMonitor monitor(monitorSettings(), h.pi_true, Mat::Zero(10, 10));
  for (int t = 0; t < 1000; ++t) {
    h.step(t * h.dt, Vec::Zero(12), kNoPush);
    if (t >= 500) h.in.lambda_j += axes(6, 30.0, 3.0);  // friction the bound b_j missed
    monitor.update(h.in);
  }
  const WrenchMonitorState& s = monitor.state();
  EXPECT_TRUE(s.sensors[0].faulty);
  EXPECT_TRUE(s.sensors[1].faulty);
  EXPECT_TRUE(s.joint_side_suspect);
  EXPECT_NEAR(s.sensors[0].detected_time, 0.502, 1e-9);
}

// The model-error bound b_j widens the sensor test: the same joint-side error is no fault when
// it is within b_j.
TEST(WrenchMonitor, ModelErrorBoundWidensTheTest) {
  Harness h(6, 1.0);
  h.in.b_j = axes(6, 3.0, 0.3);
  WrenchMonitor monitor(monitorSettings(), h.pi_true, Mat::Zero(10, 10));
  for (int t = 0; t < 5000; ++t) {
    h.step(t * h.dt, Vec::Zero(12), kNoPush);
    h.in.lambda_j += axes(6, 3.0, 0.3);
    monitor.update(h.in);
  }
  EXPECT_EQ(monitor.state().event_count, 0);
}

// A sample that does not arrive: a dropout of that sensor only, at once (m = 1), or after m.
TEST(WrenchMonitor, Dropout) {
  for (int m : {1, 5}) {
    Harness h;
    WrenchMonitorSettings s = monitorSettings();
    s.dropout_samples = m;
    WrenchMonitor monitor(s, h.pi_true, Mat::Zero(10, 10));
    for (int t = 0; t < 1000; ++t) {
      const bool missing = t >= 600 && t < 620;
      h.step(t * h.dt, Vec::Zero(12), kNoPush, {missing, false});
      monitor.update(h.in);
    }
    const WrenchMonitorState& st = monitor.state();
    ASSERT_TRUE(st.sensors[0].faulty) << m;
    EXPECT_EQ(st.sensors[0].kind, SensorFaultKind::Dropout);
    EXPECT_NEAR(st.sensors[0].onset_time, 0.6, 1e-9);
    EXPECT_NEAR(st.sensors[0].detected_time, 0.6 + (m - 1) * 1e-3, 1e-9);
    EXPECT_FALSE(st.sensors[1].faulty);
    EXPECT_EQ(st.event_count, 1);
  }
}

// A true force beyond the sensor's range: the raw reading clips, the residual grows, and the
// fault is a saturation of that sensor.
TEST(WrenchMonitor, Saturation) {
  Harness h;
  WrenchMonitorSettings s = monitorSettings();
  s.force_range = 60.0;
  WrenchMonitor monitor(s, h.pi_true, Mat::Zero(10, 10));
  Vec extra = Vec::Zero(12);
  for (int t = 0; t < 2000; ++t) {
    if (t >= 1000) extra[8] = 80.0;  // hand b's z force goes to ~90 N
    h.step(t * h.dt, Vec::Zero(12), kNoPush, {false, false}, s.force_range, extra);
    monitor.update(h.in);
  }
  const WrenchMonitorState& st = monitor.state();
  ASSERT_TRUE(st.sensors[1].faulty);
  EXPECT_EQ(st.sensors[1].kind, SensorFaultKind::Saturation);
  EXPECT_LE(st.sensors[1].detected_time - 1.0, 0.05);
  EXPECT_FALSE(st.sensors[0].faulty);
}

// A horizontal push on the object (20 N along world y for 100 ms, reference frame turned 90 deg
// about z): an external wrench with the right direction and size, its start, end and peak; no
// sensor fault (both y and lambda_j see it), no object change.
TEST(WrenchMonitor, ExternalForcePulse) {
  Harness h;
  h.moving = false;
  const Eigen::Matrix3d R = Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  WrenchMonitor monitor(monitorSettings(), h.pi_true, Mat::Zero(10, 10));
  const double t0 = 1.0, t1 = 1.1, F = 20.0;
  const Eigen::Vector3d f_world(0, F, 0);
  double detected_force = 0;
  Eigen::Vector3d detected_direction = Eigen::Vector3d::Zero();
  for (int t = 0; t < 2000; ++t) {
    const double time = t * h.dt;
    const bool push = time >= t0 - 1e-9 && time < t1 - 1e-9;
    Eigen::Matrix<double, 6, 1> w_ext = Eigen::Matrix<double, 6, 1>::Zero();
    if (push) {
      w_ext.head<3>() = R.transpose() * f_world;  // in the reference frame
      w_ext.tail<3>() = Eigen::Vector3d(0.1, 0, 0).cross(w_ext.head<3>().eval());  // at a point
    }
    // The hands feel the push too: the sensors and the joint side alike.
    Vec extra = Vec::Zero(12);
    if (push) {
      extra.segment<3>(0) = 0.5 * f_world;
      extra.segment<3>(6) = 0.5 * f_world;
    }
    h.step(time, Vec::Zero(12), w_ext, {false, false}, INFINITY, extra);
    h.in.R = R;
    const WrenchMonitorState& s = monitor.update(h.in);
    if (s.object.active && detected_force == 0) {
      detected_force = s.object.force_norm;
      detected_direction = s.object.direction;
    }
  }
  const WrenchMonitorState& s = monitor.state();
  EXPECT_EQ(s.event_count, 1);
  EXPECT_EQ(s.object.kind, ObjectEventKind::ExternalWrench);
  EXPECT_FALSE(s.object.active);
  EXPECT_NEAR(s.object.start_time, t0, 1e-9);
  EXPECT_LE(s.object.detected_time - t0, 0.05);
  EXPECT_NEAR(s.object.end_time, t1, 2e-3);
  // Size within noise: |f| of one sample has std sw_f per axis.
  EXPECT_NEAR(detected_force, F, 4 * h.sw_f);
  EXPECT_NEAR(s.object.peak_force, F, 6 * h.sw_f);
  EXPECT_GT(detected_direction.dot(Eigen::Vector3d::UnitY()), std::cos(4 * h.sw_f / F));
  EXPECT_FALSE(s.sensors[0].faulty);
  EXPECT_FALSE(s.sensors[1].faulty);
}

// A mass of 0.5 kg set on the object at a point: an object change with dm within 4 of its
// standard deviations (dm_std ~ sw_f / g), absorbed into pi (the residual returns to zero, the
// next event is detectable), no collision report.
TEST(WrenchMonitor, MassAdded) {
  for (bool moving : {false, true}) {
    SCOPED_TRACE(moving ? "moving" : "at rest");
    Harness h;
    h.moving = moving;
    WrenchMonitor monitor(monitorSettings(), h.pi_true, Mat::Zero(10, 10));
    const double dm = 0.5;
    const Eigen::Vector3d p(0.1, -0.05, 0.08);
    Eigen::Matrix<double, 10, 1> pi_new = h.pi_true;
    pi_new[0] += dm;
    pi_new.segment<3>(1) += dm * p;
    const Eigen::Matrix3d dI = dm * (p.squaredNorm() * Eigen::Matrix3d::Identity() - p * p.transpose());
    pi_new.tail<6>() += Eigen::Matrix<double, 6, 1>(dI(0, 0), dI(0, 1), dI(1, 1), dI(0, 2),
                                                    dI(1, 2), dI(2, 2));
    const double t0 = 1.0;
    for (int t = 0; t < 3000; ++t) {
      const double time = t * h.dt;
      h.step(time, Vec::Zero(12), kNoPush, {false, false}, INFINITY, Vec(),
             time >= t0 - 1e-9 ? &pi_new : &h.pi_true);
      monitor.update(h.in);
    }
    const WrenchMonitorState& s = monitor.state();
    EXPECT_EQ(s.event_count, 1);
    EXPECT_EQ(s.object.kind, ObjectEventKind::ObjectChange);
    EXPECT_FALSE(s.object.withdrawn);
    EXPECT_NEAR(s.object.start_time, t0, 1e-9);
    EXPECT_LE(s.object.detected_time - t0, 0.05);
    EXPECT_FALSE(s.object.active);  // settled
    EXPECT_NEAR(s.object.dm_std, h.sw_f / 9.81, 0.3 * h.sw_f / 9.81);
    EXPECT_NEAR(s.object.dm, dm, 4 * s.object.dm_std);
    EXPECT_NEAR(monitor.parameters()[0], h.pi_true[0] + dm, 4 * s.object.dm_std);
    // The horizontal components of the mass's lever are seen at rest; all of them moving.
    EXPECT_NEAR(s.object.point.x(), p.x(), 0.05);
    EXPECT_NEAR(s.object.point.y(), p.y(), 0.05);
    EXPECT_LT(s.d_o, s.threshold_object);
    EXPECT_FALSE(s.sensors[0].faulty || s.sensors[1].faulty);
  }
}

// The documented limit: a push along gravity through the CoM that persists reads as a mass.
TEST(WrenchMonitor, VerticalPushAtTheCoMReadsAsAMass) {
  Harness h;
  h.moving = false;
  WrenchMonitor monitor(monitorSettings(), h.pi_true, Mat::Zero(10, 10));
  const Eigen::Vector3d c = h.pi_true.segment<3>(1) / h.pi_true[0];
  Eigen::Matrix<double, 6, 1> w_ext;
  w_ext.head<3>() = Eigen::Vector3d(0, 0, -9.81);  // 1 kg's weight, down
  w_ext.tail<3>() = c.cross(w_ext.head<3>().eval());
  for (int t = 0; t < 1000; ++t) {
    h.step(t * h.dt, Vec::Zero(12), t >= 500 ? w_ext : kNoPush);
    monitor.update(h.in);
  }
  EXPECT_EQ(monitor.state().object.kind, ObjectEventKind::ObjectChange);
  EXPECT_NEAR(monitor.state().object.dm, 1.0, 4 * monitor.state().object.dm_std);
}

TEST(WrenchMonitor, BadArguments) {
  const Eigen::Matrix<double, 10, 1> pi = boxParameters(1.0, Eigen::Vector3d::Zero());
  WrenchMonitorSettings s;
  s.alpha = 1.0;
  expectThrowWith<InvalidArgument>([&] { WrenchMonitor m(s, pi, Mat::Zero(10, 10)); }, "alpha: expected a probability in (0, 1), got 1");
  s.alpha = 1e-7;
  s.persistence = 0;
  expectThrowWith<InvalidArgument>([&] { WrenchMonitor m(s, pi, Mat::Zero(10, 10)); }, "persistence: expected an integer in [1");
  s.persistence = 3;
  s.force_range = -1;
  expectThrowWith<InvalidArgument>([&] { WrenchMonitor m(s, pi, Mat::Zero(10, 10)); }, "force_range: expected a number > 0");
  s.force_range = INFINITY;
  expectThrowWith<InvalidArgument>([&] { WrenchMonitor m(s, Vec::Zero(9), Mat::Zero(10, 10)); }, "pi: expected a vector of size 10");
  expectThrowWith<InvalidArgument>([&] { WrenchMonitor m(s, Vec::Zero(10), Mat::Zero(10, 10)); }, "pi: expected a mass pi[0] > 0");
  expectThrowWith<InvalidArgument>([&] { WrenchMonitor m(s, pi, -Mat::Identity(10, 10)); }, "Sigma_pi: expected a positive semidefinite");
  WrenchMonitor monitor(s, pi, Mat::Zero(10, 10));
  WrenchMonitorInput in(6);
  in.t = 0;
  in.lambda_j[4] = std::nan("");
  expectThrowWith<InvalidArgument>([&] { monitor.update(in); }, "lambda_j: expected finite values, got nan at index 4");
  in.lambda_j[4] = 0;
  in.y_filtered[7] = std::nan("");
  expectThrowWith<InvalidArgument>([&] { monitor.update(in); }, "y_filtered: expected finite values");
  in.missing = {false, true};
  monitor.update(in);  // b's rows are not read
  in.missing = {false, false};
  in.y_filtered[7] = 0;
  expectThrowWith<InvalidArgument>([&] { monitor.update(in); }, "t: expected a time after");
  in.t = 1e-3;
  in.Sigma_j(0, 0) = -5;
  expectThrowWith<InvalidArgument>([&] { monitor.update(in); }, "positive definite residual covariance of sensor a");
  in.Sigma_j(0, 0) = 1;
  in.Sigma_j(0, 1) = 0.5;
  expectThrowWith<InvalidArgument>([&] { monitor.update(in); }, "Sigma_j: expected a symmetric matrix");
  in.Sigma_j(0, 1) = 0;
  in.b_j[2] = -1;
  expectThrowWith<InvalidArgument>([&] { monitor.update(in); }, "b_j: expected bounds >= 0");
  in.b_j[2] = 0;
  in.object_valid = true;
  in.R(0, 0) = 2;
  expectThrowWith<InvalidArgument>([&] { monitor.update(in); }, "R: expected a rotation matrix");
  in.R.setIdentity();
  in.Y(0, 0) = INFINITY;
  expectThrowWith<InvalidArgument>([&] { monitor.update(in); }, "Y: expected finite values");
  expectThrowWith<InvalidArgument>([&] { monitor.clearSensorFault(2); }, "sensor: expected 0 (hand a) or 1 (hand b), got 2");
  EXPECT_EQ(monitor.state().samples, 1);  // failed updates changed nothing
}

}  // namespace
}  // namespace bimanual::testing
