"""An independent physics engine as the plant: MuJoCo, the object a free body welded to both hands.

The model is built from the scenario's own URDF (so robot and controller share only the file):

- the URDF is rewritten for MuJoCo's importer: ``package://`` paths point into the
  example-robot-data share folder, ``.dae`` meshes (no decoder) are dropped, locked joints become
  fixed joints with their locked value baked into the joint origin, and
  ``<mujoco><compiler fusestatic="false" discardvisual="false" strippath="false"/></mujoco>`` keeps
  the fixed-joint frames (the hands) as bodies of their own;
- joint damping, armature, friction loss and limits are removed (the controller's model has none;
  the scenario's viscous damping is set back explicitly), contacts are disabled;
- the object is a free body at its CoM with the object's mass and inertia; a site on each hand at
  the grasp frame and a site on the object at each grasp placement; two ``weld`` equalities
  (site to site, torquescale 1) with the scenario's ``solref`` / ``solimp``;
- one ``motor`` actuator (gear 1, unlimited) per free joint: the controller's torque.

The welds are soft: MuJoCo's constraint force follows a spring-damper reference of time constant
solref[0] and damping ratio solref[1], with impedance solimp; a time constant below two time
steps is unstable (NaN). The choice solref = (0.002, 1), solimp = (0.9999, 0.9999, 0.001) at a
0.5 ms step is the study's (``simulate.agreement_study``, table in report.md). Measured on
baxter_box (2 s): closure error 6e-8 m; max|f_hat - f| / max|f| = 0.0215 over the run, 7e-5
once the welds have loaded (t >= 0.2 s). With MuJoCo's usual solimp d = 0.99 the weld keeps 1 %
compliance at zero violation (R = (1 - d)/d diag(A)), and the internal (squeeze) force, to which
the closed chain is stiff, loads only as the weld is violated: ~100 % error at the start, 3e-3
settled. The time step changes the settled agreement little (0.25-1 ms); the time constant sets
the closure error (~ solref[0]^2 times the acceleration).

The contact wrench is read without reconstructing MuJoCo's constraint-row conventions: the weld
rows' generalised force on the object's free joint, J_obj^T f (efc_J, dense), is the force (world
axes) and the moment (body axes, about the CoM) that weld i applies on the object. The object
applies the opposite on hand i; moved to the grasp point p_i:

    f_i = -F_i,   m_i = -(M_i + (p_o - p_i) x F_i)

which is the controller's lambda_i (world-aligned at the grasp point, linear first). A static
hold checks it against the object's weight (tests/python/test_scenarios.py).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin

from bimanual._core import InvalidArgumentError, TaskSpace
from bimanual.systems import example_robot_data_dir, to_pinocchio

try:
    import mujoco
except ImportError as e:  # pragma: no cover - depends on the environment
    raise ImportError("the MuJoCo plant needs MuJoCo: pip install mujoco==4.0.1") from e


def _rpy_of(R: np.ndarray) -> tuple[float, float, float]:
    r = pin.rpy.matrixToRpy(R)
    return float(r[0]), float(r[1]), float(r[2])


def mujoco_urdf(urdf_path: Path, locked: dict[str, float]) -> str:
    """The URDF's text rewritten for MuJoCo's importer (see the module docstring)."""
    share = example_robot_data_dir().parent.parent  # .../share
    tree = ET.parse(urdf_path)
    root = tree.getroot()
    for link in root.iter("link"):
        for tag in ("visual", "collision"):
            for el in list(link.findall(tag)):
                mesh = el.find("geometry/mesh")
                if mesh is not None and mesh.get("filename", "").lower().endswith(".dae"):
                    link.remove(el)
                elif mesh is not None:
                    fn = mesh.get("filename")
                    if fn.startswith("package://"):
                        mesh.set("filename", str(share / fn[len("package://"):]))
                    elif not Path(fn).is_absolute():
                        mesh.set("filename", str((urdf_path.parent / fn).resolve()))
    for joint in root.iter("joint"):
        name = joint.get("name")
        if name in locked:
            value = locked[name]
            kind = joint.get("type")
            origin = joint.find("origin")
            if origin is None:
                origin = ET.SubElement(joint, "origin")
            xyz = np.array([float(x) for x in origin.get("xyz", "0 0 0").split()])
            rpy = [float(x) for x in origin.get("rpy", "0 0 0").split()]
            R = pin.rpy.rpyToMatrix(*rpy)
            axis_el = joint.find("axis")
            axis = np.array([float(x) for x in (axis_el.get("xyz") if axis_el is not None else "1 0 0").split()])
            axis = axis / np.linalg.norm(axis)
            if kind in ("revolute", "continuous"):
                R = R @ pin.exp3(value * axis)
            elif kind == "prismatic":
                xyz = xyz + R @ (value * axis)
            joint.set("type", "fixed")
            origin.set("xyz", " ".join(f"{x:.17g}" for x in xyz))
            origin.set("rpy", " ".join(f"{x:.17g}" for x in _rpy_of(R)))
            for tag in ("limit", "axis", "dynamics", "mimic", "safety_controller"):
                for el in joint.findall(tag):
                    joint.remove(el)
    for el in root.findall("mujoco"):
        root.remove(el)
    mj = ET.SubElement(root, "mujoco")
    ET.SubElement(mj, "compiler", fusestatic="false", discardvisual="false", strippath="false",
                  balanceinertia="false")
    return ET.tostring(root, encoding="unicode")


_AXES = {"JointModelRX": (1.0, 0.0, 0.0), "JointModelRY": (0.0, 1.0, 0.0),
         "JointModelRZ": (0.0, 0.0, 1.0)}


def _body_name(joint_name: str) -> str:
    return f"{joint_name}_body"


def spec_from_pinocchio(model) -> "mujoco.MjSpec":
    """A MuJoCo model of a Pinocchio model of revolute joints: one body per joint, its placement,
    inertia and hinge axis copied (used for built-in systems that have no URDF)."""
    spec = mujoco.MjSpec()
    bodies = {0: spec.worldbody}
    for j in range(1, model.njoints):
        joint = model.joints[j]
        kind = joint.shortname()
        if kind in _AXES:
            axis = np.array(_AXES[kind])
        elif kind == "JointModelRevoluteUnaligned":
            axis = np.asarray(joint.extract().axis)
        else:
            raise InvalidArgumentError(
                f"joint {model.names[j]!r}: expected a revolute joint, got {kind}")
        M = model.jointPlacements[j]
        body = bodies[model.parents[j]].add_body()
        body.name = _body_name(model.names[j])
        body.pos = M.translation
        body.quat = pin.Quaternion(M.rotation).coeffs()[[3, 0, 1, 2]]
        inertia = model.inertias[j]
        body.mass = float(inertia.mass)
        body.ipos = np.asarray(inertia.lever)
        body.iquat = np.array([1.0, 0.0, 0.0, 0.0])
        I = np.asarray(inertia.inertia)
        body.fullinertia = [I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]]
        body.explicitinertial = True
        hinge = body.add_joint()
        hinge.name = model.names[j]
        hinge.type = int(mujoco.mjtJoint.mjJNT_HINGE)
        hinge.axis = axis
        bodies[j] = body
    return spec


class MujocoPlant:
    """The scenario's robot and object in MuJoCo; the same interface as plant.ClosedChainPlant:
    ``reset``, ``step``, ``hold``, ``forward``, ``q_arms``, ``v_arms``, ``a_arms``,
    ``object_pose()``, ``contact_force`` (12), ``closure_position_error`` [m],
    ``closure_orientation_error`` [rad]."""

    name = "mujoco"

    def __init__(self, built, step_s: float = 1e-3, solref=(0.002, 1.0),
                 solimp=(0.9999, 0.9999, 0.001), visual_sticks: bool = True):
        s = built.scenario
        system = built.system
        self.built, self.system = built, system
        self.step_s = float(step_s)
        if solref[0] < 2 * step_s - 1e-15:
            raise InvalidArgumentError(
                f"solref: expected a time constant >= 2 step_s = {2 * step_s:g} s, got {solref[0]:g}")
        if s.robot.urdf is not None:
            locked = {j: s.robot.q_locked.get(j, 0.0) for j in s.robot.locked_joints}
            spec = mujoco.MjSpec.from_string(mujoco_urdf(s.robot.urdf, locked))
        else:  # a built-in system (the planar paper system): from its Pinocchio model
            spec = spec_from_pinocchio(to_pinocchio(system))
        spec.modelname = s.name
        opt = spec.option
        opt.timestep = self.step_s
        opt.gravity = np.asarray(system.gravity, dtype=float)
        opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
        opt.jacobian = int(mujoco.mjtJacobian.mjJAC_DENSE)
        opt.integrator = int(mujoco.mjtIntegrator.mjINT_EULER)
        for j in spec.joints:
            j.damping = np.zeros(3)  # (3) in MuJoCo 4: damping, then nonlinear terms
            j.armature = 0.0
            j.frictionloss = 0.0
            j.limited = int(mujoco.mjtLimited.mjLIMITED_FALSE)
            j.actfrclimited = int(mujoco.mjtLimited.mjLIMITED_FALSE)
        for g in spec.geoms:
            g.contype, g.conaffinity = 0, 0
        names = list(system.joint_names)
        damping = np.asarray(system.damping, dtype=float)  # (nv), 1-DoF joints
        for i, jn in enumerate(names):
            if spec.joint(jn) is None:
                raise InvalidArgumentError(f"joint {jn!r}: not in the MuJoCo model of {s.robot.urdf}")
            spec.joint(jn).damping = np.array([damping[i], 0.0, 0.0])
            act = spec.add_actuator()
            act.name = f"motor_{jn}"
            act.target = jn
            act.trntype = int(mujoco.mjtTrn.mjTRN_JOINT)
            act.gear[0] = 1.0
            act.ctrllimited = int(mujoco.mjtLimited.mjLIMITED_FALSE)
            act.forcelimited = int(mujoco.mjtLimited.mjLIMITED_FALSE)

        # Grasp frames: the Pinocchio frame's placement in its parent body. With fusestatic off the
        # URDF link of the frame is a MuJoCo body whose frame is the link frame.
        obj = system.object
        ga, gb = np.asarray(obj.grasp_a), np.asarray(obj.grasp_b)
        hands = []
        robot = to_pinocchio(system)
        for frame_name, tag in ((system.frame_a, "a"), (system.frame_b, "b")):
            body = spec.body(frame_name)
            placement = None
            if body is None or s.robot.urdf is None:  # a frame on a joint's body
                frame = robot.frames[robot.getFrameId(frame_name)]
                body = spec.body(_body_name(robot.names[frame.parentJoint]))
                placement = frame.placement
            if body is None:
                raise InvalidArgumentError(
                    f"frame {frame_name!r}: expected a URDF link (a MuJoCo body) of that name")
            site = body.add_site()
            if placement is not None:
                site.pos = placement.translation
                site.quat = pin.Quaternion(placement.rotation).coeffs()[[3, 0, 1, 2]]
            site.name = f"hand_{tag}"
            site.size = [0.01, 0.01, 0.01]
            site.rgba = [0.9, 0.2, 0.2, 1.0]
            hands.append(site)

        T_o0 = np.asarray(built.T_o0)
        ob = spec.worldbody.add_body()
        ob.name = "object"
        ob.pos = T_o0[:3, 3]
        ob.quat = pin.Quaternion(T_o0[:3, :3]).coeffs()[[3, 0, 1, 2]]
        ob.ipos = np.zeros(3)  # the body frame is the CoM frame (set explicitly: not the default)
        ob.iquat = np.array([1.0, 0.0, 0.0, 0.0])
        ob.mass = float(obj.mass)
        I = np.asarray(obj.inertia, dtype=float)
        if system.task_space == TaskSpace.PLANAR:
            # a planar object has only I_zz; out-of-plane moments never act (the welds keep the
            # motion planar), so give MuJoCo a valid body: I_xx = I_yy = I_zz
            izz = I[2, 2]
            I = np.diag([izz, izz, izz])
        ob.fullinertia = [I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]]
        ob.explicitinertial = True
        fj = ob.add_freejoint()
        fj.name = "object_free"
        for G, tag in ((ga, "a"), (gb, "b")):
            site = ob.add_site()
            site.name = f"object_{tag}"
            site.pos = G[:3, 3]
            site.quat = pin.Quaternion(G[:3, :3]).coeffs()[[3, 0, 1, 2]]
            site.size = [0.01, 0.01, 0.01]
        size = s.object.size
        if size is None:  # draw a slab between the grasp points
            size = (max(abs(ga[0, 3] - gb[0, 3]), 0.05), max(abs(ga[1, 3] - gb[1, 3]), 0.05), 0.05)
        if size is not None:
            g = ob.add_geom()
            g.type = int(mujoco.mjtGeom.mjGEOM_BOX)
            g.size = 0.5 * np.array(size)
            g.rgba = [0.85, 0.6, 0.25, 0.8]
            g.contype, g.conaffinity = 0, 0
            g.mass = 0.0
            g.density = 0.0
        for tag in ("a", "b"):
            eq = spec.add_equality()
            eq.name = f"weld_{tag}"
            eq.type = int(mujoco.mjtEq.mjEQ_WELD)
            eq.objtype = int(mujoco.mjtObj.mjOBJ_SITE)
            eq.name1, eq.name2 = f"hand_{tag}", f"object_{tag}"
            eq.solref = list(solref)
            eq.solimp = list(solimp) + [0.5, 2.0]
            # eq.data keeps its default: torquescale 1; anchor and relpose are unused by site welds.
        if visual_sticks:
            self._add_sticks(spec)
        self.spec = spec
        self.model = spec.compile()
        self.data = mujoco.MjData(self.model)
        m = self.model
        self._qadr = np.array([m.jnt_qposadr[m.joint(n).id] for n in names])
        self._dadr = np.array([m.jnt_dofadr[m.joint(n).id] for n in names])
        self._act = np.array([m.actuator(f"motor_{n}").id for n in names])
        jo = m.joint("object_free").id
        self._oq, self._od = m.jnt_qposadr[jo], m.jnt_dofadr[jo]
        self._obody = m.body("object").id
        self._eq = [m.equality(f"weld_{t}").id for t in ("a", "b")]
        self._hand_sites = [m.site(f"hand_{t}").id for t in ("a", "b")]
        self._obj_sites = [m.site(f"object_{t}").id for t in ("a", "b")]
        self.S = np.asarray(system.actuation, dtype=float)
        self._ctrl = np.zeros(m.nu)
        self.reset(built.q0)

    def _add_sticks(self, spec) -> None:
        """Visual capsules from each body to its children and sites (the .dae meshes were
        dropped)."""
        for body in spec.bodies:
            if body.name in ("world", "object"):
                continue
            for p in [np.asarray(c.pos, dtype=float) for c in body.bodies] + [
                    np.asarray(st.pos, dtype=float) for st in body.sites]:
                if np.linalg.norm(p) < 1e-3:
                    continue
                g = body.add_geom()
                g.type = int(mujoco.mjtGeom.mjGEOM_CAPSULE)
                g.fromto = np.concatenate([np.zeros(3), p])
                g.size = [0.02, 0, 0]
                g.rgba = [0.35, 0.45, 0.6, 1.0]
                g.contype, g.conaffinity = 0, 0
                g.group = 1
                g.mass = 0.0
                g.density = 0.0

    # --- state -------------------------------------------------------------------------------
    def reset(self, q_arms: np.ndarray) -> None:
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        d.qpos[self._qadr] = np.asarray(q_arms, dtype=float)
        T_a, _ = self.system.hand_poses(np.asarray(q_arms, dtype=float))
        T_o = np.asarray(T_a) @ np.linalg.inv(np.asarray(self.system.object.grasp_a))
        d.qpos[self._oq:self._oq + 3] = T_o[:3, 3]
        d.qpos[self._oq + 3:self._oq + 7] = pin.Quaternion(T_o[:3, :3]).coeffs()[[3, 0, 1, 2]]
        d.ctrl[:] = 0.0
        mujoco.mj_forward(m, d)
        self.t = 0.0
        self.contact_force = np.full(12, np.nan)
        self.closure_position_error = 0.0
        self.closure_orientation_error = 0.0
        self.closure_position_error_max = 0.0
        self.closure_orientation_error_max = 0.0

    @property
    def q(self) -> np.ndarray:
        return self.data.qpos.copy()

    @property
    def q_arms(self) -> np.ndarray:
        return self.data.qpos[self._qadr].copy()

    @property
    def v_arms(self) -> np.ndarray:
        return self.data.qvel[self._dadr].copy()

    @property
    def a_arms(self) -> np.ndarray:
        return self.data.qacc[self._dadr].copy()

    def object_pose(self) -> np.ndarray:
        """4x4 placement of the object's CoM frame at the current state (from qpos)."""
        qo = self.data.qpos[self._oq:self._oq + 7]
        T = np.eye(4)
        T[:3, 3] = qo[:3]
        T[:3, :3] = pin.Quaternion(qo[3], qo[4], qo[5], qo[6]).toRotationMatrix()
        return T

    # --- dynamics ----------------------------------------------------------------------------
    def _set_torque(self, tau: np.ndarray) -> None:
        tau_joint = self.S.T @ np.asarray(tau, dtype=float)  # (nv_r)
        self.data.ctrl[self._act] = tau_joint

    def _read_constraints(self) -> None:
        """Weld wrenches and closure errors from the last forward pass (kinematics of its state)."""
        m, d = self.model, self.data
        J = d.efc_J.reshape(d.nefc, m.nv)
        R_o = d.xmat[self._obody].reshape(3, 3)
        p_o = d.xipos[self._obody]
        lam = np.empty(12)
        for i, eq in enumerate(self._eq):
            rows = np.flatnonzero((d.efc_type == int(mujoco.mjtConstraint.mjCNSTR_EQUALITY))
                                  & (d.efc_id == eq))
            gen = J[rows][:, self._od:self._od + 6].T @ d.efc_force[rows]  # (6) on the free joint
            F = gen[:3]  # world axes
            M = R_o @ gen[3:]  # body axes -> world, about the CoM
            p_i = d.site_xpos[self._hand_sites[i]]
            lam[6 * i:6 * i + 3] = -F
            lam[6 * i + 3:6 * i + 6] = -(M + np.cross(p_o - p_i, F))
        self.contact_force = lam
        pos = ori = 0.0
        for hs, os_ in zip(self._hand_sites, self._obj_sites):
            pos = max(pos, float(np.linalg.norm(d.site_xpos[hs] - d.site_xpos[os_])))
            Rh = d.site_xmat[hs].reshape(3, 3)
            Ro = d.site_xmat[os_].reshape(3, 3)
            ori = max(ori, float(np.linalg.norm(pin.log3(Rh.T @ Ro))))
        self.closure_position_error, self.closure_orientation_error = pos, ori
        self.closure_position_error_max = max(self.closure_position_error_max, pos)
        self.closure_orientation_error_max = max(self.closure_orientation_error_max, ori)

    def forward(self, tau: np.ndarray) -> None:
        """MuJoCo's forward dynamics at the current state under ``tau``: sets ``contact_force``,
        the closure errors and ``a_arms``."""
        self._set_torque(tau)
        mujoco.mj_forward(self.model, self.data)
        self._read_constraints()

    def step(self, tau: np.ndarray) -> None:
        """One time step under ``tau``. Afterwards ``contact_force``, ``a_arms`` and the closure
        errors are those of the state the step left from (mj_step = forward + integrate)."""
        self._set_torque(tau)
        mujoco.mj_step(self.model, self.data)
        self._read_constraints()
        self.t += self.step_s

    def hold(self, tau: np.ndarray, n_steps: int) -> None:
        self._set_torque(tau)
        for _ in range(n_steps):
            mujoco.mj_step(self.model, self.data)
            self.t += self.step_s
        if n_steps:
            self._read_constraints()

    # --- checks ------------------------------------------------------------------------------
    def mass_matrix_and_bias(self) -> tuple[np.ndarray, np.ndarray]:
        """(M (nv_r, nv_r), h (nv_r)) of the arms at the current state, in the controller's joint
        order (without the object), to compare with Pinocchio's."""
        m, d = self.model, self.data
        mujoco.mj_forward(m, d)
        M = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, M) if _fullm_takes_data() else mujoco.mj_fullM(m, M, d.M)
        idx = self._dadr
        return M[np.ix_(idx, idx)], d.qfrc_bias[idx].copy()


def _fullm_takes_data() -> bool:
    return int(mujoco.__version__.split(".")[0]) >= 4
