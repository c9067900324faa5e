// Binding of wrench_monitor.hpp: the chi-square functions, WrenchFusion and WrenchMonitor.
// Arrays in through array_arguments.hpp (errors name the argument), numpy out; the monitor's
// state as a dict whose kinds are the core's names ("offset", "external_wrench", ...) and whose
// times are None until set.
#include <nanobind/eigen/dense.h>
#include <nanobind/nanobind.h>
#include <nanobind/stl/array.h>
#include <nanobind/stl/optional.h>
#include <nanobind/stl/string.h>

#include <bimanual/errors.hpp>
#include <bimanual/wrench_monitor.hpp>

#include "array_arguments.hpp"

#include <cmath>
#include <limits>
#include <optional>
#include <string>

namespace nb = nanobind;
using namespace nb::literals;
using namespace bimanual;
using bimanual::python::ArrayLike;
using bimanual::python::intArg;
using bimanual::python::matrixArg;
using bimanual::python::numberArg;
using bimanual::python::scalarArg;
using bimanual::python::VectorArg;
using bimanual::python::vectorArg;

namespace {

using Vec = Eigen::VectorXd;
using Mat = Eigen::MatrixXd;

/// None for a time that is not set (NaN in the core), else the number.
nb::object timeOrNone(double t) {
  if (std::isnan(t)) return nb::none();
  return nb::float_(t);
}

/// A pair of bools (valid or missing flags of sensors a and b).
std::array<bool, 2> boolPairArg(nb::handle x, const char* name) {
  const std::string expected =
      std::string(name) + ": expected a pair of bools (sensor a, sensor b), got ";
  if (x.is_none() || nb::isinstance<nb::str>(x) || !nb::hasattr(x, "__len__") ||
      nb::len(x) != 2)
    throw bimanual::python::ArgumentTypeError(expected + bimanual::python::describeObject(x));
  std::array<bool, 2> out{};
  for (size_t i = 0; i < 2; ++i) {
    nb::object item = x[nb::int_(i)];
    const bool is_numpy_bool = nb::hasattr(item, "dtype") &&
                               std::string(nb::str(item.attr("dtype")).c_str()) == "bool";
    if (!PyBool_Check(item.ptr()) && !is_numpy_bool)
      throw bimanual::python::ArgumentTypeError(expected + "an item " +
                                                bimanual::python::describeObject(item));
    out[i] = PyObject_IsTrue(item.ptr()) == 1;
  }
  return out;
}

/// A covariance given as a number (times identity), a vector (its diagonal) or an n x n matrix.
Mat covarianceArg(ArrayLike x, Eigen::Index n, const char* name) {
  double number = 0.0;
  if (scalarArg(x, number)) return number * Mat::Identity(n, n);
  static nb::handle numpy = nb::module_::import_("numpy").release();
  int ndim = -1;
  try {
    if (!x.object.is_none() && !nb::isinstance<nb::str>(x.object))
      ndim = nb::cast<int>(numpy.attr("ndim")(x.object));
  } catch (const nb::python_error&) {
    ndim = -1;
  }
  const std::string what = "a number, a vector of shape (" + std::to_string(n) +
                           ",) (the diagonal) or a matrix of shape (" + std::to_string(n) + ", " +
                           std::to_string(n) + ")";
  if (ndim == 1) {
    const VectorArg d = vectorArg(x, name, n, what.c_str());
    detail::checkVector(d, n, name, "the covariance's diagonal");
    return d.asDiagonal();
  }
  return matrixArg(x, name, n, n, what.c_str());
}

/// Throws unless the vector has n entries (its values may be NaN on a missing sensor's rows: the
/// core reads only the others).
void checkSize(const VectorArg& v, Eigen::Index n, const char* name, const char* what) {
  if (v.size() != n)
    throw InvalidArgument(std::string(name) + ": expected a vector of size " + std::to_string(n) +
                          " (" + what + "), got size " + std::to_string(v.size()));
}

/// Throws unless the matrix has the shape (the core checks values).
void checkShape(const Mat& X, Eigen::Index rows, Eigen::Index cols, const char* name) {
  if (X.rows() != rows || X.cols() != cols)
    throw InvalidArgument(std::string(name) + ": expected a matrix of shape (" +
                          std::to_string(rows) + ", " + std::to_string(cols) + "), got (" +
                          std::to_string(X.rows()) + ", " + std::to_string(X.cols()) + ")");
}

nb::dict bandwidthDict(const FusionBandwidth& b) {
  nb::dict d;
  d["gain"] = b.gain;
  d["prior_variance"] = b.prior_variance;
  d["posterior_variance"] = b.posterior_variance;
  d["cutoff_hz"] = b.cutoff_hz;
  d["time_constant"] = b.time_constant;
  return d;
}

nb::dict sensorDict(const SensorMonitorState& s) {
  nb::dict d;
  d["faulty"] = s.faulty;
  d["kind"] = toString(s.kind);
  d["onset_time"] = timeOrNone(s.onset_time);
  d["detected_time"] = timeOrNone(s.detected_time);
  d["statistic"] = s.statistic;
  d["over_count"] = s.over_count;
  d["missing_count"] = s.missing_count;
  d["saturated_count"] = s.saturated_count;
  return d;
}

nb::dict objectDict(const ObjectMonitorState& o) {
  nb::dict d;
  d["kind"] = toString(o.kind);
  d["active"] = o.active;
  d["withdrawn"] = o.withdrawn;
  d["start_time"] = timeOrNone(o.start_time);
  d["detected_time"] = timeOrNone(o.detected_time);
  d["end_time"] = timeOrNone(o.end_time);
  d["force"] = Vec(o.force);
  d["moment"] = Vec(o.moment);
  d["force_norm"] = o.force_norm;
  d["direction"] = Vec(o.direction);
  d["peak_force"] = o.peak_force;
  d["dm"] = o.dm;
  d["dm_std"] = o.dm_std;
  d["point"] = Vec(o.point);
  d["com_shift"] = Vec(o.com_shift);
  return d;
}

nb::dict stateDict(const WrenchMonitorState& s) {
  nb::dict d;
  d["t"] = timeOrNone(s.t);
  d["samples"] = s.samples;
  d["event_count"] = s.event_count;
  nb::list sensors;
  for (const auto& sensor : s.sensors) sensors.append(sensorDict(sensor));
  d["sensors"] = sensors;
  d["joint_side_suspect"] = s.joint_side_suspect;
  d["object"] = objectDict(s.object);
  d["d_a"] = s.sensors[0].statistic;
  d["d_b"] = s.sensors[1].statistic;
  d["d_o"] = s.d_o;
  d["d_remainder"] = s.d_remainder;
  d["threshold_sensor"] = s.threshold_sensor;
  d["threshold_object"] = s.threshold_object;
  d["threshold_remainder"] = s.threshold_remainder;
  return d;
}

const char* kStateDoc =
    "dict of the decisions: t, samples, event_count; sensors: [a, b], each {faulty, kind "
    "('none', 'dropout', 'saturation', 'offset'), onset_time, detected_time (None until "
    "decided), statistic d_i, over_count, missing_count, saturated_count}; joint_side_suspect "
    "(both sensor tests decided on one sample); object: {kind ('none', 'external_wrench', "
    "'object_change'), active, withdrawn (attributed to a sensor fault decided after it), "
    "start_time, detected_time, end_time, force (3, world) [N], "
    "moment (3, world, about the reference origin) [N m], force_norm, direction, peak_force, "
    "dm [kg], dm_std, point (3, reference frame: where dm sits) [m], com_shift [m]}; d_a, d_b, "
    "d_o, d_remainder and their thresholds threshold_sensor = chi2_k(1 - alpha), "
    "threshold_object = chi2_6(1 - alpha), threshold_remainder.";

Vec parameterVector(const std::optional<ArrayLike>& x, const char* name) {
  if (!x) throw InvalidArgument(std::string(name) + ": expected 10 inertial parameters, got None");
  const VectorArg v = vectorArg(*x, name, 10);
  return v;
}

}  // namespace

void bindMonitor(nb::module_& m) {
  m.def(
      "chi_square_cdf",
      [](ArrayLike dof, ArrayLike x) {
        return chiSquareCdf(intArg(dof, "dof", 1, kMaxChiSquareDof, "degrees of freedom"),
                            numberArg(x, "x"));
      },
      "dof"_a, "x"_a, "P(chi^2_dof <= x), the regularised lower incomplete gamma P(dof/2, x/2).");
  m.def(
      "chi_square_survival",
      [](ArrayLike dof, ArrayLike x) {
        return chiSquareSurvival(intArg(dof, "dof", 1, kMaxChiSquareDof, "degrees of freedom"),
                                 numberArg(x, "x"));
      },
      "dof"_a, "x"_a, "P(chi^2_dof > x), accurate in the far tail.");
  m.def(
      "chi_square_quantile",
      [](ArrayLike dof, ArrayLike p) {
        return chiSquareQuantile(intArg(dof, "dof", 1, kMaxChiSquareDof, "degrees of freedom"),
                                 numberArg(p, "p"));
      },
      "dof"_a, "p"_a, "The x with chi_square_cdf(dof, x) = p, p in (0, 1).");
  m.def(
      "chi_square_upper_quantile",
      [](ArrayLike dof, ArrayLike q) {
        return chiSquareUpperQuantile(
            intArg(dof, "dof", 1, kMaxChiSquareDof, "degrees of freedom"), numberArg(q, "q"));
      },
      "dof"_a, "q"_a,
      "The x with chi_square_survival(dof, x) = q: the threshold of a test with false-alarm "
      "probability q (no 1 - q formed).");
  m.def(
      "fusion_bandwidth",
      [](ArrayLike q, ArrayLike r, ArrayLike period) {
        return bandwidthDict(
            fusionBandwidth(numberArg(q, "q"), numberArg(r, "r"), numberArg(period, "period")));
      },
      "q"_a, "r"_a, "period"_a,
      "Steady state of a scalar random walk (process variance q per step) measured with variance "
      "r: the complementary filter x = (1 - K)(x + du) + K y. Returns {gain, prior_variance, "
      "posterior_variance, cutoff_hz (exact -3 dB of the sensor's low-pass), time_constant}.");

  nb::class_<WrenchFusion>(
      m, "WrenchFusion",
      "Kalman filter of the grasp wrenches x = lambda (2k): the model's prediction lambda_hat "
      "drives the state (x += lambda_hat_k - lambda_hat_(k-1), Q = diag(q_abs^2) + diag((q_rel "
      "|delta lambda_hat|)^2)) and the valid wrist sensors measure it (R = diag(force_noise^2, "
      "moment_noise^2) per axis). See wrench_monitor.hpp.")
      .def(
          "__init__",
          [](WrenchFusion* self, ArrayLike k, ArrayLike force_noise, ArrayLike moment_noise,
             ArrayLike q_abs, ArrayLike q_rel, ArrayLike period) {
            WrenchFusionSettings s;
            s.k = intArg(k, "k", 1, 12, "3 planar or 6 spatial");
            s.force_noise = numberArg(force_noise, "force_noise");
            s.moment_noise = numberArg(moment_noise, "moment_noise");
            double q = 0.0;
            if (scalarArg(q_abs, q)) {
              s.q_abs_force = s.q_abs_moment = q;
            } else {
              const VectorArg pair = vectorArg(q_abs, "q_abs", 2,
                                               "a number or a pair (force [N], moment [N m])");
              detail::checkVector(pair, 2, "q_abs", "(force [N], moment [N m]) per step");
              s.q_abs_force = pair[0];
              s.q_abs_moment = pair[1];
            }
            s.q_rel = numberArg(q_rel, "q_rel");
            s.period = numberArg(period, "period");
            detail::checkPositive(s.q_abs_force, "q_abs");  // the argument's name, not the field's
            detail::checkPositive(s.q_abs_moment, "q_abs");
            new (self) WrenchFusion(s);
          },
          "k"_a, nb::kw_only(), "force_noise"_a, "moment_noise"_a, "q_abs"_a, "q_rel"_a = 0.1,
          "period"_a = 1e-3,
          "k: 3 planar or 6 spatial; force_noise, moment_noise: sensor std per axis [N], [N m]; "
          "q_abs: the model's unexplained change per step, a number or (force [N], moment "
          "[N m]); q_rel: relative error of the predicted change [-]; period: dt [s].")
      .def(
          "reset",
          [](WrenchFusion& f, ArrayLike x0_in, ArrayLike P0_in) {
            const Eigen::Index n = 2 * f.k();
            const VectorArg x0 = vectorArg(x0_in, "x0", n);
            const Mat P0 = covarianceArg(P0_in, n, "P0");
            f.reset(x0, P0);
          },
          "x0"_a, "P0"_a,
          "Start from x0 (2k) with covariance P0: a number (times I), a (2k,) diagonal or a "
          "(2k, 2k) matrix.")
      .def(
          "predict",
          [](WrenchFusion& f, ArrayLike lambda_hat) {
            f.predict(vectorArg(lambda_hat, "lambda_hat", 2 * f.k()));
          },
          "lambda_hat"_a, "Time update with the model's predicted grasp wrenches (2k).")
      .def(
          "update",
          [](WrenchFusion& f, ArrayLike y, nb::handle valid) {
            const std::array<bool, 2> v = boolPairArg(valid, "valid");
            f.update(vectorArg(y, "y", 2 * f.k()), v);
          },
          "y"_a, "valid"_a = nb::make_tuple(true, true),
          "Measurement update with the readings y (2k) of the sensors marked valid (a pair of "
          "bools); an invalid sensor's rows are not read (may be NaN).")
      .def(
          "set_axis_noise",
          [](WrenchFusion& f, ArrayLike q_abs, ArrayLike sensor_noise) {
            const Eigen::Index n = 2 * f.k();
            f.setAxisNoise(vectorArg(q_abs, "q_abs", n), vectorArg(sensor_noise, "sensor_noise", n));
          },
          "q_abs"_a, "sensor_noise"_a,
          "Per-axis noise levels (2k each, > 0): the model's unexplained change per step and the "
          "readings' std [N, N m], instead of one value per kind.")
      .def_prop_ro("state", [](const WrenchFusion& f) { return Vec(f.state()); },
                   "(2k) fused lambda")
      .def_prop_ro("covariance", [](const WrenchFusion& f) { return Mat(f.covariance()); },
                   "(2k, 2k) its covariance")
      .def_prop_ro("process_noise", [](const WrenchFusion& f) { return Mat(f.processNoise()); },
                   "(2k, 2k) Q of the last predict")
      .def_prop_ro("innovation", [](const WrenchFusion& f) { return Vec(f.innovation()); },
                   "(2k) y - x_prior of the last update (0 on invalid sensors' rows)")
      .def_prop_ro("nis", &WrenchFusion::nis,
                   "normalised innovation squared of the last update (chi2 with innovation_dof)")
      .def_prop_ro("innovation_dof", &WrenchFusion::innovationDof)
      .def_prop_ro("k", &WrenchFusion::k)
      .def(
          "nees",
          [](const WrenchFusion& f, ArrayLike truth) {
            return f.nees(vectorArg(truth, "truth", 2 * f.k()));
          },
          "truth"_a,
          "Normalised estimation error squared (x - truth)^T P^-1 (x - truth) (chi2 with 2k dof).")
      .def(
          "bandwidth",
          [](const WrenchFusion& f, bool force_axis) {
            return bandwidthDict(f.bandwidth(force_axis));
          },
          "force_axis"_a = true,
          "Steady-state complementary filter of a force (or moment) axis with Q = q_abs^2: "
          "see fusion_bandwidth.");

  nb::class_<WrenchMonitor>(
      m, "WrenchMonitor",
      "Residual tests and decisions on the grasp wrenches: sensor faults (dropout, saturation, "
      "offset) from y_filtered - lambda_j, external wrenches and object changes from "
      "w - Y pi. See wrench_monitor.hpp.")
      .def(
          "__init__",
          [](WrenchMonitor* self, ArrayLike k, ArrayLike period, std::optional<ArrayLike> pi_in,
             std::optional<ArrayLike> Sigma_pi_in, ArrayLike alpha, ArrayLike persistence,
             ArrayLike force_range, ArrayLike moment_range, ArrayLike dropout_samples,
             ArrayLike settle_time, ArrayLike isolation_window, ArrayLike change_radius) {
            WrenchMonitorSettings s;
            s.k = intArg(k, "k", 1, 12, "3 planar or 6 spatial");
            s.period = numberArg(period, "period");
            s.alpha = numberArg(alpha, "alpha");
            s.persistence = intArg(persistence, "persistence", 1, 1000000, "samples");
            s.force_range = numberArg(force_range, "force_range");
            s.moment_range = numberArg(moment_range, "moment_range");
            s.dropout_samples = intArg(dropout_samples, "dropout_samples", 1, 1000000, "samples");
            s.settle_time = numberArg(settle_time, "settle_time");
            s.isolation_window = numberArg(isolation_window, "isolation_window");
            s.change_radius = numberArg(change_radius, "change_radius");
            const Vec pi = parameterVector(pi_in, "pi");
            const Mat Sigma_pi =
                Sigma_pi_in ? covarianceArg(*Sigma_pi_in, 10, "Sigma_pi") : Mat::Zero(10, 10);
            new (self) WrenchMonitor(s, pi, Sigma_pi);
          },
          "k"_a, "period"_a, nb::kw_only(), "pi"_a.none(), "Sigma_pi"_a.none() = nb::none(),
          "alpha"_a = 1e-7, "persistence"_a = 3,
          "force_range"_a = std::numeric_limits<double>::infinity(),
          "moment_range"_a = std::numeric_limits<double>::infinity(), "dropout_samples"_a = 1,
          "settle_time"_a = 0.05, "isolation_window"_a = 0.05, "change_radius"_a = 0.5,
          "k: 3 or 6; period: control period [s]; pi: the object's 10 inertial parameters (m, "
          "m c, I about the reference origin), Sigma_pi their covariance (default 0); alpha: "
          "false-alarm probability per sample and test; persistence: samples over a threshold "
          "before a decision; force_range [N], moment_range [N m]: the sensors' range per axis; "
          "dropout_samples: missing samples that make a dropout; settle_time [s]: how long an "
          "object change keeps refitting dm; isolation_window [s]: a sensor fault whose run began at "
          "most this long after an object event's start withdraws the event; change_radius [m]: "
          "where an added mass can sit (the object-change fit's prior).")
      .def(
          "update",
          [](WrenchMonitor& mon, ArrayLike t, ArrayLike y, ArrayLike y_filtered,
             ArrayLike Sigma_y, ArrayLike lambda_j, ArrayLike Sigma_j,
             std::optional<ArrayLike> b_j, nb::handle missing, std::optional<ArrayLike> Y,
             std::optional<ArrayLike> w, std::optional<ArrayLike> Sigma_w,
             std::optional<ArrayLike> R) {
            const int k = mon.settings().k;
            const Eigen::Index n = 2 * k;
            WrenchMonitorInput in(k);
            in.t = numberArg(t, "t");
            in.missing = boolPairArg(missing, "missing");
            const VectorArg yv = vectorArg(y, "y", n), yf = vectorArg(y_filtered, "y_filtered", n),
                            lj = vectorArg(lambda_j, "lambda_j", n);
            checkSize(yv, n, "y", "2k raw sensor readings");
            checkSize(yf, n, "y_filtered", "2k filtered sensor readings");
            detail::checkVector(lj, n, "lambda_j", "2k joint-side wrench estimate");
            in.y = yv;
            in.y_filtered = yf;
            in.lambda_j = lj;
            const Mat Sy = covarianceArg(Sigma_y, n, "Sigma_y");
            const Mat Sj = covarianceArg(Sigma_j, n, "Sigma_j");
            checkShape(Sy, n, n, "Sigma_y");
            checkShape(Sj, n, n, "Sigma_j");
            in.Sigma_y = Sy;
            in.Sigma_j = Sj;
            if (b_j) {
              const VectorArg b = vectorArg(*b_j, "b_j", n);
              detail::checkVector(b, n, "b_j", "2k per-axis model-error bounds");
              in.b_j = b;
            }
            const bool any_object = Y || w || Sigma_w || R;
            if (any_object) {
              if (!Y || !w || !Sigma_w)
                throw InvalidArgument(std::string(!Y ? "Y" : !w ? "w" : "Sigma_w") +
                                      ": expected Y, w and Sigma_w together (the object residual "
                                      "w - Y pi), got None");
              const Mat Ym = matrixArg(*Y, "Y", 6, 10);
              checkShape(Ym, 6, 10, "Y");
              const VectorArg wv = vectorArg(*w, "w", 6);
              detail::checkVector(wv, 6, "w", "wrench of the hands on the object");
              const Mat Sw = covarianceArg(*Sigma_w, 6, "Sigma_w");
              checkShape(Sw, 6, 6, "Sigma_w");
              in.object_valid = true;
              in.Y = Ym;
              in.w = wv;
              in.Sigma_w = Sw;
              if (R) {
                const Mat Rm = matrixArg(*R, "R", 3, 3);
                detail::checkRotation(Rm, "R");
                in.R = Rm;
              }
            }
            return stateDict(mon.update(in));
          },
          nb::kw_only(), "t"_a, "y"_a, "y_filtered"_a, "Sigma_y"_a, "lambda_j"_a, "Sigma_j"_a,
          "b_j"_a.none() = nb::none(), "missing"_a = nb::make_tuple(false, false),
          "Y"_a.none() = nb::none(), "w"_a.none() = nb::none(), "Sigma_w"_a.none() = nb::none(),
          "R"_a.none() = nb::none(),
          "One sample at time t [s]: raw readings y (2k), filtered readings y_filtered (2k) with "
          "noise covariance Sigma_y (2k, 2k; its diagonal k x k blocks are read; a number or a "
          "diagonal also do), the joint side's lambda_j (2k) and Sigma_j, its per-axis error "
          "bound b_j (2k, default 0), missing (pair of bools: the sample did not arrive; its rows "
          "may be NaN); optionally the object residual's Y (6, 10), w (6), Sigma_w (6, 6) and "
          "R (3, 3, the reference frame's orientation in the world). Returns the state.")
      .def_prop_ro("state", [](const WrenchMonitor& mon) { return stateDict(mon.state()); },
                   kStateDoc)
      .def_prop_ro("parameters", [](const WrenchMonitor& mon) { return Vec(mon.parameters()); },
                   "(10) the monitor's pi (object changes absorbed)")
      .def_prop_ro("parameter_covariance",
                   [](const WrenchMonitor& mon) { return Mat(mon.parameterCovariance()); },
                   "(10, 10) Sigma_pi")
      .def_prop_ro("object_residual",
                   [](const WrenchMonitor& mon) { return Vec(mon.objectResidual()); },
                   "(6) r_o = w - Y pi of the last sample")
      .def(
          "sensor_residual",
          [](const WrenchMonitor& mon, ArrayLike sensor) {
            return Vec(mon.sensorResidual(intArg(sensor, "sensor", 0, 1, "0: a, 1: b")));
          },
          "sensor"_a, "(k) e_i = y_filtered_i - lambda_j,i of the last sample.")
      .def(
          "clear_sensor_fault",
          [](WrenchMonitor& mon, ArrayLike sensor) {
            mon.clearSensorFault(intArg(sensor, "sensor", 0, 1, "0: a, 1: b"));
          },
          "sensor"_a, "Re-arm sensor 0 (a) or 1 (b) after its fault was dealt with.")
      .def(
          "reset",
          [](WrenchMonitor& mon, std::optional<ArrayLike> pi_in,
             std::optional<ArrayLike> Sigma_pi_in) {
            if (!pi_in && !Sigma_pi_in) {
              mon.reset();
              return;
            }
            const Vec pi = parameterVector(pi_in, "pi");
            const Mat Sigma_pi =
                Sigma_pi_in ? covarianceArg(*Sigma_pi_in, 10, "Sigma_pi") : Mat::Zero(10, 10);
            mon.reset(pi, Sigma_pi);
          },
          "pi"_a.none() = nb::none(), "Sigma_pi"_a.none() = nb::none(),
          "Forget every decision; the parameters go back to those given (or the constructor's).");
}
