// Bindings of the joint-side estimators (include/bimanual/joint_estimation.hpp): the momentum
// observer of the external joint torque and contact forces, its first-order filter, and the
// encoder Kalman filter. Thin: every number is computed by the core.
#include <nanobind/eigen/dense.h>
#include <nanobind/nanobind.h>
#include <nanobind/stl/optional.h>

#include <bimanual/joint_estimation.hpp>

#include "array_arguments.hpp"

#include <optional>
#include <string>

namespace nb = nanobind;
using namespace nb::literals;
using namespace bimanual;
using bimanual::python::ArrayLike;
using bimanual::python::intArg;
using bimanual::python::numberArg;
using bimanual::python::objectArg;
using bimanual::python::scalarArg;
using bimanual::python::vectorArg;

namespace {

using Vec = Eigen::VectorXd;
using Mat = Eigen::MatrixXd;

/// The filter's size: at most 2^20 entries, a bound on the memory one call can take.
int sizeArg(ArrayLike size) { return intArg(size, "size", 1, 1 << 20, "entries (at most 2^20)"); }

/// Gains given as one number (every entry) or a vector of `size` entries (`size` < 0: any).
Vec gainsArg(ArrayLike gains, Eigen::Index size) {
  double number = 0.0;
  if (scalarArg(gains, number)) return Vec::Constant(size < 0 ? 1 : size, number);
  return vectorArg(gains, "gains", size, size < 0 ? "a number or a vector of gains [1/s]" : nullptr);
}

/// A number or an array, returned as a Python float or a numpy array: the shape it came in.
nb::object sameShape(ArrayLike given, const Vec& values) {
  double number = 0.0;
  if (scalarArg(given, number)) return nb::float_(values[0]);
  return nb::cast(values);
}

}  // namespace

void bindJointEstimation(nb::module_& m) {
  nb::class_<FirstOrderFilter>(
      m, "FirstOrderFilter",
      "x <- x + K dt (u - x) per entry (gains K [1/s], period dt [s], K dt < 1): the dynamics of "
      "MomentumObserver's residual, to filter another estimate (a wrist sensor) identically.")
      .def(
          "__init__",
          [](FirstOrderFilter* self, ArrayLike gains, ArrayLike period,
             std::optional<ArrayLike> size) {
            const double dt = numberArg(period, "period");
            double number = 0.0;
            if (scalarArg(gains, number)) {
              if (!size)
                throw InvalidArgument(
                    "size: expected the number of entries when gains is one number, got None");
              new (self) FirstOrderFilter(number, dt, sizeArg(*size));
              return;
            }
            const Vec K = vectorArg(gains, "gains", -1, "a number or a vector of gains [1/s]");
            if (size && sizeArg(*size) != K.size())
              throw InvalidArgument("size: expected the size of gains, " +
                                    std::to_string(K.size()) + ", got " +
                                    std::to_string(sizeArg(*size)));
            new (self) FirstOrderFilter(K, dt);
          },
          "gains"_a.none(), "period"_a.none(), "size"_a.none() = nb::none(),
          "gains: one number (then size entries) or a vector; period dt [s]. x starts at 0.")
      .def(
          "reset", [](FirstOrderFilter& f, ArrayLike x) { f.reset(vectorArg(x, "x", f.size())); },
          "x"_a.none(), "Set the state to x.")
      .def(
          "update",
          [](FirstOrderFilter& f, ArrayLike u) { return Vec(f.update(vectorArg(u, "u", f.size()))); },
          "u"_a.none(), "One period: x += K dt (u - x). Returns x.")
      .def_prop_ro("value", [](const FirstOrderFilter& f) { return Vec(f.value()); }, "(n) x")
      .def_prop_ro("gains", [](const FirstOrderFilter& f) { return Vec(f.gains()); }, "(n) K [1/s]")
      .def_prop_ro("period", &FirstOrderFilter::period, "dt [s]")
      .def_prop_ro("size", &FirstOrderFilter::size);

  nb::class_<MomentumObserver>(
      m, "MomentumObserver",
      "Generalised-momentum observer (De Luca and Mattone 2005): the residual r estimates the "
      "external joint torque tau_ext = J_a^T lambda_a + J_b^T lambda_b with r_dot = K (tau_ext - "
      "r), without accelerations; lambda by least squares from J^T lambda = r. Trapezoid on the "
      "state terms C^T v - g - D v, the held torque exactly, forward Euler on r.")
      .def(
          "__init__",
          [](MomentumObserver* self, nb::handle system_in, ArrayLike gains, ArrayLike period,
             ArrayLike rank_tolerance) {
            const SystemModel& s =
                objectArg<SystemModel>(system_in, "system", "a bimanual.SystemModel");
            new (self) MomentumObserver(s, gainsArg(gains, s.nv()), numberArg(period, "period"),
                                        numberArg(rank_tolerance, "rank_tolerance"));
          },
          "system"_a.none(), "gains"_a.none(), "period"_a.none(), nb::kw_only(),
          "rank_tolerance"_a = MomentumObserver::kDefaultRankTolerance,
          "gains K [1/s]: one number or (nv,), each with K period < 1; period dt [s]. The system "
          "is copied.")
      .def(
          "reset",
          [](MomentumObserver& o, ArrayLike q, ArrayLike v) {
            const SystemModel& s = o.system();
            o.reset(vectorArg(q, "q", s.nq()), vectorArg(v, "v", s.nv()));
          },
          "q"_a.none(), "v"_a.none(), "Start at (q, v): p(0) = M(q) v, r = 0.")
      .def(
          "update",
          [](MomentumObserver& o, ArrayLike q, ArrayLike v, ArrayLike tau) {
            const SystemModel& s = o.system();
            o.update(vectorArg(q, "q", s.nq()), vectorArg(v, "v", s.nv()),
                     vectorArg(tau, "tau", s.nu()));
          },
          "q"_a.none(), "v"_a.none(), "tau"_a.none(),
          "One period: the new sample (q, v) and the torque tau (nu) held over the period that "
          "ended there.")
      .def_prop_ro("residual", [](const MomentumObserver& o) { return Vec(o.residual()); },
                   "(nv) r, the estimate of tau_ext")
      .def_prop_ro("lambda_estimate", [](const MomentumObserver& o) { return Vec(o.lambdaEstimate()); },
                   "(2k) [lambda_a; lambda_b], least squares of J^T lambda = r at the last q (zero "
                   "when not lambda_identifiable)")
      .def_prop_ro("lambda_identifiable", &MomentumObserver::lambdaIdentifiable,
                   "False when J^T (nv x 2k) has rank below 2k at the last q")
      .def_prop_ro("lambda_map", [](const MomentumObserver& o) { return Mat(o.lambdaMap()); },
                   "(2k, nv) (J^T)^+ at the last q (zero when not identifiable)")
      .def_prop_ro("jacobian_rank", &MomentumObserver::jacobianRank,
                   "numerical rank of J = [J_a; J_b] at the last q")
      .def(
          "lambda_covariance",
          [](const MomentumObserver& o, ArrayLike Sigma) {
            const int nv = o.system().nv();
            return o.lambdaCovariance(bimanual::python::matrixArg(Sigma, "Sigma", nv, nv));
          },
          "Sigma"_a.none(),
          "(2k, 2k) (J^T)^+ Sigma (J^T)^+^T: the covariance of lambda_estimate for a residual of "
          "covariance Sigma (nv, nv). Raises SingularConfigurationError when not "
          "lambda_identifiable.")
      .def_static(
          "stationary_variance",
          [](ArrayLike gains, ArrayLike period, ArrayLike sigma) {
            return sameShape(gains, stationaryResidualVariance(gainsArg(gains, -1),
                                                               numberArg(period, "period"),
                                                               numberArg(sigma, "sigma")));
          },
          "gains"_a.none(), "period"_a.none(), "sigma"_a.none(),
          "Stationary variance of r per joint, K dt sigma^2 / (2 - K dt), for white noise of std "
          "sigma on the torque the observer is given. A float for one gain, else an array.")
      .def_prop_ro("gains", [](const MomentumObserver& o) { return Vec(o.gains()); }, "(nv) K")
      .def_prop_ro("period", &MomentumObserver::period, "dt [s]")
      .def_prop_ro("steps", &MomentumObserver::steps, "update calls since reset");

  nb::class_<JointStateEstimator>(
      m, "JointStateEstimator",
      "(q, v, a) per joint from encoder readings: a constant-acceleration Kalman filter (white "
      "jerk of density jerk_density [rad^2/s^5]; reading variance noise^2 + resolution^2 / 12) "
      "run with its steady-state gain. Exact on polynomials of degree <= 2.")
      .def(
          "__init__",
          [](JointStateEstimator* self, ArrayLike nv, ArrayLike period, ArrayLike noise,
             ArrayLike resolution, ArrayLike jerk_density) {
            EncoderModel e;
            e.noise = numberArg(noise, "noise");
            e.resolution = numberArg(resolution, "resolution");
            e.jerk_density = numberArg(jerk_density, "jerk_density");
            new (self) JointStateEstimator(intArg(nv, "nv", 1, 1 << 20, "number of joints"),
                                           numberArg(period, "period"), e);
          },
          "nv"_a.none(), "period"_a.none(), nb::kw_only(), "noise"_a = 0.0,
          "resolution"_a = 0.0, "jerk_density"_a.none(),
          "nv joints, period dt [s]; noise sigma_q [rad], resolution delta [rad] (not both 0), "
          "jerk_density s_j > 0 [rad^2/s^5].")
      .def(
          "reset",
          [](JointStateEstimator& est, ArrayLike q, std::optional<ArrayLike> v,
             std::optional<ArrayLike> a) {
            const int n = est.size();
            const Vec zero = Vec::Zero(n);
            const Vec q_in = vectorArg(q, "q", n);
            const Vec v_in = v ? Vec(vectorArg(*v, "v", n)) : zero;
            const Vec a_in = a ? Vec(vectorArg(*a, "a", n)) : zero;
            est.reset(q_in, v_in, a_in);
          },
          "q"_a.none(), "v"_a.none() = nb::none(), "a"_a.none() = nb::none(),
          "Start at (q, v, a); v and a default to zero.")
      .def(
          "update",
          [](JointStateEstimator& est, ArrayLike q_measured) {
            est.update(vectorArg(q_measured, "q_measured", est.size()));
          },
          "q_measured"_a.none(), "One encoder reading (nv).")
      .def_prop_ro("q", [](const JointStateEstimator& e) { return Vec(e.q()); }, "(nv) [rad]")
      .def_prop_ro("v", [](const JointStateEstimator& e) { return Vec(e.v()); }, "(nv) [rad/s]")
      .def_prop_ro("a", [](const JointStateEstimator& e) { return Vec(e.a()); }, "(nv) [rad/s^2]")
      .def_prop_ro(
          "stationary_std",
          [](const JointStateEstimator& e) {
            return Mat(e.stationaryStd().replicate(1, e.size()));
          },
          "(3, nv) error std of (q, v, a) per joint for a signal without jerk (reading noise "
          "alone); the same column for every joint")
      .def_prop_ro(
          "steady_state_std",
          [](const JointStateEstimator& e) {
            return Mat(e.steadyStateStd().replicate(1, e.size()));
          },
          "(3, nv) sqrt(diag P): error std for the model's signal (white jerk of jerk_density)")
      .def_prop_ro("steady_state_covariance",
                   [](const JointStateEstimator& e) { return Mat(e.steadyStateCovariance()); },
                   "(3, 3) Riccati fixed point P of (q, v, a), every joint")
      .def_prop_ro("gain", [](const JointStateEstimator& e) { return Vec(e.gain()); },
                   "(3) steady-state Kalman gain")
      .def_prop_ro("jerk_lag", [](const JointStateEstimator& e) { return Vec(e.jerkLag()); },
                   "(3) steady error of (q, v, a) per unit constant jerk [s^3, s^2, s]")
      .def_prop_ro("bandwidth", &JointStateEstimator::bandwidth,
                   "-3 dB frequency from readings to q [rad/s]")
      .def_prop_ro("butterworth_cutoff", &JointStateEstimator::butterworthCutoff,
                   "omega_c = (jerk_density / (R period))^(1/6) [rad/s]: radius of the continuous limit's "
                   "Butterworth poles (bandwidth ~ 2.831 omega_c, peak 1.58 at omega_c)")
      .def_prop_ro("measurement_variance", &JointStateEstimator::measurementVariance,
                   "R = noise^2 + resolution^2 / 12 [rad^2]")
      .def_prop_ro("period", &JointStateEstimator::period, "dt [s]")
      .def_prop_ro("nv", &JointStateEstimator::size, "number of joints");
}
