// nanobind module bimanual._core: a thin, documented binding of the C++ core. numpy in, numpy
// out (copies). One call of Controller.step is one crossing into C++.
// No Pinocchio algorithm header here: it keeps this translation unit quick to compile.
#include <nanobind/eigen/dense.h>
#include <nanobind/nanobind.h>
#include <nanobind/stl/array.h>
#include <nanobind/stl/optional.h>
#include <nanobind/stl/pair.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/vector.h>

#include <bimanual/bimanual.hpp>

#include "array_arguments.hpp"

#include <Eigen/SVD>

#include <algorithm>
#include <cmath>
#include <optional>

namespace nb = nanobind;
using namespace nb::literals;

/// identification_bindings.cpp: object identification and Controller.set_object.
void bindIdentification(nb::module_& m);
void bindMonitor(nb::module_& m);  // monitor_bindings.cpp
void bindWholeBody(nb::module_& m);  // whole_body_bindings.cpp
using namespace bimanual;
using bimanual::python::ArrayLike;
using bimanual::python::checkGiven;
using bimanual::python::gainMatrix;
using bimanual::python::torqueLimitsArg;
using bimanual::python::enumArg;
using bimanual::python::intArg;
using bimanual::python::numberArg;
using bimanual::python::objectArg;
using bimanual::python::stringArg;
using bimanual::python::stringListArg;
using bimanual::python::matrixArg;
using bimanual::python::optionalVectorArg;
using bimanual::python::scalarArg;
using bimanual::python::VectorArg;
using bimanual::python::vectorArg;

using Vec = Eigen::VectorXd;
using Mat = Eigen::MatrixXd;
using CRef = Eigen::Ref<const Eigen::VectorXd>;
using CMRef = Eigen::Ref<const Eigen::MatrixXd>;

namespace {

PyObject* g_error = nullptr;
PyObject* g_invalid = nullptr;
PyObject* g_type = nullptr;
PyObject* g_unknown_frame = nullptr;
PyObject* g_model_file = nullptr;
PyObject* g_singular = nullptr;
PyObject* g_call_order = nullptr;
PyObject* g_infeasible = nullptr;

PyObject* newException(nb::module_& m, const char* name, PyObject* bases, const char* doc) {
  const std::string qualified = std::string("bimanual.") + name;
  PyObject* type = PyErr_NewExceptionWithDoc(qualified.c_str(), doc, bases, nullptr);
  Py_DECREF(bases);
  m.attr(name) = nb::handle(type);
  return type;
}

const char* kSystemWhat = "a bimanual.SystemModel";
const char* kObjectWhat = "a bimanual.ObjectModel";
const char* kContactTypeWhat =
    "a bimanual.ContactType (ContactType.RIGID, ContactType.SURFACE or ContactType.POINT)";
const char* kTaskSpaceWhat = "a bimanual.TaskSpace (TaskSpace.PLANAR or TaskSpace.SPATIAL)";
const char* kRouteWhat = "a bimanual.Route (Route.STRUCTURED or Route.PAPER)";
const char* kCostWhat = "a bimanual.CostKind (CostKind.TORQUE or CostKind.CONTACT_FORCE)";

const SystemModel& systemArg(nb::handle x, const char* name) {
  return objectArg<SystemModel>(x, name, kSystemWhat);
}
TaskSpace taskSpaceArg(nb::handle x) {
  return enumArg<TaskSpace>(x, "task_space", kTaskSpaceWhat);
}

ObjectReference planarReference(ArrayLike z_in, ArrayLike v_in, ArrayLike vdot_in) {
  const VectorArg z = vectorArg(z_in, "pose_des", 3,
                                          "a planar z = (x, y, theta) of shape (3,)"), v = vectorArg(v_in, "v_des", 3),
                  vdot = vectorArg(vdot_in, "vdot_des", 3);
  detail::checkVector(z, 3, "pose_des", "planar z = (x, y, theta)");
  detail::checkVector(v, 3, "v_des", "planar task dimension k = 3");
  detail::checkVector(vdot, 3, "vdot_des", "planar task dimension k = 3");
  return ObjectReference::planar(z, v, vdot);
}

ObjectReference spatialReference(ArrayLike pose_in, ArrayLike v_in, ArrayLike vdot_in) {
  const Mat pose = matrixArg(pose_in, "pose_des", 4, 4, "a 4x4 homogeneous pose of shape (4, 4)");
  const VectorArg v = vectorArg(v_in, "v_des", 6), vdot = vectorArg(vdot_in, "vdot_des", 6);
  detail::checkRigidTransform(pose, "pose_des");
  detail::checkVector(v, 6, "v_des", "spatial task dimension k = 6");
  detail::checkVector(vdot, 6, "vdot_des", "spatial task dimension k = 6");
  return ObjectReference::spatial(pose, v, vdot);
}

/// pose_des: a planar z (3,) or a spatial 4x4 pose.
ObjectReference anyReference(const SystemModel& s, ArrayLike pose, ArrayLike v, ArrayLike vdot) {
  if (s.taskSpace() == TaskSpace::Planar) return planarReference(pose, v, vdot);
  return spatialReference(pose, v, vdot);
}

/// A lever arm p_oi = p_o - p_i of the grasp matrix: a finite 3-vector.
Eigen::Vector3d leverArm(ArrayLike p, const char* name) {
  const VectorArg x = vectorArg(p, name, 3, "a 3-vector p_o - p_i [m] of shape (3,)");
  detail::checkVector(x, 3, name, "3-D lever arm p_o - p_i");
  return x;
}

/// G_o = [G_oa; G_ob], eq. (3), from two lever arms.
Mat graspMatrixOf(nb::handle space_in, ArrayLike p_oa, ArrayLike p_ob) {
  const TaskSpace space = taskSpaceArg(space_in);
  const int k = taskDimension(space);
  Mat G_o(2 * k, k);
  graspMatrix(space, leverArm(p_oa, "p_oa"), leverArm(p_ob, "p_ob"), G_o);
  return G_o;
}

/// Eq. (16) for a given grasp matrix and stacked force, with the checks a real-time step skips.
std::pair<Vec, Vec> forceSplit(ArrayLike G_o_in, ArrayLike lambda_in, ArrayLike tolerance_in) {
  const double rank_tolerance = numberArg(tolerance_in, "rank_tolerance");
  if (!(std::isfinite(rank_tolerance) && rank_tolerance > 0 && rank_tolerance < 1))
    throw InvalidArgument("rank_tolerance: expected a number in (0, 1), got " +
                          detail::fmt(rank_tolerance));
  const Mat G_o = matrixArg(G_o_in, "G_o", -1, -1, "a grasp matrix [G_oa; G_ob] of shape (2k, k)");
  const Eigen::Index k = G_o.cols();
  if (k == 0 || G_o.rows() != 2 * k)
    throw InvalidArgument("G_o: expected a grasp matrix [G_oa; G_ob] of shape (2k, k), k >= 1, "
                          "got shape (" + std::to_string(G_o.rows()) + ", " +
                          std::to_string(k) + ")");
  detail::checkMatrix(G_o, 2 * k, k, "G_o");
  const VectorArg lambda = vectorArg(lambda_in, "lambda_c", 2 * k, "a vector of shape (2k,)");
  detail::checkVector(lambda, 2 * k, "lambda_c", "2k = rows of G_o");
  // (G_o^T)^# = G_o (G_o^T G_o)^-1 needs G_o of full column rank k.
  const Eigen::JacobiSVD<Mat> svd(G_o);
  const auto& sigma = svd.singularValues();  // descending
  const double bound = rank_tolerance * std::max(1.0, sigma[0]);
  if (!(sigma[k - 1] > bound)) {
    const Eigen::Index rank = (sigma.array() > bound).count();
    throw InvalidArgument("G_o: expected full column rank k = " + std::to_string(k) +
                          " (a grasp matrix), got rank " + std::to_string(rank) +
                          ": smallest singular value " + detail::fmt(sigma[k - 1]) +
                          " <= rank_tolerance * max(1, largest) = " + detail::fmt(bound));
  }
  ForceDecomposition split(static_cast<int>(k));
  computeForceDecomposition(G_o, lambda, split);
  if (!split.lambda_m.allFinite() || !split.lambda_s.allFinite())
    throw SingularConfiguration("force_split: eq. (16) gave non-finite values; smallest singular "
                                "value of G_o = " + detail::fmt(sigma[k - 1]));
  return {split.lambda_m, split.lambda_s};
}

/// A 3-vector argument (checked before it becomes a fixed-size Eigen vector).
Eigen::Vector3d vector3Arg(ArrayLike x, const char* name, const char* what) {
  const VectorArg v = vectorArg(x, name, 3);
  detail::checkVector(v, 3, name, what);
  return v;
}

/// A 3x3 or 4x4 matrix argument (checked before it becomes a fixed-size Eigen matrix).
template <int N>
Eigen::Matrix<double, N, N> fixedMatrixArg(ArrayLike x, const char* name) {
  const Mat X = matrixArg(x, name, N, N);
  detail::checkMatrix(X, N, N, name);
  return X;
}

const char* kInitialEstimateChoices = "'zero', 'static_hold'";

/// initial_estimate given as a name or as an InitialEstimate.
InitialEstimate initialEstimateOf(nb::handle value) {
  if (nb::isinstance<InitialEstimate>(value)) return nb::cast<InitialEstimate>(value);
  if (nb::isinstance<nb::str>(value)) {  // a name: a wrong one is a wrong value, not type
    const std::string name = bimanual::python::stringArg(value, "initial_estimate");
    if (name == "zero") return InitialEstimate::Zero;
    if (name == "static_hold") return InitialEstimate::StaticHold;
    throw InvalidArgument(std::string("initial_estimate: expected one of ") +
                          kInitialEstimateChoices + " (or a bimanual InitialEstimate), got " +
                          nb::repr(value).c_str());
  }
  throw bimanual::python::ArgumentTypeError(std::string("initial_estimate: expected one of ") +
                        kInitialEstimateChoices + " (or a bimanual InitialEstimate), got " +
                        nb::repr(value).c_str());
}

const char* initialEstimateName(InitialEstimate e) {
  return e == InitialEstimate::StaticHold ? "static_hold" : "zero";
}

/// Checks the arguments of the reference implementations.
void checkSquareSpd(const CMRef& W, Eigen::Index n, const char* name) { detail::checkWeight(W, n, name); }

/// The free functions' matrices: at least one row and one column (Eigen's decompositions of an
/// empty matrix read out of bounds).
void checkNonEmpty(const CMRef& X, const char* name) {
  if (X.rows() == 0 || X.cols() == 0)
    throw InvalidArgument(std::string(name) + ": expected a non-empty matrix, got shape (" +
                          std::to_string(X.rows()) + ", " + std::to_string(X.cols()) + ")");
}

/// SystemModel::fromUrdfFile or fromUrdfString (`load`), with the arguments checked by name.
template <typename Load>
SystemModel fromUrdf(Load load, nb::handle source, const char* source_name, nb::handle frame_a,
                     nb::handle frame_b, nb::handle space, nb::handle object, nb::handle locked,
                     const std::optional<ArrayLike>& q_locked) {
  const std::vector<std::string> locked_names = stringListArg(locked, "locked_joints");
  Vec q_lock;
  if (q_locked) {
    q_lock = vectorArg(*q_locked, "q_locked");
    if (!locked_names.empty())  // with no joint locked, an empty q_locked is right
      checkGiven(q_lock.size(), "q_locked", "the locked joints' configuration");
  }
  return load(stringArg(source, source_name), stringArg(frame_a, "frame_a"),
              stringArg(frame_b, "frame_b"), taskSpaceArg(space),
              objectArg<ObjectModel>(object, "object", kObjectWhat), locked_names, q_lock);
}

nb::dict termsDict(const Workspace& ws) {
  nb::dict d;
  const auto& r = ws.robot;
  const auto& g = ws.grasp;
  const auto& gj = ws.grasp_jacobian;
  const auto& cd = ws.dynamics;
  const auto& p = ws.projector;
  d["M"] = Mat(r.M);
  d["h"] = Vec(r.h);
  d["J_a"] = Mat(r.J_a);
  d["J_b"] = Mat(r.J_b);
  d["J"] = Mat(r.J);
  d["Jdot_a_v"] = Vec(r.Jdot_a_v);
  d["Jdot_b_v"] = Vec(r.Jdot_b_v);
  d["v_a"] = Vec(r.v_a);
  d["v_b"] = Vec(r.v_b);
  d["p_a"] = Vec(r.p_a);
  d["p_b"] = Vec(r.p_b);
  d["R_a"] = Mat(r.R_a);
  d["R_b"] = Mat(r.R_b);
  d["p_o"] = Vec(g.p_o);
  d["R_o"] = Mat(g.R_o);
  d["z_o"] = Vec(g.z_o);
  d["v_o"] = Vec(g.v_o);
  d["p_oa"] = Vec(g.p_oa);
  d["p_ob"] = Vec(g.p_ob);
  d["G_oa"] = Mat(g.G_oa);
  d["G_ob"] = Mat(g.G_ob);
  d["G_ob_inv"] = Mat(g.G_ob_inv);
  d["Gdot_oa"] = Mat(g.Gdot_oa);
  d["Gdot_ob"] = Mat(g.Gdot_ob);
  d["G_o"] = Mat(g.G_o);
  d["closure_position_error"] = g.closure_position_error;
  d["closure_orientation_error"] = g.closure_orientation_error;
  d["G_ab"] = Mat(gj.G_ab);
  d["J_g"] = Mat(gj.J_g);
  d["Jdot_g_v"] = Vec(gj.Jdot_g_v);
  d["J_ob"] = Mat(gj.J_ob);
  d["Jdot_ob_v"] = Vec(gj.Jdot_ob_v);
  d["M_o"] = Mat(cd.M_o);
  d["h_o"] = Vec(cd.h_o);
  d["M_hat"] = Mat(cd.M_hat);
  d["h_hat"] = Vec(cd.h_hat);
  d["Q_hat"] = Mat(p.Q_hat);
  d["R_hat"] = Mat(p.R_hat);
  d["P_qr"] = Mat(p.P);
  return d;
}

const char* kTermsDoc = R"(Terms of [Shahbazi] section II at the state of the last compute_terms/step, as a dict
of numpy copies keyed by the paper's symbols (world-aligned frames, linear part first):

  M (nv, nv), h (nv)                  eq. (1); h includes the joint damping
  J_a, J_b (k, nv), J (2k, nv)        hand Jacobians
  Jdot_a_v, Jdot_b_v (k)              Jdot_i v
  v_a, v_b (k), p_a, p_b, R_a, R_b    hand velocities and placements
  p_o, R_o, z_o (k), v_o (k)          object pose and velocity, eqs. (4)-(5)
  p_oa, p_ob                          p_{o/i} = p_o - p_i
  G_oa, G_ob, G_ob_inv, Gdot_oa, Gdot_ob (k, k), G_o (2k, k)   eqs. (2)-(3)
  closure_position_error, closure_orientation_error           eq. (4) mismatch
  G_ab (k, k)                         G_oa G_ob^-1
  J_g (k, nv), Jdot_g_v (k)           grasp Jacobian, eq. (7)
  J_ob (k, nv), Jdot_ob_v (k)         object Jacobian G_ob^-1 J_b and its drift
  M_o (k, k), h_o (k)                 object dynamics, eq. (2)
  M_hat (nv, nv), h_hat (nv)          combined dynamics, eq. (8)
  Q_hat (nv, nv), R_hat (k, k), P_qr (nv-k, nv)   QR of J_g^T and the projector, eq. (11))";

}  // namespace

/// The object reference as Controller.step reads it (whole_body_bindings.cpp reads it so too).
ObjectReference objectReferenceArg(const SystemModel& s, ArrayLike pose, ArrayLike v,
                                   ArrayLike vdot) {
  return anyReference(s, pose, v, vdot);
}

void bindJointEstimation(nb::module_& m);  // joint_estimation_bindings.cpp

NB_MODULE(_core, m) {
  m.doc() = "Compiled core of bimanual: analytic closed-chain inverse dynamics ([Shahbazi]).";
  m.attr("INPUT_BOUND") = kInputBound;  // largest magnitude of any input (status.hpp)

  // --- exceptions --------------------------------------------------------------------------------
  g_error = newException(m, "BimanualError", PyTuple_Pack(1, PyExc_Exception),
                         "Root of the exceptions raised by bimanual.");
  g_invalid = newException(m, "InvalidArgumentError", PyTuple_Pack(2, g_error, PyExc_ValueError),
                           "Wrong size, non-finite value, bad weight or unknown name.");
  g_type = newException(m, "ArgumentTypeError", PyTuple_Pack(2, g_invalid, PyExc_TypeError),
                        "An argument of the wrong type (a str for a number, None for a system, "
                        "complex values): an InvalidArgumentError and a TypeError.");
  g_unknown_frame = newException(m, "UnknownFrameError", PyTuple_Pack(1, g_invalid),
                                 "A frame name the robot model does not have.");
  g_model_file = newException(m, "ModelFileError", PyTuple_Pack(1, g_invalid),
                              "A robot description that cannot be read.");
  g_singular = newException(m, "SingularConfigurationError",
                            PyTuple_Pack(2, g_error, PyExc_RuntimeError),
                            "A configuration at which the method is undefined (rank loss).");
  g_infeasible = newException(m, "LimitsInfeasibleError",
                              PyTuple_Pack(2, g_error, PyExc_RuntimeError),
                              "No torque within the controller's limits realises the object's "
                              "motion, even relaxed (Status.INFEASIBLE).");
  g_call_order = newException(m, "CallOrderError", PyTuple_Pack(2, g_error, PyExc_RuntimeError),
                              "A method called before the one it needs (compute_terms first).");
  nb::register_exception_translator([](const std::exception_ptr& p, void*) {
    try {
      std::rethrow_exception(p);
    } catch (const UnknownFrame& e) {
      PyErr_SetString(g_unknown_frame, e.what());
    } catch (const bimanual::python::ArgumentTypeError& e) {
      PyErr_SetString(g_type, e.what());
    } catch (const ModelFileError& e) {
      PyErr_SetString(g_model_file, e.what());
    } catch (const InvalidArgument& e) {
      PyErr_SetString(g_invalid, e.what());
    } catch (const SingularConfiguration& e) {
      PyErr_SetString(g_singular, e.what());
    } catch (const LimitsInfeasible& e) {
      PyErr_SetString(g_infeasible, e.what());
    } catch (const CallOrderError& e) {
      PyErr_SetString(g_call_order, e.what());
    }
  });

  // --- enums -------------------------------------------------------------------------------------
  nb::enum_<TaskSpace>(m, "TaskSpace", "Task space of the grasp: PLANAR (k = 3) or SPATIAL (k = 6).")
      .value("PLANAR", TaskSpace::Planar, "k = 3: (x, y, theta), rotations about z")
      .value("SPATIAL", TaskSpace::Spatial, "k = 6: (x, y, z, rx, ry, rz)");
  nb::enum_<CostKind>(m, "CostKind", "Cost that resolves the torque redundancy.")
      .value("TORQUE", CostKind::Torque, "1/2 tau^T W_tau tau + b_tau^T tau, eq. (13)")
      .value("CONTACT_FORCE", CostKind::ContactForce, "1/2 lambda^T W_lambda lambda, eqs. (14)-(15)");
  nb::enum_<Route>(m, "Route", "How a controller computes eqs. (10)-(15).")
      .value("STRUCTURED", Route::Structured,
             "the k-dimensional route (S square and invertible): tau = S^-T (b - J_g^T lambda_a), "
             "one QR of K^T; the default")
      .value("PAPER", Route::Paper,
             "the paper's projector route, eqs. (10)-(12), (15): the reference, and the route of "
             "an underactuated S");
  nb::enum_<InitialEstimate>(m, "InitialEstimate",
                             "H of the model-free controller before its first delayed estimate "
                             "(eq. 19) exists; by name 'zero' or 'static_hold'.")
      .value("ZERO", InitialEstimate::Zero, "H = 0: the nominal torque of eq. (17) (the paper)")
      .value("STATIC_HOLD", InitialEstimate::StaticHold,
             "the rough model's static-hold term of eq. (18) at the current q, v = 0, a = 0: "
             "(P S^T)^# P J_ob^T [-m_bar g; 0]");

  nb::enum_<Status>(m, "Status", "Outcome of Controller.try_step / ModelFreeController.try_step.")
      .value("OK", Status::Ok, "tau, lambda and a_des are valid")
      .value("SINGULAR", Status::Singular,
             "a rank test failed or a_des violates the closure constraint: no valid tau")
      .value("INVALID_INPUT", Status::InvalidInput,
             "an argument of the wrong size, non-finite, overflowing, or not a rotation")
      .value("NON_FINITE", Status::NonFinite,
             "the computation gave non-finite tau or lambda from valid inputs")
      .value("CONSTRAINED", Status::Constrained,
             "the analytic optimum broke a limit: tau, lambda are the QP optimum over the "
             "internal forces within all limits")
      .value("RELAXED", Status::Relaxed,
             "no internal force met the limits at a_des: a_des relaxed (posture, then the "
             "object's acceleration), every limit met")
      .value("INFEASIBLE", Status::Infeasible,
             "not even a relaxed a_des meets the limits: no valid tau");
  nb::enum_<Check>(m, "Check", "Which test of a step failed (StepReport.check).")
      .value("NONE", Check::None)
      .value("SIZE", Check::Size)
      .value("NON_FINITE_VALUE", Check::NonFiniteValue)
      .value("OVERFLOW", Check::Overflow)
      .value("NOT_ROTATION", Check::NotRotation)
      .value("NOT_RIGHT_HANDED", Check::NotRightHanded)
      .value("GRASP_JACOBIAN_RANK", Check::GraspJacobianRank)
      .value("TASK_RANK", Check::TaskRank)
      .value("HAND_JACOBIAN_RANK", Check::HandJacobianRank)
      .value("HAND_JACOBIAN_CONDITIONING", Check::HandJacobianConditioning)
      .value("ACTUATION_RANK", Check::ActuationRank)
      .value("NOT_CONVEX", Check::NotConvex)
      .value("CLOSURE", Check::Closure)
      .value("NON_FINITE_RESULT", Check::NonFiniteResult)
      .value("INTERNAL_FORCES", Check::InternalForces)
      .value("LIMITS", Check::Limits)
      .value("CONSTRAINT_RANK", Check::ConstraintRank);
  nb::class_<StepReport>(m, "StepReport",
                         "What the last step found (Controller.last_report): status, the failed "
                         "check, the argument or matrix at fault (what), the entry (index, col), "
                         "expected and received sizes or ranks, the offending value and the bound "
                         "it broke, the smallest QR pivot of the step; message says it in words.")
      .def_ro("status", &StepReport::status)
      .def_ro("check", &StepReport::check)
      .def_prop_ro("what", [](const StepReport& r) { return std::string(r.what); })
      .def_prop_ro("expected_words",
                   [](const StepReport& r) { return std::string(r.expected_words); })
      .def_ro("index", &StepReport::index)
      .def_ro("col", &StepReport::col)
      .def_ro("expected", &StepReport::expected)
      .def_ro("received", &StepReport::received)
      .def_ro("value", &StepReport::value)
      .def_ro("bound", &StepReport::bound)
      .def_ro("pivot", &StepReport::pivot)
      .def_prop_ro("ok", &StepReport::ok)
      .def_prop_ro("message", [](const StepReport& r) { return describe(r); },
                   "the message that step() raises for this report ('' when ok)")
      .def("__repr__", [](const StepReport& r) {
        return std::string("StepReport(status=") + toString(r.status) +
               (r.ok() ? ")" : ", message=" + describe(r) + ")");
      });

  // --- object ------------------------------------------------------------------------------------
  nb::class_<ObjectModel>(m, "ObjectModel",
                          "The rigidly held object: mass, inertia about its CoM (object frame), and "
                          "the placements (4x4) of grasp frames a and b in the object frame.")
      .def(nb::init<>())
      .def_prop_rw(
          "mass", [](const ObjectModel& o) { return o.mass; },
          [](ObjectModel& o, ArrayLike x) { o.mass = numberArg(x, "mass"); }, "m_o [kg]")
      .def_prop_rw(
          "inertia", [](const ObjectModel& o) { return o.inertia; },
          [](ObjectModel& o, ArrayLike x) { o.inertia = fixedMatrixArg<3>(x, "inertia"); },
          "(3, 3) about the CoM, object frame [kg m^2]")
      .def_prop_rw(
          "grasp_a", [](const ObjectModel& o) { return o.grasp_a; },
          [](ObjectModel& o, ArrayLike x) { o.grasp_a = fixedMatrixArg<4>(x, "grasp_a"); },
          "(4, 4) placement of grasp frame a in the object frame")
      .def_prop_rw(
          "grasp_b", [](const ObjectModel& o) { return o.grasp_b; },
          [](ObjectModel& o, ArrayLike x) { o.grasp_b = fixedMatrixArg<4>(x, "grasp_b"); },
          "(4, 4) placement of grasp frame b in the object frame")
      .def_static(
          "from_poses",
          [](ArrayLike mass, ArrayLike inertia, ArrayLike object_pose, ArrayLike hand_a_pose,
             ArrayLike hand_b_pose) {
            return ObjectModel::fromPoses(numberArg(mass, "mass"), fixedMatrixArg<3>(inertia, "inertia"),
                                          fixedMatrixArg<4>(object_pose, "object_pose"),
                                          fixedMatrixArg<4>(hand_a_pose, "hand_a_pose"),
                                          fixedMatrixArg<4>(hand_b_pose, "hand_b_pose"));
          },
          "mass"_a, "inertia"_a, "object_pose"_a, "hand_a_pose"_a, "hand_b_pose"_a,
                  "Object whose CoM frame is at object_pose (4x4, world) while the hands are at "
                  "hand_a_pose, hand_b_pose: grasp_i = object_pose^-1 hand_i_pose.")
      .def_static(
          "planar",
          [](ArrayLike mass, ArrayLike izz, ArrayLike grasp_a, ArrayLike grasp_b) {
            return ObjectModel::planar(numberArg(mass, "mass"), numberArg(izz, "izz"), vector3Arg(grasp_a, "grasp_a", "(x, y, theta)"),
                                       vector3Arg(grasp_b, "grasp_b", "(x, y, theta)"));
          },
          "mass"_a, "izz"_a, "grasp_a"_a, "grasp_b"_a,
                  "Planar object; grasp_i = (x, y, theta) of grasp frame i in the object frame.")
      .def("validate", &ObjectModel::validate, "Raise InvalidArgumentError naming a bad field.")
      .def("__repr__", [](const ObjectModel& o) {
        return "ObjectModel(mass=" + detail::fmt(o.mass) + ")";
      });

  // --- system ------------------------------------------------------------------------------------
  nb::enum_<ContactType>(m, "ContactType",
                         "A contact's rows and conditions: RIGID (k rows, bilateral), SURFACE (k "
                         "rows; unilateral, friction, centre of pressure), POINT (linear rows; "
                         "unilateral, friction).")
      .value("RIGID", ContactType::Rigid)
      .value("SURFACE", ContactType::Surface)
      .value("POINT", ContactType::Point);
  nb::class_<SystemModel>(m, "SystemModel",
                          "Two arms in one Pinocchio model, the two grasp frames, the object, the "
                          "task space, joint damping and the actuation matrix S (constant).")
      .def_static(
          "from_urdf_file",
          [](nb::handle path, nb::handle frame_a, nb::handle frame_b, nb::handle space,
             nb::handle object, nb::handle locked, std::optional<ArrayLike> q_locked) {
            return fromUrdf(&SystemModel::fromUrdfFile, path, "path", frame_a, frame_b, space, object,
                            locked, q_locked);
          },
          "path"_a.none(), "frame_a"_a.none(), "frame_b"_a.none(), "task_space"_a.none(), "object"_a.none(),
          "locked_joints"_a.none() = nb::list(), "q_locked"_a = nb::none(),
                  "Load the robot from a URDF file; locked_joints are fixed at q_locked "
                  "(None: the neutral configuration).")
      .def_static(
          "from_urdf_string",
          [](nb::handle xml, nb::handle frame_a, nb::handle frame_b, nb::handle space,
             nb::handle object, nb::handle locked, std::optional<ArrayLike> q_locked) {
            return fromUrdf(&SystemModel::fromUrdfString, xml, "xml", frame_a, frame_b, space, object,
                            locked, q_locked);
          },
          "xml"_a.none(), "frame_a"_a.none(), "frame_b"_a.none(), "task_space"_a.none(), "object"_a.none(),
          "locked_joints"_a.none() = nb::list(), "q_locked"_a = nb::none(),
                  "As from_urdf_file, from the URDF's XML text.")
      .def_static(
          "from_serialized_robot",
          [](nb::handle archive, nb::handle frame_a, nb::handle frame_b, nb::handle space,
             nb::handle object) {
            return SystemModel::fromSerializedRobot(
                stringArg(archive, "archive"), stringArg(frame_a, "frame_a"),
                stringArg(frame_b, "frame_b"), taskSpaceArg(space),
                objectArg<ObjectModel>(object, "object", kObjectWhat));
          },
          "archive"_a.none(),
                  "frame_a"_a.none(), "frame_b"_a.none(), "task_space"_a.none(), "object"_a.none(),
                  "From pinocchio.Model.saveToString() (see bimanual.from_pinocchio).")
      .def("serialized_robot", &SystemModel::serializedRobot,
           "The robot model as a Boost text archive: pinocchio.Model().loadFromString(s).")
      .def_prop_ro("nq", &SystemModel::nq)
      .def_prop_ro("nv", &SystemModel::nv)
      .def_prop_ro("k", &SystemModel::k, "constrained directions per hand (3 or 6)")
      .def_prop_ro("nu", &SystemModel::nu, "number of actuators (rows of S)")
      .def_prop_ro("task_space", &SystemModel::taskSpace)
      .def_prop_ro("frame_a", &SystemModel::frameNameA)
      .def_prop_ro("frame_b", &SystemModel::frameNameB)
      .def_prop_ro("frame_names", &SystemModel::frameNames)
      .def_prop_ro("joint_names", &SystemModel::jointNames)
      .def_prop_rw(
          "object", &SystemModel::object,
          [](SystemModel& s, nb::handle o) {
            s.setObject(objectArg<ObjectModel>(o, "object", kObjectWhat));
          },
          nb::for_setter(nb::arg("value").none()), "the ObjectModel (a copy)")
      .def_prop_rw("damping", &SystemModel::damping,
                   [](SystemModel& s, ArrayLike d) { s.setDamping(vectorArg(d, "damping", s.nv())); },
                   "(nv) viscous joint damping, h includes diag(d) v [N m s/rad]")
      .def_prop_rw("actuation", &SystemModel::actuation,
                   [](SystemModel& s, ArrayLike S) { s.setActuation(matrixArg(S, "S", -1, s.nv())); },
                   "(nu, nv) actuation matrix S of eq. (1)")
      .def_prop_rw("gravity", &SystemModel::gravity,
                   [](SystemModel& s, ArrayLike g) {
                     s.setGravity(vector3Arg(g, "gravity", "3-D linear acceleration"));
                   },
                   "(3) gravity on arms and object [m/s^2]")
      .def_prop_rw("reference_configuration", &SystemModel::referenceConfiguration,
                   [](SystemModel& s, ArrayLike q) {
                     s.setReferenceConfiguration(vectorArg(q, "reference_configuration", s.nq()));
                   },
                   "(nq) a configuration at which the chain closes (e.g. the paper's q0)")
      .def(
          "add_grasp",
          [](SystemModel& s, nb::handle frame, ArrayLike placement, nb::handle type) {
            const Eigen::Matrix4d T = fixedMatrixArg<4>(placement, "placement");
            s.addGrasp(stringArg(frame, "frame"), T,
                       enumArg<ContactType>(type, "type", kContactTypeWhat));
          },
          "frame"_a.none(), "placement"_a, "type"_a.none() = ContactType::Rigid,
          "A further grasp of the object (beyond frame_a, frame_b): a frame of the robot and its "
          "placement (4x4) in the object frame.")
      .def(
          "add_world_contact",
          [](SystemModel& s, nb::handle frame, nb::handle type, ArrayLike friction,
             ArrayLike half_length_x, ArrayLike half_length_y) {
            WorldContactSpec c;
            c.frame = stringArg(frame, "frame");
            c.type = enumArg<ContactType>(type, "type", kContactTypeWhat);
            c.friction = numberArg(friction, "friction");
            c.half_length_x = numberArg(half_length_x, "half_length_x");
            c.half_length_y = numberArg(half_length_y, "half_length_y");
            s.addWorldContact(c);
          },
          "frame"_a.none(), "type"_a.none() = ContactType::Surface, "friction"_a = 0.7,
          "half_length_x"_a = 0.1, "half_length_y"_a = 0.05,
          "A contact with the world held still at a frame of the robot (a foot, a wheel): the "
          "frame's z is the contact normal; a surface contact's sole is the rectangle of "
          "half-lengths (x, y) about the frame's origin.")
      .def_prop_ro("extra_grasps",
                   [](const SystemModel& s) {
                     nb::list out;
                     for (const auto& g : s.extraGrasps())
                       out.append(nb::make_tuple(g.frame, Mat(g.placement), g.type));
                     return out;
                   },
                   "the grasps beyond a and b: (frame, placement, type)")
      .def_prop_ro("world_contacts",
                   [](const SystemModel& s) {
                     nb::list out;
                     for (const auto& c : s.worldContacts()) {
                       nb::dict d;
                       d["frame"] = c.frame;
                       d["type"] = c.type;
                       d["friction"] = c.friction;
                       d["half_length_x"] = c.half_length_x;
                       d["half_length_y"] = c.half_length_y;
                       out.append(d);
                     }
                     return out;
                   },
                   "the contacts with the world, as dicts")
      .def_prop_ro("grasp_count", &SystemModel::graspCount, "N: 2 + the extra grasps")
      .def_prop_ro("constraint_dimension", &SystemModel::constraintDimension,
                   "rows n_c of the stacked constraint Jacobian J_c")
      .def_prop_ro("has_floating_base", &SystemModel::hasFloatingBase,
                   "the root joint is a free flyer")
      .def("neutral_configuration", &SystemModel::neutralConfiguration)
      .def(
          "hand_poses",
          [](const SystemModel& s, ArrayLike q) { return s.handPoses(vectorArg(q, "q", s.nq())); },
          "q"_a,
           "World placements (4x4, 4x4) of grasp frames a and b at q.");

  nb::class_<PlanarPaperParameters>(m, "PlanarPaperParameters",
                                    "Parameters of the planar system of [Shahbazi] section IV.")
      .def(nb::init<>())
      .def_static("paper", &PlanarPaperParameters::paper, "The printed text.")
      .def_static("authors", &PlanarPaperParameters::authors,
                  "What appear to be the authors' settings: q0 third joints -pi/6, +pi/6; third "
                  "link inertia from 1.5 kg; no gravity; damping 2 N m s/rad.")
      .def_prop_rw(
          "link_mass", [](const PlanarPaperParameters& p) { return p.link_mass; },
          [](PlanarPaperParameters& p, ArrayLike x) {
            const VectorArg v = vectorArg(x, "link_mass", 3);
            detail::checkVector(v, 3, "link_mass", "one value per link of an arm");
            for (int i = 0; i < 3; ++i) p.link_mass[i] = v[i];
          })
      .def_prop_rw(
          "link_length", [](const PlanarPaperParameters& p) { return p.link_length; },
          [](PlanarPaperParameters& p, ArrayLike x) {
            const VectorArg v = vectorArg(x, "link_length", 3);
            detail::checkVector(v, 3, "link_length", "one value per link of an arm");
            for (int i = 0; i < 3; ++i) p.link_length[i] = v[i];
          })
      .def_prop_rw(
          "link_inertia_mass", [](const PlanarPaperParameters& p) { return p.link_inertia_mass; },
          [](PlanarPaperParameters& p, ArrayLike x) {
            const VectorArg v = vectorArg(x, "link_inertia_mass", 3);
            detail::checkVector(v, 3, "link_inertia_mass", "one value per link of an arm");
            for (int i = 0; i < 3; ++i) p.link_inertia_mass[i] = v[i];
          })
      .def_prop_rw(
          "link_width", [](const PlanarPaperParameters& p) { return p.link_width; },
          [](PlanarPaperParameters& p, ArrayLike x) { p.link_width = numberArg(x, "link_width"); })
      .def_prop_rw(
          "base_x_a", [](const PlanarPaperParameters& p) { return p.base_x_a; },
          [](PlanarPaperParameters& p, ArrayLike x) { p.base_x_a = numberArg(x, "base_x_a"); })
      .def_prop_rw(
          "base_x_b", [](const PlanarPaperParameters& p) { return p.base_x_b; },
          [](PlanarPaperParameters& p, ArrayLike x) { p.base_x_b = numberArg(x, "base_x_b"); })
      .def_prop_rw(
          "q0", [](const PlanarPaperParameters& p) { return p.q0; },
          [](PlanarPaperParameters& p, ArrayLike x) {
            const VectorArg q0 = vectorArg(x, "q0", 6);
            detail::checkVector(q0, 6, "q0", "the six joints of the planar system");
            p.q0 = q0;
          })
      .def_prop_rw(
          "object_mass", [](const PlanarPaperParameters& p) { return p.object_mass; },
          [](PlanarPaperParameters& p, ArrayLike x) { p.object_mass = numberArg(x, "object_mass"); })
      .def_prop_rw(
          "object_izz", [](const PlanarPaperParameters& p) { return p.object_izz; },
          [](PlanarPaperParameters& p, ArrayLike x) { p.object_izz = numberArg(x, "object_izz"); })
      .def_prop_rw(
          "object_z0", [](const PlanarPaperParameters& p) { return p.object_z0; },
          [](PlanarPaperParameters& p, ArrayLike x) {
            p.object_z0 = vector3Arg(x, "object_z0", "planar z = (x, y, theta)");
          })
      .def_prop_rw(
          "gravity", [](const PlanarPaperParameters& p) { return p.gravity; },
          [](PlanarPaperParameters& p, ArrayLike x) { p.gravity = numberArg(x, "gravity"); })
      .def_prop_rw(
          "damping", [](const PlanarPaperParameters& p) { return p.damping; },
          [](PlanarPaperParameters& p, ArrayLike x) { p.damping = numberArg(x, "damping"); });
  m.def(
      "paper_planar_system_from",
      [](nb::handle parameters) {
        return paperPlanarSystem(objectArg<PlanarPaperParameters>(
            parameters, "parameters", "a bimanual.PlanarPaperParameters"));
      },
      "parameters"_a.none(),
        "The planar system of [Shahbazi] section IV from PlanarPaperParameters.");

  // --- reference and settings --------------------------------------------------------------------
  nb::class_<ObjectReference>(m, "ObjectReference",
                              "Reference of the object's CoM frame: pose, velocity and "
                              "acceleration (k-vectors, world, linear first).")
      .def_static("planar", &planarReference, "z_des"_a, "v_des"_a, "vdot_des"_a)
      .def_static("spatial", &spatialReference, "pose_des"_a, "v_des"_a, "vdot_des"_a)
      .def_prop_rw(
          "position", [](const ObjectReference& r) { return r.position; },
          [](ObjectReference& r, ArrayLike x) {
            r.position = vector3Arg(x, "position", "3-D position [m]");
          })
      .def_prop_rw(
          "rotation", [](const ObjectReference& r) { return r.rotation; },
          [](ObjectReference& r, ArrayLike x) {
            const Eigen::Matrix3d R = fixedMatrixArg<3>(x, "rotation");
            detail::checkRotation(R, "rotation");
            r.rotation = R;
          })
      .def_prop_rw(
          "velocity", [](const ObjectReference& r) { return r.velocity; },
          [](ObjectReference& r, ArrayLike x) {
            const VectorArg v = vectorArg(x, "velocity", r.velocity.size());
            detail::checkVector(v, r.velocity.size(), "velocity", "task dimension k");
            r.velocity = v;
          })
      .def_prop_rw(
          "acceleration", [](const ObjectReference& r) { return r.acceleration; },
          [](ObjectReference& r, ArrayLike x) {
            const VectorArg a = vectorArg(x, "acceleration", r.acceleration.size());
            detail::checkVector(a, r.acceleration.size(), "acceleration", "task dimension k");
            r.acceleration = a;
          });

  // --- limits ------------------------------------------------------------------------------------
  nb::class_<GraspContact>(m, "SurfaceContact",
                           "A flat rectangular pad with friction holding the object (linear "
                           "friction pyramids, the contact wrench cone of Caron et al. 2015) and "
                           "bounds on its normal force; SI units. None in its place: a rigid "
                           "grasp.")
      .def(
          "__init__",
          [](GraspContact* self, ArrayLike mu, ArrayLike half_x, ArrayLike half_y,
             ArrayLike f_min, ArrayLike f_max, ArrayLike offset) {
            GraspContact c;
            c.model = ContactModel::Surface;
            c.surface.mu = numberArg(mu, "mu");
            c.surface.half_x = numberArg(half_x, "half_x");
            c.surface.half_y = numberArg(half_y, "half_y");
            c.surface.f_min = numberArg(f_min, "f_min");
            c.surface.f_max = numberArg(f_max, "f_max");
            c.offset = numberArg(offset, "offset");
            c.surface.validate("contact");
            if (!(std::isfinite(c.offset) && std::abs(c.offset) <= 100.0))
              throw InvalidArgument("contact.offset: expected a distance within +-100 m, got " +
                                    detail::fmt(c.offset));
            new (self) GraspContact(c);
          },
          nb::kw_only(), "mu"_a = 0.6, "half_x"_a = 0.02, "half_y"_a = 0.02, "f_min"_a = 0.0,
          "f_max"_a = HUGE_VAL, "offset"_a = 0.0,
          "mu: friction coefficient; half_x, half_y: half sizes of the pad [m] along its x "
          "(e1) and y (e2) axes; f_min, f_max: bounds on the normal force [N] (f_max = inf: "
          "none); offset: from the grasp point to the pad's contact face along its normal [m].")
      .def_prop_ro("mu", [](const GraspContact& c) { return c.surface.mu; })
      .def_prop_ro("half_x", [](const GraspContact& c) { return c.surface.half_x; })
      .def_prop_ro("half_y", [](const GraspContact& c) { return c.surface.half_y; })
      .def_prop_ro("f_min", [](const GraspContact& c) { return c.surface.f_min; })
      .def_prop_ro("f_max", [](const GraspContact& c) { return c.surface.f_max; })
      .def_prop_ro("offset", [](const GraspContact& c) { return c.offset; })
      .def("__repr__", [](const GraspContact& g) {
        const SurfaceContact& c = g.surface;
        return "SurfaceContact(mu=" + detail::fmt(c.mu) + ", half_x=" + detail::fmt(c.half_x) +
               ", half_y=" + detail::fmt(c.half_y) + ", f_min=" + detail::fmt(c.f_min) +
               ", f_max=" + detail::fmt(c.f_max) + ", offset=" + detail::fmt(g.offset) + ")";
      });
  m.def(
      "surface_contact_inequalities",
      [](nb::handle space_in, const GraspContact& g) {
        const TaskSpace space = enumArg<TaskSpace>(space_in, "task_space",
                                                   "a TaskSpace (PLANAR or SPATIAL)");
        const SurfaceContact& c = g.surface;
        const int rows = surfaceContactRowCount(space, c);
        Eigen::MatrixXd A(rows, taskDimension(space));
        Vec b(rows);
        surfaceContactInequalities(space, c, A, b);
        nb::list names;
        for (int i = 0; i < rows; ++i) names.append(surfaceContactRowName(space, i));
        return nb::make_tuple(A, b, names);
      },
      "task_space"_a.none(), "contact"_a,
      "(A, b, row_names): A w <= b on the wrench w the pad applies on the object in the pad "
      "frame (spatial (fx, fy, fz, mx, my, mz), planar (ft, fn, m); z / n the normal into the "
      "object).");

  // --- controller --------------------------------------------------------------------------------
  nb::class_<Controller>(m, "Controller",
                         "Analytic inverse dynamics of [Shahbazi] sections II-III for one system: "
                         "eq. (21) -> eq. (10) -> eqs. (12), (2), (16).")
      .def(
          "__init__",
          [](Controller* self, nb::handle system_in, nb::handle cost,
             std::optional<ArrayLike> W_tau, std::optional<ArrayLike> b_tau,
             std::optional<ArrayLike> W_lambda, ArrayLike kp, ArrayLike kd, ArrayLike posture_kp,
             ArrayLike posture_kd, std::optional<ArrayLike> q_posture, ArrayLike rank_tolerance,
             nb::handle route, std::optional<ArrayLike> squeeze_des,
             std::optional<ArrayLike> torque_limits, nb::handle contact_a, nb::handle contact_b,
             bool relax) {
            const SystemModel& system = systemArg(system_in, "system");
            const std::string nu = std::to_string(system.nu()), k2 = std::to_string(2 * system.k());
            ControllerSettings s;
            s.cost = enumArg<CostKind>(cost, "cost", kCostWhat);
            if (W_tau) {
              s.W_tau = matrixArg(*W_tau, "W_tau", system.nu(), system.nu());
              checkGiven(s.W_tau.size(), "W_tau", "a (" + nu + ", " + nu + ") weight");
            }
            if (b_tau) {
              s.b_tau = vectorArg(*b_tau, "b_tau", system.nu());
              checkGiven(s.b_tau.size(), "b_tau", "a vector of shape (" + nu + ",)");
            }
            if (W_lambda) {
              s.W_lambda = matrixArg(*W_lambda, "W_lambda", 2 * system.k(), 2 * system.k());
              checkGiven(s.W_lambda.size(), "W_lambda", "a (" + k2 + ", " + k2 + ") weight");
            }
            s.gains.Kp = gainMatrix(kp, system.k(), "kp");
            s.gains.Kd = gainMatrix(kd, system.k(), "kd");
            s.gains.posture_kp = numberArg(posture_kp, "posture_kp");
            s.gains.posture_kd = numberArg(posture_kd, "posture_kd");
            if (q_posture) {
              s.gains.q_posture = vectorArg(*q_posture, "q_posture", system.nq());
              checkGiven(s.gains.q_posture.size(), "q_posture",
                         "a configuration of shape (" + std::to_string(system.nq()) + ",)");
            }
            s.rank_tolerance = numberArg(rank_tolerance, "rank_tolerance");
            s.route = enumArg<Route>(route, "route", kRouteWhat);
            if (squeeze_des) {
              double x = 0;
              if (scalarArg(*squeeze_des, x))
                s.squeeze_des = Eigen::VectorXd::Constant(1, x);
              else
                s.squeeze_des = vectorArg(*squeeze_des, "squeeze_des", -1,
                                          "a number or a vector of at most k numbers");
              checkGiven(s.squeeze_des.size(), "squeeze_des",
                         "a number or a vector of 1 to k numbers");
            }
            if (torque_limits)
              torqueLimitsArg(*torque_limits, system.nu(), s.limits.tau_min, s.limits.tau_max);
            for (const auto& [h, contact, name] :
                 {std::tuple{contact_a, &s.limits.contact_a, "contact_a"},
                  std::tuple{contact_b, &s.limits.contact_b, "contact_b"}}) {
              if (h.is_none()) continue;  // rigid
              *contact =
                  objectArg<GraspContact>(h, name, "a bimanual.SurfaceContact or None (rigid)");
            }
            s.limits.relax = relax;
            new (self) Controller(system, s);
          },
          "system"_a.none(), nb::kw_only(), "cost"_a.none() = CostKind::Torque, "W_tau"_a = nb::none(),
          "b_tau"_a = nb::none(), "W_lambda"_a = nb::none(), "kp"_a = 100.0, "kd"_a = 20.0,
          "posture_kp"_a = 0.0, "posture_kd"_a = 0.0, "q_posture"_a = nb::none(),
          "rank_tolerance"_a = 1e-9, "route"_a.none() = Route::Structured,
          "squeeze_des"_a = nb::none(), "torque_limits"_a = nb::none(),
          "contact_a"_a.none() = nb::none(), "contact_b"_a.none() = nb::none(), "relax"_a = true,
          "cost: CostKind.TORQUE (W_tau (nu, nu), b_tau (nu); default identity, zero) or "
          "CostKind.CONTACT_FORCE (W_lambda (2k, 2k), default identity). kp, kd: object PD gains "
          "of eq. (21), numbers or (k, k) matrices. posture_kp, posture_kd, q_posture: joint "
          "posture in the null space of the object task (nv > 2k). route: Route.STRUCTURED (the "
          "k-dimensional route where S is square and invertible, else the paper's) or "
          "Route.PAPER (eqs. (10)-(12), (15) as printed, the reference); both give the same tau "
          "and forces. squeeze_des: internal-force setpoint, a number (the squeeze, N) or the "
          "leading internal-force coordinates (internal_force_names(task_space)); the cost is "
          "minimised over the others in closed form. torque_limits: |tau_i| <= bound (a number "
          "or (nu,)), or (2, nu) rows lower, upper; contact_a, contact_b: None (rigid) or a "
          "SurfaceContact (friction cone, centre of pressure, normal force bounds); relax: "
          "change a_des (posture, then the object's acceleration) when no internal force meets "
          "the limits. A step then reports Status.CONSTRAINED, RELAXED or INFEASIBLE and "
          "limit_report says which limits bind.")
      .def_prop_ro("active_route", &Controller::activeRoute,
                   "the route the steps take (Route.PAPER for an underactuated S)")
      .def_prop_ro("system", &Controller::system, nb::rv_policy::copy)
      .def(
          "compute_terms",
          [](Controller& c, ArrayLike q, ArrayLike v) {
            c.computeTerms(vectorArg(q, "q", c.system().nq()), vectorArg(v, "v", c.system().nv()));
          },
          "q"_a, "v"_a,
           "Section II at (q, v) and the projector of eq. (11); read them with terms().")
      .def(
          "compute_robot_terms",
          [](Controller& c, ArrayLike q, ArrayLike v) {
            c.computeRobotTerms(vectorArg(q, "q", c.system().nq()),
                                vectorArg(v, "v", c.system().nv()));
          },
          "q"_a, "v"_a,
           "The Pinocchio part of section II alone at (q, v): M, h, J_a, J_b, J, Jdot_i v of "
           "eq. (1) (in terms() until the next step). The split point of a step: step(q, v, ...) "
           "is compute_robot_terms(q, v) then step_from_robot_terms(...).")
      .def(
          "step_from_robot_terms",
          [](Controller& c, ArrayLike pose, ArrayLike v_des, ArrayLike vdot_des) {
            return Vec(c.stepFromRobotTerms(anyReference(c.system(), pose, v_des, vdot_des)));
          },
          "pose_des"_a, "v_des"_a, "vdot_des"_a,
          "Everything of step() after the Pinocchio terms of the last compute_robot_terms: grasp "
          "map (2)-(5), grasp Jacobian (7), combined dynamics (8), projector (11), eq. (21), "
          "eq. (10), eqs. (12), (2), (16). Returns tau (nu); same arguments as step() without "
          "q, v. Raises CallOrderError before compute_robot_terms.")
      .def("terms", [](const Controller& c) { return termsDict(c.workspace()); }, kTermsDoc)
      .def(
          "desired_acceleration",
          [](Controller& c, ArrayLike pose, ArrayLike v, ArrayLike vdot) {
            return Vec(c.computeDesiredAcceleration(anyReference(c.system(), pose, v, vdot)));
          },
          "pose_des"_a, "v_des"_a, "vdot_des"_a,
          "Eq. (21) at the state of the last compute_terms: a_des (nv). pose_des is z = (x, y, "
          "theta) in planar mode, a 4x4 pose in spatial mode.")
      .def(
          "torque",
          [](Controller& c, ArrayLike a_des) {
            return Vec(c.computeTorque(vectorArg(a_des, "a_des", c.system().nv())));
          },
          "a_des"_a,
          "Eq. (10) under the cost for a given constraint-consistent a_des (nv), then the "
          "contact forces (12), (2) and their split (16). Returns tau (nu).")
      .def(
          "step",
          [](Controller& c, ArrayLike q, ArrayLike v, ArrayLike pose, ArrayLike v_des,
             ArrayLike vdot_des) {
            const SystemModel& s = c.system();
            return Vec(c.step(vectorArg(q, "q", s.nq()), vectorArg(v, "v", s.nv()),
                              anyReference(s, pose, v_des, vdot_des)));
          },
          "q"_a, "v"_a, "pose_des"_a, "v_des"_a, "vdot_des"_a,
          "One control step in one call: terms, eq. (21), eq. (10), eqs. (12), (2), (16). "
          "Returns tau (nu); the forces are then in lambda_c, lambda_a, ...")
      .def(
          "try_step",
          [](Controller& c, ArrayLike q, ArrayLike v, ArrayLike pose, ArrayLike v_des,
             ArrayLike vdot_des) {
            const SystemModel& s = c.system();
            const VectorArg qa = vectorArg(q, "q", s.nq()), va = vectorArg(v, "v", s.nv());
            return c.tryStep(qa, va, anyReference(s, pose, v_des, vdot_des));
          },
          "q"_a, "v"_a, "pose_des"_a, "v_des"_a, "vdot_des"_a,
          "step() without exceptions for a failing step: returns a Status (Status.OK on "
          "success) and records the detail in last_report; on failure tau, lambda_c and a_des "
          "are NaN. Arguments that are not arrays of numbers, or a reference of the wrong shape, "
          "still raise InvalidArgumentError.")
      .def_prop_ro("last_report", [](const Controller& c) { return c.lastReport(); },
                   "StepReport of the last step (or stage)")
      .def(
          "step_reference",
          [](Controller& c, ArrayLike q, ArrayLike v, nb::handle r) {
            return Vec(c.step(vectorArg(q, "q", c.system().nq()),
                              vectorArg(v, "v", c.system().nv()),
                              objectArg<ObjectReference>(r, "reference",
                                                         "a bimanual.ObjectReference")));
          },
          "q"_a, "v"_a, "reference"_a.none(), "step() with an ObjectReference.")
      .def_prop_ro("tau", [](const Controller& c) { return Vec(c.tau()); }, "(nu) eq. (10)")
      .def_prop_ro("a_des", [](const Controller& c) { return Vec(c.aDes()); }, "(nv) eq. (21)")
      .def_prop_ro("lambda_c", [](const Controller& c) { return Vec(c.lambda()); },
                   "(2k) [lambda_a; lambda_b]: forces of the object on the hands")
      .def_prop_ro("lambda_a", [](const Controller& c) { return Vec(c.lambdaA()); }, "(k) eq. (12)")
      .def_prop_ro("lambda_b", [](const Controller& c) { return Vec(c.lambdaB()); }, "(k) eq. (2)")
      .def_prop_ro("lambda_m", [](const Controller& c) { return Vec(c.lambdaMotion()); },
                   "(2k) motion-inducing part, eq. (16)")
      .def_prop_ro("lambda_s", [](const Controller& c) { return Vec(c.lambdaSqueeze()); },
                   "(2k) squeeze part, eq. (16)")
      .def_prop_ro("weight", [](const Controller& c) { return Mat(c.weight()); },
                   "(nu, nu) W used by eq. (10) in the last step")
      .def_prop_ro("tau0", [](const Controller& c) { return Vec(c.tau0()); },
                   "(nu) tau0 used by eq. (10) in the last step")
      .def_prop_ro("pose_error", [](const Controller& c) { return Vec(c.workspace().task.error); },
                   "(k) object pose error of eq. (21)")
      .def_prop_ro("contact_force_from_arms",
                   [](const Controller& c) {
                     const Workspace& ws = c.workspace();
                     HandJacobianQR f(c.system().nv(), c.system().k());
                     computeHandJacobianQR(ws.robot.J, c.settings().rank_tolerance, f);
                     Vec scratch(c.system().nv()), lambda(2 * c.system().k());
                     computeContactForceFromArms(f, ws.robot.M, ws.robot.h, c.system().actuation(),
                                                 c.aDes(), c.tau(), scratch, lambda);
                     return lambda;
                   },
                   "(2k) eq. (14) at the last step: lambda from the arms' dynamics alone")
      .def_prop_ro(
          "limit_report",
          [](const Controller& c) {
            const LimitReport& r = c.limitReport();
            nb::dict d;
            d["status"] = limitStatusName(r.status);
            nb::list binding;
            for (const BindingLimit& b : r.binding)
              binding.append(nb::make_tuple(b.limit, b.row, b.index, b.slack));
            d["binding"] = binding;
            d["qp_solves"] = r.qp_solves;
            d["qp_iterations"] = r.qp_iterations;
            d["max_violation"] = r.max_violation;
            d["worst"] = r.worst;
            d["worst_index"] = r.worst_index;
            d["torque_ratio_max"] = r.max_ratio;
            d["relax_posture"] = r.relax_posture;
            d["relax_object"] = r.relax_object;
            d["setpoint_dropped"] = r.setpoint_dropped;
            return d;
          },
          "What the limits did in the last step: status ('analytic', 'constrained', 'relaxed', "
          "'infeasible'), binding [(limit, row, index, slack)], qp_solves, qp_iterations, "
          "max_violation and worst (of the analytic optimum), torque_ratio_max (max |tau_i| / "
          "bound_i), relax_posture / relax_object (|change of a_des|), setpoint_dropped.")
      .def_prop_ro("internal_forces", [](const Controller& c) { return Vec(c.internalForces()); },
                   "(k) internal forces z of the last step: squeeze [N], then moments [N m] "
                   "(internal_force_names)")
      .def_prop_ro("internal_force_frame",
                   [](const Controller& c) {
                     const InternalForceFrame& f = c.internalForceFrame();
                     nb::dict d;
                     d["e"] = Vec(f.e);
                     d["e1"] = Vec(f.e1);
                     d["e2"] = Vec(f.e2);
                     d["length"] = f.length;
                     return d;
                   },
                   "axes of the internal forces in the object frame: e from grasp point a to b, "
                   "e1, e2 across it; length = distance of the grasp points [m]")
      .def(
          "force_family",
          [](const Controller& c) {
            const ForceFamily& f = c.forceFamily();
            nb::dict d;
            d["Z"] = Mat(f.Z);
            d["V"] = Mat(f.V);
            d["T"] = Mat(f.T);
            d["lambda_0"] = Vec(f.lambda_0);
            d["tau_0"] = Vec(f.tau_0);
            d["H"] = Mat(f.H);
            d["z_opt"] = Vec(f.z_opt);
            d["z"] = Vec(f.z);
            return d;
          },
          "The affine family of the last step over the internal forces z: lambda = lambda_0 + "
          "V z, tau = tau_0 + T z (same a_des), z = Z lambda; H the cost's Hessian in z, z_opt "
          "its optimum without setpoint or limits, z the step's internal forces.");

  // --- internal forces -----------------------------------------------------------------------------
  m.def(
      "internal_force_names",
      [](nb::handle space_in) {
        const TaskSpace space = enumArg<TaskSpace>(space_in, "task_space",
                                                   "a TaskSpace (PLANAR or SPATIAL)");
        nb::list names;
        for (int i = 0; i < taskDimension(space); ++i)
          names.append(nb::make_tuple(internalForceName(space, i), internalForceUnit(space, i)));
        return names;
      },
      "task_space"_a.none(),
      "The internal-force coordinates z of a grasp pair, in order, as (name, unit): planar "
      "(squeeze, moment_a, moment_b), spatial (squeeze, twist, bend_a1, bend_a2, bend_b1, "
      "bend_b2). squeeze = (f_a - f_b).e / 2 with f_i the force hand i applies on the object and "
      "e the unit vector from grasp point a to b (> 0: compression).");

  // --- model-free --------------------------------------------------------------------------------
  nb::class_<ModelFreeController>(
      m, "ModelFreeController",
      "Object-model-free control by time-delayed estimation, eqs. (17)-(20).")
      .def(
          "__init__",
          [](ModelFreeController* self, nb::handle system_in, ArrayLike delay_steps,
             std::optional<ArrayLike> W_tau, ArrayLike kp, ArrayLike kd, ArrayLike rank_tolerance,
             nb::handle initial_estimate, nb::handle route) {
            const SystemModel& rough_system = systemArg(system_in, "rough_system");
            ModelFreeSettings s;
            s.delay_steps = intArg(delay_steps, "delay_steps", 1, kMaxDelaySteps,
                                   "control periods of the delay L");
            s.initial_estimate = initialEstimateOf(initial_estimate);
            if (W_tau) {
              const std::string nu = std::to_string(rough_system.nu());
              s.controller.W_tau = matrixArg(*W_tau, "W_tau", rough_system.nu(), rough_system.nu());
              checkGiven(s.controller.W_tau.size(), "W_tau", "a (" + nu + ", " + nu + ") weight");
            }
            s.controller.gains.Kp = gainMatrix(kp, rough_system.k(), "kp");
            s.controller.gains.Kd = gainMatrix(kd, rough_system.k(), "kd");
            s.controller.rank_tolerance = numberArg(rank_tolerance, "rank_tolerance");
            s.controller.route = enumArg<Route>(route, "route", kRouteWhat);
            new (self) ModelFreeController(rough_system, s);
          },
          "rough_system"_a.none(), nb::kw_only(), "delay_steps"_a = 1, "W_tau"_a = nb::none(),
          "kp"_a = 100.0, "kd"_a = 20.0, "rank_tolerance"_a = 1e-9,
          "initial_estimate"_a.none() = "zero", "route"_a.none() = Route::Structured,
          "rough_system carries the rough object (rough_object_midway). The delay L is "
          "delay_steps control periods. initial_estimate: H until the first delayed estimate "
          "exists, 'zero' (default, the paper) or 'static_hold' (the rough model's static-hold "
          "torque at the current q, (P S^T)^# P J_ob^T [-m_bar g; 0]), or an InitialEstimate.")
      .def(
          "step",
          [](ModelFreeController& c, ArrayLike q, ArrayLike v, ArrayLike pose, ArrayLike v_des,
             ArrayLike vdot_des, ArrayLike a_measured) {
            const SystemModel& s = c.base().system();
            return Vec(c.step(vectorArg(q, "q", s.nq()), vectorArg(v, "v", s.nv()),
                              anyReference(s, pose, v_des, vdot_des),
                              vectorArg(a_measured, "a_measured", s.nv())));
          },
          "q"_a, "v"_a, "pose_des"_a, "v_des"_a, "vdot_des"_a, "a_measured"_a,
          "Eq. (20). a_measured: joint acceleration measured over the previous control period, "
          "e.g. (v(t) - v(t-1)) / dt from encoders (ignored at the first step). Returns tau.")
      .def(
          "try_step",
          [](ModelFreeController& c, ArrayLike q, ArrayLike v, ArrayLike pose, ArrayLike v_des,
             ArrayLike vdot_des, ArrayLike a_measured) {
            const SystemModel& s = c.base().system();
            const VectorArg qa = vectorArg(q, "q", s.nq()), va = vectorArg(v, "v", s.nv()),
                            am = vectorArg(a_measured, "a_measured", s.nv());
            return c.tryStep(qa, va, anyReference(s, pose, v_des, vdot_des), am);
          },
          "q"_a, "v"_a, "pose_des"_a, "v_des"_a, "vdot_des"_a, "a_measured"_a,
          "step() without exceptions for a failing step: a Status, the detail in last_report.")
      .def_prop_ro("last_report", [](const ModelFreeController& c) { return c.lastReport(); },
                   "StepReport of the last step")
      .def("reset", &ModelFreeController::reset, "Forget the delayed estimates.")
      .def_prop_ro("tau", [](const ModelFreeController& c) { return Vec(c.tau()); })
      .def_prop_ro("a_des", [](const ModelFreeController& c) { return Vec(c.aDes()); })
      .def_prop_ro("lambda_predicted",
                   [](const ModelFreeController& c) { return Vec(c.lambdaPredicted()); },
                   "(2k) predicted [lambda_a; lambda_b], eq. (14)")
      .def_prop_ro("estimate", [](const ModelFreeController& c) { return Vec(c.estimate()); },
                   "(nu) H(t - L) used in the last step, eq. (19)")
      .def_prop_ro("estimate_ready", &ModelFreeController::estimateReady)
      .def_prop_ro("active_route", &ModelFreeController::activeRoute)
      .def_prop_ro("delay_steps", &ModelFreeController::delaySteps)
      .def_prop_ro("initial_estimate",
                   [](const ModelFreeController& c) {
                     return std::string(initialEstimateName(c.initialEstimate()));
                   },
                   "'zero' or 'static_hold': H before estimate_ready")
      .def("terms", [](const ModelFreeController& c) { return termsDict(c.base().workspace()); },
           "Section II terms with the rough object (see Controller.terms).");
  m.def(
      "rough_object_midway",
      [](nb::handle system_in, ArrayLike q_in, ArrayLike mass, ArrayLike inertia_diagonal,
         std::optional<ArrayLike> rotation) {
        const SystemModel& system = systemArg(system_in, "system");
        Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
        if (rotation) {
          R = fixedMatrixArg<3>(*rotation, "rotation");
          detail::checkRotation(R, "rotation");
        }
        const VectorArg q = vectorArg(q_in, "q", system.nq());
        detail::checkVector(q, system.nq(), "q", "model.nq");
        const Eigen::Vector3d d =
            vector3Arg(inertia_diagonal, "inertia_diagonal", "principal moments [kg m^2]");
        // Principal moments of a body: positive, each at most the sum of the other two.
        if (!(d.minCoeff() > 1e-12 * std::max(1.0, d.maxCoeff())) || !(d[0] <= d[1] + d[2] && d[1] <= d[0] + d[2] &&
                                     d[2] <= d[0] + d[1]))
          throw InvalidArgument(
              "inertia_diagonal: expected principal moments > 0, each at most the sum of the "
              "other two (a rigid body), got (" + detail::fmt(d[0]) + ", " + detail::fmt(d[1]) +
              ", " + detail::fmt(d[2]) + ")");
        return roughObjectMidway(system, q, numberArg(mass, "mass"), d, R);
      },
      "system"_a.none(), "q"_a, "mass"_a, "inertia_diagonal"_a, "rotation"_a = nb::none(),
        "Rough object for the model-free controller: CoM midway between the grasp points at q.");

  // --- reference implementations (tests, inspection) --------------------------------------------
  m.def(
      "projector_pseudo_inverse",
      [](ArrayLike J_g_in) {
        const Mat J_g = matrixArg(J_g_in, "J_g");
        checkNonEmpty(J_g, "J_g");
        detail::checkMatrix(J_g, J_g.rows(), J_g.cols(), "J_g");
        return projectorPseudoInverse(J_g);
      },
      "J_g"_a, "P_J = I - J_g^+ J_g (footnote of section III-A).");
  m.def(
      "projector_dynamically_consistent",
      [](ArrayLike J_g_in, ArrayLike M_hat_in) {
        const Mat J_g = matrixArg(J_g_in, "J_g"), M_hat = matrixArg(M_hat_in, "M_hat");
        checkNonEmpty(J_g, "J_g");
        detail::checkMatrix(J_g, J_g.rows(), J_g.cols(), "J_g");
        checkSquareSpd(M_hat, J_g.cols(), "M_hat");
        Mat P = projectorDynamicallyConsistent(J_g, M_hat);
        if (!P.allFinite())
          throw SingularConfiguration(
              "J_g: expected full row rank (J_g M_hat^-1 J_g^T invertible), got a projector with "
              "non-finite entries: J_g is rank deficient");
        return P;
      },
      "J_g"_a, "M_hat"_a,
      "P_M = I - J_g^T (J_g M_hat^-1 J_g^T)^-1 J_g M_hat^-1 (footnote of section III-A).");
  m.def(
      "weighted_pseudo_inverse",
      [](ArrayLike A_in, ArrayLike W_in) {
        const Mat A = matrixArg(A_in, "A"), W = matrixArg(W_in, "W");
        checkNonEmpty(A, "A");
        detail::checkMatrix(A, A.rows(), A.cols(), "A");
        checkSquareSpd(W, A.cols(), "W");
        return weightedPseudoInverse(A, W);
      },
      "A"_a, "W"_a, "A^# = W^-1/2 (A W^-1/2)^+ (eq. 10), symmetric square root, any rank.");
  m.def(
      "torque_with_projector",
      [](ArrayLike P_in, ArrayLike S_in, ArrayLike M_hat_in, ArrayLike h_hat_in, ArrayLike a_in,
         ArrayLike W_in, ArrayLike tau0_in) {
        const Mat P = matrixArg(P_in, "P"), S = matrixArg(S_in, "S"),
                  M_hat = matrixArg(M_hat_in, "M_hat"), W = matrixArg(W_in, "W");
        const VectorArg h_hat = vectorArg(h_hat_in, "h_hat"), a = vectorArg(a_in, "a"),
                        tau0 = vectorArg(tau0_in, "tau0");
        const Eigen::Index nv = S.cols(), nu = S.rows();
        checkNonEmpty(S, "S");
        checkNonEmpty(P, "P");
        detail::checkMatrix(S, nu, nv, "S");
        detail::checkMatrix(P, P.rows(), nv, "P");
        detail::checkMatrix(M_hat, nv, nv, "M_hat");
        detail::checkVector(h_hat, nv, "h_hat", "columns of S (nv)");
        detail::checkVector(a, nv, "a", "columns of S (nv)");
        checkSquareSpd(W, nu, "W");
        detail::checkVector(tau0, nu, "tau0", "rows of S (nu)");
        return torqueWithProjector(P, S, M_hat, h_hat, a, W, tau0);
      },
      "P"_a, "S"_a, "M_hat"_a, "h_hat"_a, "a"_a, "W"_a, "tau0"_a,
      "Eq. (10) for any projector P through the reference weighted inverse.");
  // --- equations as functions -------------------------------------------------------------------
  m.def("grasp_matrix", &graspMatrixOf, "task_space"_a.none(), "p_oa"_a, "p_ob"_a,
        "Grasp matrix G_o = [G_oa; G_ob] (2k, k) of [Shahbazi] eq. (3), v_i = G_oi v_o, from the "
        "lever arms p_oa = p_o - p_a and p_ob = p_o - p_b (the object's CoM relative to each grasp "
        "point, world axes [m], array-likes of shape (3,)). Planar (k = 3): G_oi = [[1, 0, p_y], "
        "[0, 1, -p_x], [0, 0, 1]] (z ignored); spatial (k = 6): [[I, [p]x], [0, I]]. The same code "
        "as the controller's terms()['G_o'].");
  m.def("force_split", &forceSplit, "G_o"_a, "lambda_c"_a, nb::kw_only(),
        "rank_tolerance"_a = 1e-9,
        "Motion and squeeze parts of a stacked contact force, [Shahbazi] eq. (16): lambda_m = "
        "(G_o^T)^# G_o^T lambda_c, lambda_s = lambda_c - lambda_m, (G_o^T)^# = G_o (G_o^T G_o)^-1; "
        "G_o^T lambda_s = 0. G_o (2k, k), lambda_c (2k,). Returns (lambda_m, lambda_s). Raises "
        "InvalidArgumentError for a wrong shape, a non-finite value or G_o of rank below k "
        "(smallest singular value <= rank_tolerance * max(1, largest)).");

  m.def(
      "log3",
      [](ArrayLike R_in) {
        const Mat R = matrixArg(R_in, "R", 3, 3);
        detail::checkRotation(R, "R");
        return log3(R);
      },
      "R"_a, "Rotation vector of a rotation matrix (angle in [0, pi]).");

  bindIdentification(m);  // identification_bindings.cpp (after Controller: adds set_object)
  bindMonitor(m);
  bindJointEstimation(m);
  bindWholeBody(m);
}
