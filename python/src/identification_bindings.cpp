// Bindings of object_identification.hpp (online identification of the held object) and
// Controller.set_object. Thin: argument conversion with names, then one call into the core.
#include <nanobind/eigen/dense.h>
#include <nanobind/nanobind.h>
#include <nanobind/stl/optional.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/vector.h>

#include <bimanual/controller.hpp>
#include <bimanual/errors.hpp>
#include <bimanual/object_identification.hpp>

#include "array_arguments.hpp"

#include <optional>
#include <string>
#include <vector>

namespace nb = nanobind;
using namespace nb::literals;
using namespace bimanual;
using bimanual::python::ArrayLike;
using bimanual::python::matrixArg;
using bimanual::python::numberArg;
using bimanual::python::objectArg;
using bimanual::python::VectorArg;
using bimanual::python::vectorArg;

namespace {

const char* kObject = "a bimanual.ObjectModel";
const char* kSystem = "a bimanual.SystemModel";

Eigen::Vector3d vec3(ArrayLike x, const char* name, const char* what) {
  const VectorArg v = vectorArg(x, name, 3);
  detail::checkVector(v, 3, name, what);
  return v;
}

Eigen::Matrix3d rotationArg(ArrayLike x, const char* name) {
  const Eigen::MatrixXd R = matrixArg(x, name, 3, 3, "a 3x3 rotation matrix of shape (3, 3)");
  detail::checkRotation(R, name);
  return R;
}

Eigen::Matrix4d rigidArg(ArrayLike x, const char* name) {
  const Eigen::MatrixXd T = matrixArg(x, name, 4, 4, "a 4x4 rigid transform of shape (4, 4)");
  detail::checkRigidTransform(T, name);
  return T;
}

InertialParameters parametersArg(ArrayLike x, const char* name) {
  const VectorArg v = vectorArg(x, name, 10, "10 inertial parameters of shape (10,)");
  detail::checkVector(v, 10, name, "10 inertial parameters (m, m c, I about the origin)");
  return v;
}

ObjectRegressorMatrix regressorArg(ArrayLike x) {
  const Eigen::MatrixXd Y = matrixArg(x, "Y", 6, 10, "a regressor of shape (6, 10)");
  if (Y.rows() != 6 || Y.cols() != 10)
    throw InvalidArgument("Y: expected a 6x10 regressor, got " + std::to_string(Y.rows()) + "x" +
                          std::to_string(Y.cols()));
  return Y;  // finite values: the identifier's own check, naming Y
}

Vector6d wrenchArg(ArrayLike x) {
  const VectorArg w = vectorArg(x, "w", 6, "a wrench (force, moment) of shape (6,)");
  if (w.size() != 6)
    throw InvalidArgument("w: expected a wrench (force, moment) of 6 entries, got " +
                          std::to_string(w.size()));
  return w;
}

nb::dict motionDict(const ObjectMotionState& m) {
  nb::dict d;
  d["R"] = nb::cast(Eigen::Matrix3d(m.R));
  d["p"] = nb::cast(Eigen::Vector3d(m.p));
  d["v_lin"] = nb::cast(Eigen::Vector3d(m.v_lin));
  d["omega"] = nb::cast(Eigen::Vector3d(m.omega));
  d["a_lin"] = nb::cast(Eigen::Vector3d(m.a_lin));
  d["alpha"] = nb::cast(Eigen::Vector3d(m.alpha));
  return d;
}

const char* kIdentifiedNames[10] = {"mass",       "com_x",      "com_y",      "com_z",
                                    "inertia_xx", "inertia_xy", "inertia_yy", "inertia_xz",
                                    "inertia_yz", "inertia_zz"};

}  // namespace

void bindIdentification(nb::module_& m) {
  m.def(
      "inertial_parameter_names",
      []() {
        std::vector<std::string> names;
        for (int i = 0; i < kInertialParameterCount; ++i)
          names.emplace_back(inertialParameterName(i));
        return names;
      },
      "Names of the 10 inertial parameters in Pinocchio's order (m, m c, I about the origin).");

  m.def(
      "parameters_from_object",
      [](nb::handle object, std::optional<ArrayLike> reference) {
        const ObjectModel& o = objectArg<ObjectModel>(object, "object", kObject);
        const Eigen::Matrix4d T =
            reference ? rigidArg(*reference, "reference") : Eigen::Matrix4d::Identity();
        return InertialParameters(parametersFromObject(o, T));
      },
      "object"_a.none(), "reference"_a = nb::none(),
      "The 10 inertial parameters (m, m c, I about the origin) of `object` in a reference frame "
      "whose placement in the object's CoM frame is `reference` (4x4; None: the CoM frame).");

  m.def(
      "object_from_parameters",
      [](ArrayLike pi, nb::handle reference) {
        return objectFromParameters(parametersArg(pi, "parameters"),
                                    objectArg<ObjectModel>(reference, "reference", kObject));
      },
      "parameters"_a, "reference"_a.none(),
      "The ObjectModel of `parameters` expressed in the CoM frame of `reference` (whose grasp "
      "placements are kept): CoM frame translated by c = h/m, inertia about the CoM by the "
      "parallel-axis theorem. InvalidArgumentError for parameters that are not physical.");

  m.def(
      "pseudo_inertia",
      [](ArrayLike pi) { return Eigen::Matrix4d(pseudoInertia(parametersArg(pi, "parameters"))); },
      "parameters"_a,
      "The 4x4 pseudo-inertia [[1/2 tr(I) 1 - I, h], [h^T, m]] (Wensing, Kim, Slotine 2017).");

  m.def(
      "consistent_parameters",
      [](ArrayLike pi, ArrayLike min_mass, ArrayLike epsilon) {
        ConsistencySettings s;
        s.min_mass = numberArg(min_mass, "min_mass");
        s.epsilon = numberArg(epsilon, "epsilon");
        ObjectIdentifierSettings check;
        check.consistency = s;
        validateIdentifierSettings(check);
        return InertialParameters(consistentParameters(parametersArg(pi, "parameters"), s));
      },
      "parameters"_a, nb::kw_only(), "min_mass"_a = 1e-6, "epsilon"_a = 1e-9,
      "The parameters projected onto the physically consistent set: the pseudo-inertia's "
      "eigenvalues clipped at epsilon, the mass raised to min_mass; the input itself when "
      "already consistent.");

  m.def(
      "is_consistent",
      [](ArrayLike pi, ArrayLike min_mass, ArrayLike epsilon) {
        ConsistencySettings s;
        s.min_mass = numberArg(min_mass, "min_mass");
        s.epsilon = numberArg(epsilon, "epsilon");
        return isConsistent(parametersArg(pi, "parameters"), s);
      },
      "parameters"_a, nb::kw_only(), "min_mass"_a = 1e-6, "epsilon"_a = 1e-9,
      "True when the pseudo-inertia has eigenvalues >= epsilon and the mass >= min_mass.");

  m.def(
      "object_regressor",
      [](ArrayLike R, ArrayLike v_lin, ArrayLike omega, ArrayLike a_lin, ArrayLike alpha,
         ArrayLike gravity) {
        ObjectRegressorMatrix Y;
        objectRegressor(rotationArg(R, "R"), vec3(v_lin, "v_lin", "3-D velocity [m/s]"),
                        vec3(omega, "omega", "3-D angular velocity [rad/s]"),
                        vec3(a_lin, "a_lin", "3-D classical acceleration [m/s^2]"),
                        vec3(alpha, "alpha", "3-D angular acceleration [rad/s^2]"),
                        vec3(gravity, "gravity", "3-D gravity [m/s^2]"), Y);
        return Eigen::MatrixXd(Y);
      },
      "R"_a, "v_lin"_a, "omega"_a, "a_lin"_a, "alpha"_a, "gravity"_a,
      "The (6, 10) regressor Y with w = Y pi: w the wrench the hands apply on the object in the "
      "reference frame (world rotation R) at its origin, force first; v_lin, a_lin the "
      "origin's world velocity and classical acceleration, omega, alpha world; gravity world.");

  m.def(
      "object_wrench_on_object",
      [](ArrayLike lambda_a, ArrayLike lambda_b, ArrayLike p_a, ArrayLike p_b, ArrayLike R,
         ArrayLike p) {
        const VectorArg la = vectorArg(lambda_a, "lambda_a", 6), lb = vectorArg(lambda_b, "lambda_b", 6);
        Vector6d w;
        objectWrenchOnObject(la, lb, vec3(p_a, "p_a", "3-D grasp point [m]"),
                             vec3(p_b, "p_b", "3-D grasp point [m]"), rotationArg(R, "R"),
                             vec3(p, "p", "3-D position of the reference origin [m]"), w);
        return Eigen::VectorXd(w);
      },
      "lambda_a"_a, "lambda_b"_a, "p_a"_a, "p_b"_a, "R"_a, "p"_a,
      "The (6,) wrench the hands apply on the object, in the reference frame (R, p) at its "
      "origin, from lambda_i (force and moment of the object on hand i, world, at p_i).");

  nb::class_<ObjectMotion>(m, "ObjectMotion",
                           "Pose, velocity and classical acceleration of a frame fixed on the "
                           "object, from hand a's forward kinematics (rigid grasp).")
      .def(
          "__init__",
          [](ObjectMotion* self, nb::handle system, ArrayLike reference_in_grasp_a) {
            new (self) ObjectMotion(objectArg<SystemModel>(system, "system", kSystem),
                                    rigidArg(reference_in_grasp_a, "reference_in_grasp_a"));
          },
          "system"_a.none(), "reference_in_grasp_a"_a,
          "`reference_in_grasp_a`: the frame's placement in grasp frame a (4x4), e.g. "
          "inverse(object.grasp_a) for the object's CoM frame.")
      .def(
          "compute",
          [](ObjectMotion& om, ArrayLike q, ArrayLike v, ArrayLike a) {
            const VectorArg qa = vectorArg(q, "q"), va = vectorArg(v, "v"), aa = vectorArg(a, "a");
            return motionDict(om.compute(qa, va, aa));
          },
          "q"_a, "v"_a, "a"_a,
          "dict with R (3, 3), p, v_lin, omega, a_lin (classical), alpha (3,) of the frame.");

  nb::class_<ObjectIdentifier>(
      m, "ObjectIdentifier",
      "Recursive least squares (information form, Gaussian prior) of the object's 10 inertial "
      "parameters in the prior's CoM frame; consistent estimate; which parameters are excited.")
      .def(
          "__init__",
          [](ObjectIdentifier* self, nb::handle prior, ArrayLike forgetting, ArrayLike force_noise,
             ArrayLike moment_noise, ArrayLike prior_mass_std, ArrayLike prior_com_std,
             ArrayLike prior_inertia_std, ArrayLike identified_ratio, ArrayLike min_mass,
             ArrayLike consistency_epsilon) {
            ObjectIdentifierSettings s;
            s.forgetting = numberArg(forgetting, "forgetting");
            s.force_noise = numberArg(force_noise, "force_noise");
            s.moment_noise = numberArg(moment_noise, "moment_noise");
            s.prior_mass_std = numberArg(prior_mass_std, "prior_mass_std");
            s.prior_com_std = numberArg(prior_com_std, "prior_com_std");
            s.prior_inertia_std = numberArg(prior_inertia_std, "prior_inertia_std");
            s.identified_ratio = numberArg(identified_ratio, "identified_ratio");
            s.consistency.min_mass = numberArg(min_mass, "min_mass");
            s.consistency.epsilon = numberArg(consistency_epsilon, "consistency_epsilon");
            new (self) ObjectIdentifier(objectArg<ObjectModel>(prior, "prior", kObject), s);
          },
          "prior"_a.none(), nb::kw_only(), "forgetting"_a = 1.0, "force_noise"_a = 1.0,
          "moment_noise"_a = 0.1, "prior_mass_std"_a = 1.0, "prior_com_std"_a = 0.1,
          "prior_inertia_std"_a = 0.1, "identified_ratio"_a = 0.1, "min_mass"_a = 1e-6,
          "consistency_epsilon"_a = 1e-9,
          "forgetting in (0, 1]; force_noise [N], moment_noise [N m]: std per axis of w; "
          "prior_*_std: the prior's stds of mass [kg], CoM [m], inertia entries [kg m^2]; a "
          "parameter is identified when its std falls below identified_ratio times the prior's.")
      .def(
          "reset",
          [](ObjectIdentifier& id, nb::handle prior) {
            id.reset(objectArg<ObjectModel>(prior, "prior", kObject));
          },
          "prior"_a.none(), "Start over from `prior` (its CoM frame is the reference frame).")
      .def(
          "update",
          [](ObjectIdentifier& id, ArrayLike Y, ArrayLike w) {
            id.update(regressorArg(Y), wrenchArg(w));
          },
          "Y"_a, "w"_a, "One sample w = Y pi + noise; InvalidArgumentError naming Y or w.")
      .def(
          "try_update",
          [](ObjectIdentifier& id, ArrayLike Y, ArrayLike w) {
            return id.tryUpdate(regressorArg(Y), wrenchArg(w));
          },
          "Y"_a, "w"_a, "update without exceptions for non-finite values: False, detail in "
          "last_report.")
      .def_prop_ro("last_report", [](const ObjectIdentifier& id) { return id.lastReport(); })
      .def_prop_ro("estimate",
                   [](const ObjectIdentifier& id) { return InertialParameters(id.estimate()); },
                   "(10) raw least-squares parameters (posterior mean)")
      .def_prop_ro(
          "consistent_estimate",
          [](const ObjectIdentifier& id) { return InertialParameters(id.consistentEstimate()); },
          "(10) the estimate projected onto the physically consistent set")
      .def_prop_ro("std",
                   [](const ObjectIdentifier& id) { return InertialParameters(id.parameterStd()); },
                   "(10) posterior std of each parameter")
      .def_prop_ro("covariance",
                   [](const ObjectIdentifier& id) { return Eigen::MatrixXd(id.covariance()); },
                   "(10, 10) posterior covariance Lambda^-1")
      .def_prop_ro("information",
                   [](const ObjectIdentifier& id) { return Eigen::MatrixXd(id.information()); },
                   "(10, 10) posterior information Lambda (prior included)")
      .def_prop_ro(
          "information_matrix",
          [](const ObjectIdentifier& id) { return Eigen::MatrixXd(id.informationMatrix()); },
          "(10, 10) information of the data alone, sum Y^T W Y (with the forgetting)")
      .def_prop_ro("information_eigenvalues",
                   [](const ObjectIdentifier& id) {
                     return InertialParameters(id.excitation().information_eigenvalues);
                   },
                   "(10) eigenvalues of information_matrix, ascending")
      .def_prop_ro("information_eigenvectors",
                   [](const ObjectIdentifier& id) {
                     return Eigen::MatrixXd(id.excitation().information_eigenvectors);
                   },
                   "(10, 10) eigenvectors (columns) of information_matrix")
      .def_prop_ro("com_std",
                   [](const ObjectIdentifier& id) { return Eigen::Vector3d(id.excitation().com_std); },
                   "(3) std of the CoM [m], first order in (m, m c)")
      .def_prop_ro(
          "identified",
          [](const ObjectIdentifier& id) {
            const IdentificationReport& r = id.excitation();
            nb::dict d;
            d[kIdentifiedNames[0]] = r.mass_identified;
            for (int i = 0; i < 3; ++i) d[kIdentifiedNames[1 + i]] = r.com_identified[i];
            for (int i = 0; i < 6; ++i) d[kIdentifiedNames[4 + i]] = r.inertia_identified[i];
            return d;
          },
          "dict name -> bool: mass, com_x, com_y, com_z, inertia_xx .. inertia_zz (about the "
          "reference origin): whether the data cut the std below identified_ratio of the prior's")
      .def_prop_ro("samples", &ObjectIdentifier::samples, "updates since the last reset")
      .def_prop_ro("prior_parameters",
                   [](const ObjectIdentifier& id) { return InertialParameters(id.priorParameters()); },
                   "(10) the prior's parameters pi0 (m c = 0: its own CoM frame)")
      .def_prop_ro("prior", [](const ObjectIdentifier& id) { return id.prior(); },
                   "the prior ObjectModel (a copy)")
      .def("object_model", &ObjectIdentifier::objectModel,
           "The ObjectModel for Controller.set_object: identified parameters from the consistent "
           "estimate, the others the prior's, grasp placements moved with the CoM.");

  // Controller.set_object: a method of the class bound in core_bindings.cpp.
  nb::handle controller = nb::type<Controller>();
  controller.attr("set_object") = nb::cpp_function(
      [](Controller& c, nb::handle object) {
        c.setObject(objectArg<ObjectModel>(object, "object", kObject));
      },
      nb::is_method(), nb::scope(controller), nb::name("set_object"), "object"_a.none(),
      "Replace the controller's object (e.g. ObjectIdentifier.object_model()); the next step "
      "uses it. InvalidArgumentError naming the field of a bad model.");
}
