// Binding of whole_body.hpp: WholeBodyController. Arrays in through array_arguments.hpp (errors
// name the argument), numpy out.
#include <nanobind/eigen/dense.h>
#include <nanobind/nanobind.h>
#include <nanobind/stl/optional.h>
#include <nanobind/stl/string.h>

#include <bimanual/errors.hpp>
#include <bimanual/whole_body.hpp>

#include "array_arguments.hpp"

#include <cmath>
#include <optional>
#include <string>

namespace nb = nanobind;
using namespace nb::literals;
using namespace bimanual;
using bimanual::python::ArrayLike;
using bimanual::python::checkGiven;
using bimanual::python::gainMatrix;
using bimanual::python::matrixArg;
using bimanual::python::numberArg;
using bimanual::python::objectArg;
using bimanual::python::scalarArg;
using bimanual::python::VectorArg;
using bimanual::python::vectorArg;

/// core_bindings.cpp: the object reference as Controller.step reads it.
ObjectReference objectReferenceArg(const SystemModel& s, ArrayLike pose, ArrayLike v,
                                   ArrayLike vdot);

namespace {

using Vec = Eigen::VectorXd;
using Mat = Eigen::MatrixXd;

WholeBodyReference referenceArg(const SystemModel& s, ArrayLike pose, ArrayLike v_des,
                                ArrayLike vdot_des, std::optional<ArrayLike> com,
                                std::optional<ArrayLike> vcom, std::optional<ArrayLike> acom) {
  WholeBodyReference r;
  r.object = objectReferenceArg(s, pose, v_des, vdot_des);
  if (com) {
    r.com_task = true;
    const VectorArg c = vectorArg(*com, "com_des", 3);
    detail::checkVector(c, 3, "com_des", "3-D position");
    r.com = c;
    if (vcom) {
      const VectorArg x = vectorArg(*vcom, "vcom_des", 3);
      detail::checkVector(x, 3, "vcom_des", "3-D velocity");
      r.com_velocity = x;
    }
    if (acom) {
      const VectorArg x = vectorArg(*acom, "acom_des", 3);
      detail::checkVector(x, 3, "acom_des", "3-D acceleration");
      r.com_acceleration = x;
    }
  } else if (vcom || acom) {
    throw InvalidArgument("com_des: expected a 3-D position when vcom_des or acom_des is given, "
                          "got None");
  }
  return r;
}

}  // namespace

void bindWholeBody(nb::module_& m) {
  nb::class_<WholeBodyController>(
      m, "WholeBodyController",
      "Whole-body inverse dynamics: N >= 2 grasps of one object and M >= 0 world contacts, fixed "
      "or floating base; the projector route of eqs. (10)-(12) on the stacked constraints J_c, "
      "tasks in priority (contacts; object and CoM; posture).")
      .def(
          "__init__",
          [](WholeBodyController* self, nb::handle system_in, std::optional<ArrayLike> W_tau,
             std::optional<ArrayLike> b_tau, ArrayLike kp, ArrayLike kd, ArrayLike com_kp,
             ArrayLike com_kd, ArrayLike posture_kp, ArrayLike posture_kd,
             std::optional<ArrayLike> q_posture, ArrayLike rank_tolerance,
             ArrayLike task_damping, ArrayLike closure_tolerance, bool contact_limits,
             ArrayLike min_normal_force, std::optional<ArrayLike> torque_limits) {
            const SystemModel& s =
                objectArg<SystemModel>(system_in, "system", "a bimanual.SystemModel");
            WholeBodySettings c;
            const std::string nu = std::to_string(s.nu());
            if (W_tau) {
              c.W_tau = matrixArg(*W_tau, "W_tau", s.nu(), s.nu());
              checkGiven(c.W_tau.size(), "W_tau", "a (" + nu + ", " + nu + ") weight");
            }
            if (b_tau) {
              c.b_tau = vectorArg(*b_tau, "b_tau", s.nu());
              checkGiven(c.b_tau.size(), "b_tau", "a vector of shape (" + nu + ",)");
            }
            c.Kp = gainMatrix(kp, s.k(), "kp");
            c.Kd = gainMatrix(kd, s.k(), "kd");
            c.com_kp = numberArg(com_kp, "com_kp");
            c.com_kd = numberArg(com_kd, "com_kd");
            c.posture_kp = numberArg(posture_kp, "posture_kp");
            c.posture_kd = numberArg(posture_kd, "posture_kd");
            if (q_posture) {
              c.q_posture = vectorArg(*q_posture, "q_posture", s.nq());
              checkGiven(c.q_posture.size(), "q_posture",
                         "a configuration of shape (" + std::to_string(s.nq()) + ",)");
            }
            c.rank_tolerance = numberArg(rank_tolerance, "rank_tolerance");
            c.task_damping = numberArg(task_damping, "task_damping");
            c.closure_tolerance = numberArg(closure_tolerance, "closure_tolerance");
            c.contact_limits = contact_limits;
            c.min_normal_force = numberArg(min_normal_force, "min_normal_force");
            if (torque_limits) {  // symmetric bounds |tau_i| <= tau_max_i > 0; inf: none
              Vec tau_min;
              bimanual::python::torqueLimitsArg(*torque_limits, s.nu(), tau_min, c.tau_max);
              for (Eigen::Index i = 0; i < c.tau_max.size(); ++i) {
                if (!(tau_min[i] == -c.tau_max[i] && c.tau_max[i] > 0))
                  throw InvalidArgument(
                      "torque_limits: expected symmetric bounds > 0 (a number or a vector of "
                      "shape (" + nu + ",)), got [" + detail::fmt(tau_min[i]) + ", " +
                      detail::fmt(c.tau_max[i]) + "] at index " + std::to_string(i));
                // no bound: one that no torque reaches (the core's bounds are finite)
                if (std::isinf(c.tau_max[i])) c.tau_max[i] = kInputBound;
              }
            }
            new (self) WholeBodyController(s, c);
          },
          "system"_a.none(), "W_tau"_a = nb::none(), "b_tau"_a = nb::none(), "kp"_a = 100.0,
          "kd"_a = 20.0, "com_kp"_a = 100.0, "com_kd"_a = 20.0, "posture_kp"_a = 25.0,
          "posture_kd"_a = 10.0, "q_posture"_a = nb::none(), "rank_tolerance"_a = 1e-9,
          "task_damping"_a = 1e-3, "closure_tolerance"_a = 1e-6, "contact_limits"_a = false,
          "min_normal_force"_a = 0.0, "torque_limits"_a = nb::none(),
          "contact_limits: keep the world contacts' forces in their friction pyramids and soles "
          "(a QP over the free torques when the analytic optimum breaks one); torque_limits: "
          "|tau_i| <= bound (a number or one per actuator; inf: no bound).")
      .def(
          "try_step",
          [](WholeBodyController& c, ArrayLike q, ArrayLike v, ArrayLike pose, ArrayLike v_des,
             ArrayLike vdot_des, std::optional<ArrayLike> com, std::optional<ArrayLike> vcom,
             std::optional<ArrayLike> acom) {
            const SystemModel& s = c.system();
            const VectorArg qa = vectorArg(q, "q", s.nq()), va = vectorArg(v, "v", s.nv());
            return c.tryStep(qa, va, referenceArg(s, pose, v_des, vdot_des, com, vcom, acom));
          },
          "q"_a, "v"_a, "pose_des"_a, "v_des"_a, "vdot_des"_a, "com_des"_a = nb::none(),
          "vcom_des"_a = nb::none(), "acom_des"_a = nb::none(),
          "One step; never raises for a bad state: returns the Status (last_report says why).")
      .def(
          "step",
          [](WholeBodyController& c, ArrayLike q, ArrayLike v, ArrayLike pose, ArrayLike v_des,
             ArrayLike vdot_des, std::optional<ArrayLike> com, std::optional<ArrayLike> vcom,
             std::optional<ArrayLike> acom) {
            const SystemModel& s = c.system();
            const VectorArg qa = vectorArg(q, "q", s.nq()), va = vectorArg(v, "v", s.nv());
            return Vec(c.step(qa, va, referenceArg(s, pose, v_des, vdot_des, com, vcom, acom)));
          },
          "q"_a, "v"_a, "pose_des"_a, "v_des"_a, "vdot_des"_a, "com_des"_a = nb::none(),
          "vcom_des"_a = nb::none(), "acom_des"_a = nb::none(),
          "One step: tau (nu); raises on failure.")
      .def(
          "try_torque",
          [](WholeBodyController& c, ArrayLike a) {
            return c.tryTorque(vectorArg(a, "a", c.system().nv()));
          },
          "a"_a, "Eq. (10) and the forces for a caller's a at the last step's state.")
      .def_prop_ro("system", &WholeBodyController::system, nb::rv_policy::copy)
      .def_prop_ro("last_report", [](const WholeBodyController& c) { return c.lastReport(); })
      .def_prop_ro("tau", [](const WholeBodyController& c) { return Vec(c.tau()); })
      .def_prop_ro("a_des", [](const WholeBodyController& c) { return Vec(c.aDes()); })
      .def_prop_ro("constraint_forces",
                   [](const WholeBodyController& c) { return Vec(c.constraintForces()); },
                   "(n_c) [lambda_a; extra grasps; world contacts]")
      .def_prop_ro("grasp_forces",
                   [](const WholeBodyController& c) { return Mat(c.graspForces()); },
                   "(k, N) the object's wrench on grasps a, b, then the extra grasps")
      .def(
          "contact_force",
          [](const WholeBodyController& c, ArrayLike j) {
            return c.contactForce(bimanual::python::intArg(
                j, "j", 0, static_cast<long long>(c.system().worldContacts().size()) - 1));
          },
          "j"_a, "World contact j's force on the robot (world axes, at its frame).")
      .def(
          "contact_offset",
          [](const WholeBodyController& c, ArrayLike j) {
            return c.contactOffset(bimanual::python::intArg(
                j, "j", 0, static_cast<long long>(c.system().worldContacts().size()) - 1));
          },
          "j"_a)
      .def_prop_ro("contact_margin",
                   [](const WholeBodyController& c) {
                     const ContactMargin& mg = c.contactMargin();
                     nb::dict d;
                     d["margin"] = mg.margin;
                     d["contact"] = mg.contact;
                     d["condition"] = std::string(mg.condition);
                     return d;
                   },
                   "the contact condition closest to breaking: margin [N], contact, condition")
      .def_prop_ro("closure_residual", &WholeBodyController::closureResidual)
      .def_prop_ro("J_c", [](const WholeBodyController& c) { return Mat(c.workspace().J_c); })
      .def_prop_ro("Jdot_c_v",
                   [](const WholeBodyController& c) { return Vec(c.workspace().Jdot_c_v); })
      .def_prop_ro("M_hat",
                   [](const WholeBodyController& c) { return Mat(c.workspace().dynamics.M_hat); })
      .def_prop_ro("h_hat",
                   [](const WholeBodyController& c) { return Vec(c.workspace().dynamics.h_hat); })
      .def_prop_ro("P", [](const WholeBodyController& c) { return Mat(c.workspace().projector.P); })
      .def_prop_ro("com", [](const WholeBodyController& c) { return Vec(c.workspace().com); },
                   "the robot's CoM at the last step with a CoM task")
      .def_prop_ro("object_error",
                   [](const WholeBodyController& c) { return Vec(c.workspace().object.error); });
}
