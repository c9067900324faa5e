"""An independent physics engine as the plant: MuJoCo (model: ``bimanual.sim.mujoco_model``).

The welds are soft: MuJoCo's constraint force follows a spring-damper reference of time constant
solref[0] and damping ratio solref[1], with impedance solimp; a time constant below two time
steps is unstable (NaN). With MuJoCo's usual solimp d = 0.99 the weld keeps 1 % compliance at
zero violation (R = (1 - d)/d diag(A)), and the internal (squeeze) force, to which the closed
chain is stiff, loads only as the weld is violated; d = 0.9999 (the default) is MuJoCo's maximum.
The time constant sets the closure error (~ solref[0]^2 times the acceleration). The study of
``bimanual.study.weld_study`` measures both.

The contact wrench is read without reconstructing MuJoCo's constraint-row conventions: the weld
rows' generalised force on the object's free joint, J_obj^T f (efc_J, dense), is the force (world
axes) and the moment (body axes, about the CoM) that weld i applies on the object. The object
applies the opposite on hand i; moved to the grasp point p_i:

    f_i = -F_i,   m_i = -(M_i + (p_o - p_i) x F_i)

which is the controller's lambda_i (world-aligned at the grasp point, linear first; the plane
keeps (f_x, f_y, m_z)). A static hold checks it against the object's weight (tests).

Surface grasps ([grasp] contact = "surface", ``bimanual.sim.mujoco_model``): the contact rows of
pad i's contact points give its wrench the same way, for either friction cone. lambda_i is then
everything between hand i and the object: pad i's contacts, and the temporary weld of hand i
while it is active. Each ``PeriodRecord.extras`` holds, at the end of the hold (t_(k+1)):

- ``pad_lambda`` (2, 6): the pads' contact wrench alone, in lambda's convention (the object on
  pad i, world axes, at grasp point i; pad i applies the opposite on the object);
- ``normal_force`` (2) [N]: the force of pad i on the object along the pad's normal n_i
  (> 0: pressing; n_a = +e, n_b = -e, ``bimanual.sim.pads``);
- ``pad_contacts`` (2): contact points of each pad with the object;
- ``released`` (bool): the temporary welds are off (from ``weld_release_s`` on);
- ``slip_m`` (2, 3) [m], pad frames (t1, t2, n): how far the object's point that was at the
  centre of pad i's surface at the release has moved in pad i's frame (sliding along t1, t2;
  compression along n); ``slip_position_m`` (2) its length; ``slip_angle_rad`` (2) the rotation of
  the object in pad i's frame since the release, |log3(R_0^T R)| (NaN before the release). The
  point on the face, not the CoM: a rotation of 1 mrad alone moves the CoM of ``baxter_box``
  0.24 mm in a pad's frame;
- ``dropped`` (bool): since the release, a pad has had no contact point with the object at some
  plant step (latched).

Wrist force/torque sensors (``bimanual.sim.mujoco_model``): MuJoCo's ``force`` and ``torque``
sensors on site s_i report ``cfrc_int`` of the site's body B_i moved to the site, in site axes:
the wrench (f_s, t_s) that the wrist applies on the subtree S_i beyond the sensor (the sign is
checked against the weld wrench in the tests). Newton-Euler for S_i gives what the object applies
on hand i, the reading compensated for the weight and inertia of the hand beyond the sensor:

    w_S = sum_{b in S_i} ( I_b a_b + v_b x* (I_b v_b) )    (com-based: about c = subtree_com of
                                                             the root, world axes)
    f_i = F(w_S) - R_s f_s
    m_i = M(w_S) + (c - p_i) x F(w_S) - ( R_s t_s + (p_s - p_i) x R_s f_s )

with MuJoCo's body inertias I_b (``cinert``), velocities v_b (``cvel``) and accelerations a_b
(``cacc``, from ``mj_rnePostConstraint``, which the sensors trigger; its world acceleration is -g,
so I_b a_b holds the weight), R_s, p_s the site's frame and p_i grasp point i. This is lambda_i
(planar rows (f_x, f_y, m_z)); ``PeriodRecord.extras["ft_ideal"]`` (2, k) holds it at t_(k+1).
The driver's errors are ``bimanual.sim.sensors``'.

Imperfections and events ([plant], the controller's model knows none of them):

- joint Coulomb and viscous friction (``bimanual.sim.mujoco_model``);
- ``torque_noise``: one N(0, std^2) draw per joint and control period, added to the commanded
  torque and held with it;
- ``torque_delay_s``: the (noisy) command of each plant step reaches the joints round(delay /
  step_s) plant steps later (a ring buffer; until then the first command acts);
- a push F(t) on the object at its CoM (``xfrc_applied``) from ``push_time_s`` for
  ``push_duration_s``, constant or F sin(pi (t - t0) / duration), evaluated at the start of each
  plant step; ``extras["push_force"]`` (3) is the push at t_(k+1);
- a point mass dm added at ``mass_change_time_s`` at offset r from the CoM (object frame): the
  object body's mass, CoM (dm r / (m + dm)) and inertia (parallel axes, then principal axes) are
  changed in the model, and ``mj_setConst`` recomputes the derived constants. The object's frame
  (``PlantState.T_o``, the controller's object frame) stays where it was; its CoM moves. The
  first plant step from then on carries it; ``extras["object_mass"]`` is the mass at t_(k+1).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from bimanual._core import InvalidArgumentError, TaskSpace
from bimanual.sim.mujoco_model import build_spec, mujoco
from bimanual.sim.plant import PeriodRecord, PlantState, SimulationDiverged
from bimanual.sim.settings import GraspSettings, PlantSettings
from bimanual.sim.spatial import (PLANAR_ROWS, added_point_mass, pose, principal_axes,
                                  quaternion_wxyz, rotation_from_wxyz)

#: MuJoCo's constraint types of contact rows.
_CONTACT_ROWS = tuple(int(getattr(mujoco.mjtConstraint, f"mjCNSTR_CONTACT_{c}"))
                      for c in ("FRICTIONLESS", "PYRAMIDAL", "ELLIPTIC"))
#: MuJoCo's warnings that mean the state is no longer a simulation of the robot.
_DIVERGENCE_WARNINGS = ("mjWARN_BADQACC", "mjWARN_BADQPOS", "mjWARN_BADQVEL")


class MujocoPlant:
    """The setup's robot and object in MuJoCo; implements ``bimanual.sim.plant.Plant``."""

    name = "mujoco"
    contact_names = ("a", "b")

    def __init__(self, setup, settings: PlantSettings | None = None, sticks: bool = True):
        settings = settings if settings is not None else setup.plant
        m = settings.mujoco
        self.settings, self.setup, self.system = settings, setup, setup.system
        self.step_s = float(settings.step_s)
        if not (np.isfinite(self.step_s) and 0 < self.step_s <= 1e-2):
            raise InvalidArgumentError(f"step_s: expected a step in (0, 0.01] s, got {self.step_s!r}")
        self.grasp = getattr(setup, "grasp", None) or GraspSettings()
        self.surface = self.grasp.contact == "surface"
        for name in ("weld_solref",) + (("contact_solref",) if self.surface else ()):
            if not getattr(m, name)[0] >= 2 * self.step_s - 1e-15:
                raise InvalidArgumentError(
                    f"{name}: expected a time constant >= 2 step_s = {2 * self.step_s:g} s "
                    f"(MuJoCo's stability limit), got {getattr(m, name)[0]:g} s")
        if self.surface and self.system.task_space == TaskSpace.PLANAR:
            raise InvalidArgumentError("[grasp] contact = 'surface': expected a spatial system "
                                       "(the planar system's object is held by welds only)")
        self.spec = build_spec(setup, self.step_s, m, sticks, settings)
        self.model = self.spec.compile()
        self.data = mujoco.MjData(self.model)
        md = self.model
        self.floating = bool(self.system.has_floating_base)
        names = list(self.system.joint_names)[1 if self.floating else 0:]  # 1-DoF joints
        self._qadr = np.array([md.jnt_qposadr[md.joint(n).id] for n in names])
        self._dadr = np.array([md.jnt_dofadr[md.joint(n).id] for n in names])
        self._act = np.array([md.actuator(f"motor_{n}").id for n in names])
        self._jv = np.arange(6 if self.floating else 0, self.system.nv)  # their velocity indices
        self._base = None
        if self.floating:  # the free joint and the world contacts (bimanual.sim.mujoco_floor)
            from bimanual.sim.mujoco_floor import FreeBase, contact_geom_name

            self._base = FreeBase(md)
            n_w = len(self.system.world_contacts)
            self._floor_geoms = [md.geom(contact_geom_name(i)).id for i in range(n_w)]
            self._floor_sites = [md.site(f"{contact_geom_name(i)}_frame").id for i in range(n_w)]
            self._holds = [md.equality(f"hold_{n}").id for n in names]
        jo = md.joint("object_free").id
        self._oq, self._od = md.jnt_qposadr[jo], md.jnt_dofadr[jo]
        self._obody = md.body("object").id
        # the welds between hand i and the object (rigid: always on; surface: until the release)
        welds = {md.equality(i).name: i for i in range(md.neq)}
        self._eq = [welds.get(f"weld_{t}", -1) for t in ("a", "b")]
        self._temporary = list(welds.values()) if self.surface else []
        self._hand_sites = [md.site(f"hand_{t}").id for t in ("a", "b")]
        if self.surface:
            self._pad_geoms = np.array([md.geom(f"pad_{t}").id for t in ("a", "b")])
            self._pad_bodies = [md.body(f"pad_{t}").id for t in ("a", "b")]
            self.pad_face_distance = np.array([
                float(md.geom_pos[g][2] + md.geom_size[g][2] - settings.mujoco.pad_penetration)
                for g in self._pad_geoms])  # (2) [m] grasp point to the face, along n_i
        self._obj_sites = [md.site(f"object_{t}").id for t in ("a", "b")]
        self._rows = PLANAR_ROWS if self.system.task_space == TaskSpace.PLANAR else np.arange(6)
        self.S = np.asarray(self.system.actuation, dtype=float)
        self._init_sensors()
        self._init_imperfections(settings)
        self.reset(setup.q0)

    def _init_sensors(self) -> None:
        md = self.model
        self._ft_sites = [md.site(f"ft_{t}").id for t in ("a", "b")]
        self._ft_adr = [(md.sensor_adr[md.sensor(f"ft_{t}_force").id],
                         md.sensor_adr[md.sensor(f"ft_{t}_torque").id]) for t in ("a", "b")]
        self.ft_bodies = [int(md.site_bodyid[s]) for s in self._ft_sites]  #: B_a, B_b

        def beyond(b: int, root: int) -> bool:
            while b > 0 and b != root:
                b = int(md.body_parentid[b])
            return b == root

        self._ft_subtrees = [np.array([b for b in range(md.nbody) if beyond(b, B)])
                             for B in self.ft_bodies]  # S_a, S_b

    def _init_imperfections(self, p: PlantSettings) -> None:
        """The torque delay's and the mass change's constants (see the module docstring)."""
        nu = self.S.shape[0]
        self._delay = int(round(p.torque_delay_s / self.step_s))  # [plant steps]
        if not (np.isfinite(p.torque_delay_s) and 0 <= p.torque_delay_s <= 1.0):
            raise InvalidArgumentError(f"torque_delay_s: expected a delay in [0, 1] s, got "
                                       f"{p.torque_delay_s!r}")
        self._ring = np.zeros((max(self._delay, 1), len(self._dadr)))  # (D, nv_r) commands
        if not (np.isfinite(p.torque_noise) and p.torque_noise >= 0):
            raise InvalidArgumentError(f"torque_noise: expected a std >= 0 N m, got "
                                       f"{p.torque_noise!r}")
        self._nu = nu
        push = np.asarray(p.push_force, dtype=float)
        if push.shape != (3,) or not np.all(np.isfinite(push)):
            raise InvalidArgumentError(f"push_force: expected 3 finite numbers [N], got "
                                       f"{p.push_force!r}")
        if not (p.push_time_s >= 0 and np.isfinite(p.push_duration_s) and p.push_duration_s > 0):
            raise InvalidArgumentError(f"push_time_s, push_duration_s: expected >= 0 and > 0 s, "
                                       f"got {p.push_time_s!r}, {p.push_duration_s!r}")
        md, ob = self.model, self._obody
        self._inertial0 = (float(md.body_mass[ob]), md.body_ipos[ob].copy(),
                           md.body_iquat[ob].copy(), md.body_inertia[ob].copy())
        self._inertial1 = None
        if np.isfinite(p.mass_change_time_s) and p.mass_change_kg != 0.0:
            mass, com, iquat, moments = self._inertial0
            R = rotation_from_wxyz(iquat)
            m1, c1, I1 = added_point_mass(mass, com, R @ np.diag(moments) @ R.T, p.mass_change_kg,
                                          p.mass_change_offset)
            self._inertial1 = (m1, c1, *principal_axes(I1))

    # --- the protocol ----------------------------------------------------------------------
    def reset(self, q: np.ndarray) -> None:
        q = np.asarray(q, dtype=float)
        nq = self.system.nq
        if q.shape != (nq,) or not np.all(np.isfinite(q)):
            raise InvalidArgumentError(f"q: expected {nq} finite values, got shape {q.shape}")
        mujoco.mj_resetData(self.model, self.data)
        T_a, _ = self.system.hand_poses(q)
        self.set_configuration(q, np.asarray(T_a) @ np.linalg.inv(np.asarray(self.system.object.grasp_a)))
        self.data.ctrl[:] = 0.0
        self.t = 0.0
        self.released, self.dropped, self._X0 = False, False, None
        if self.surface and self.grasp.weld_release_s <= 0.0:
            self._release()
        self._set_inertial(self._inertial0)
        self.mass_changed = False
        self._rng = np.random.default_rng(self.settings.seed)  # the torque noise
        self._ring_filled, self._ring_i = False, 0
        if self.floating:
            self._settle()
        mujoco.mj_forward(self.model, self.data)

    def _settle(self) -> None:
        """The robot standing still: joints held at q0 by their equalities, it settles on its
        contacts for SETTLE_S; then the joints are released and the velocities zeroed."""
        from bimanual.sim.mujoco_floor import SETTLE_S

        m, d = self.model, self.data
        d.eq_active[self._holds] = 1
        for _ in range(int(round(SETTLE_S / self.step_s))):
            mujoco.mj_step(m, d)
        d.eq_active[self._holds] = 0
        d.qvel[:] = 0.0
        d.time = 0.0

    def state(self) -> PlantState:
        d = self.data
        qo = d.qpos[self._oq:self._oq + 7]
        return PlantState(t=self.t, q=self._q(), v=self._v(),
                          T_o=pose(rotation_from_wxyz(qo[3:]), qo[:3]))

    def _q(self) -> np.ndarray:
        """The robot's configuration in Pinocchio's convention (free flyer: p, x y z w)."""
        q = self.data.qpos[self._qadr]
        return np.concatenate([self._base.get_q(self.data), q]) if self.floating else q.copy()

    def _v(self) -> np.ndarray:
        v = self.data.qvel[self._dadr]
        return np.concatenate([self._base.get_v(self.data), v]) if self.floating else v.copy()

    def _a(self) -> np.ndarray:
        a = self.data.qacc[self._dadr]
        return np.concatenate([self._base.get_a(self.data), a]) if self.floating else a.copy()

    def hold(self, tau: np.ndarray, n_steps: int) -> PeriodRecord:
        m, d, p = self.model, self.data, self.settings
        v0 = self._v()
        tau = np.asarray(tau, dtype=float)
        if p.torque_noise > 0:
            tau = tau + p.torque_noise * self._rng.standard_normal(tau.shape)
        command = (self.S.T @ tau)[self._jv]  # the 1-DoF joints' torques (no base actuator)
        worst = [0.0, 0.0]
        release_s = self.grasp.weld_release_s - 0.5 * self.step_s  # the first step from then on
        mass_s = p.mass_change_time_s - 0.5 * self.step_s
        for i in range(n_steps):
            if self.surface and not self.released and self.t >= release_s:
                self._release()
            if self._inertial1 is not None and not self.mass_changed and self.t >= mass_s:
                self._set_inertial(self._inertial1)
                self.mass_changed = True
            d.ctrl[self._act] = self._delayed(command)
            d.xfrc_applied[self._obody, :3] = self.push_force(self.t)
            mujoco.mj_step(m, d)  # forward + integrate: efc_* and qacc belong to the state it left
            self.t += self.step_s
            if i == 0:
                lam_after, a_after = self._hand_wrenches(), self._a()
                world_after = self._world_wrenches() if self.floating else None
            worst = np.maximum(worst, self._closure())
            if self.released and not self.dropped:
                self.dropped = bool(np.any(self._pad_contacts() == 0))
        d.xfrc_applied[self._obody, :3] = self.push_force(self.t)
        mujoco.mj_forward(m, d)  # the state of t_(k+1) under the same torque
        worst = np.maximum(worst, self._closure())
        bad = [w for w in _DIVERGENCE_WARNINGS if d.warning[int(getattr(mujoco.mjtWarning, w))].number > 0]
        if bad:  # MuJoCo met NaN or huge accelerations (it would otherwise reset itself silently)
            raise SimulationDiverged(f"MuJoCo warns {', '.join(bad)} at t = {self.t:.4g} s")
        floor = ({"world_forces_after": world_after, "world_forces_end": self._world_wrenches()}
                 if self.floating else {})
        return PeriodRecord(lambda_after=lam_after, lambda_end=self._hand_wrenches(), a_after=a_after,
                            a_end=self._a(),
                            a_mean=(self._v() - v0) / (n_steps * self.step_s),
                            closure_position=float(worst[0]), closure_orientation=float(worst[1]),
                            extras={**(self.grasp_record() if self.surface else {}),
                                    "ft_ideal": self.ft_ideal(),
                                    "push_force": d.xfrc_applied[self._obody, :3].copy(),
                                    "object_mass": float(m.body_mass[self._obody]), **floor})

    def _world_wrenches(self) -> np.ndarray:
        """(n_w) the floor's forces on the robot at its world contacts (the controller's rows)."""
        from bimanual.sim.mujoco_floor import contact_wrenches

        return contact_wrenches(self.model, self.data, self.system, self._floor_geoms,
                                self._floor_sites)

    # --- sensors, imperfections, events ----------------------------------------------------
    def ft_ideal(self) -> np.ndarray:
        """(2, k) the wrist sensors' readings of the last forward pass compensated for the hand
        beyond them: lambda_i by a route of its own (see the module docstring)."""
        m, d = self.model, self.data
        lam = np.empty((2, 6))
        for i in range(2):
            S, site = self._ft_subtrees[i], self._ft_sites[i]
            I, v = d.cinert[S], d.cvel[S]  # (n, 10), (n, 6)
            w = (_mul_inert(I, d.cacc[S]) + _cross_force(v, _mul_inert(I, v))).sum(axis=0)  # (6)
            c = d.subtree_com[m.body_rootid[self.ft_bodies[i]]]
            R_s, p_s = d.site_xmat[site].reshape(3, 3), d.site_xpos[site]
            fa, ta = self._ft_adr[i]
            f_s, t_s = R_s @ d.sensordata[fa:fa + 3], R_s @ d.sensordata[ta:ta + 3]  # world axes
            p_i = d.site_xpos[self._hand_sites[i]]
            lam[i, :3] = w[3:] - f_s
            lam[i, 3:] = w[:3] + np.cross(c - p_i, w[3:]) - (t_s + np.cross(p_s - p_i, f_s))
        return lam[:, self._rows]

    def ft_readings(self) -> np.ndarray:
        """(2, 6) MuJoCo's raw sensor readings (f_s, t_s), site axes, about the site."""
        d = self.data
        return np.array([np.concatenate([d.sensordata[fa:fa + 3], d.sensordata[ta:ta + 3]])
                         for fa, ta in self._ft_adr])

    def push_force(self, t: float) -> np.ndarray:
        """(3) [N] the push on the object at time t, world axes (zero outside its interval)."""
        p = self.settings
        s = t - p.push_time_s
        if not (0.0 <= s < p.push_duration_s):
            return np.zeros(3)
        F = np.asarray(p.push_force, dtype=float)
        return F * np.sin(np.pi * s / p.push_duration_s) if p.push_profile == "half_sine" else F

    def _delayed(self, command: np.ndarray) -> np.ndarray:
        """The command that reaches the joints at this plant step (ring buffer of D steps)."""
        if self._delay == 0:
            return command
        if not self._ring_filled:  # before the first command has arrived, the first one acts
            self._ring[:] = command
            self._ring_filled = True
        out = self._ring[self._ring_i].copy()
        self._ring[self._ring_i] = command
        self._ring_i = (self._ring_i + 1) % self._delay
        return out

    def _set_inertial(self, inertial) -> None:
        m, ob = self.model, self._obody
        if float(m.body_mass[ob]) == inertial[0] and np.array_equal(m.body_ipos[ob], inertial[1]):
            return
        m.body_mass[ob], m.body_ipos[ob], m.body_iquat[ob], m.body_inertia[ob] = inertial
        mujoco.mj_setConst(m, mujoco.MjData(m))  # scratch data: the state is untouched

    # --- helpers ---------------------------------------------------------------------------
    def set_configuration(self, q: np.ndarray, T_o: np.ndarray) -> None:
        """Put the arms at q and the object at T_o (4, 4), kinematics only (for rendering)."""
        d = self.data
        if self.floating:
            self._base.set_q(d, q[:7])
            q = q[7:]
        d.qpos[self._qadr] = q
        d.qpos[self._oq:self._oq + 3] = T_o[:3, 3]
        d.qpos[self._oq + 3:self._oq + 7] = quaternion_wxyz(T_o[:3, :3])
        mujoco.mj_kinematics(self.model, d)

    def _wrench(self, rows: np.ndarray, i: int) -> np.ndarray:
        """(6) what the object applies on hand i through the constraint rows ``rows`` of the last
        forward pass: the controller's convention (world axes, at grasp point i, linear first)."""
        m, d = self.model, self.data
        J = d.efc_J.reshape(d.nefc, m.nv)
        R_o = d.xmat[self._obody].reshape(3, 3)
        p_o = d.xpos[self._obody]  # the free joint: the body frame (the CoM until a mass change)
        gen = J[rows][:, self._od:self._od + 6].T @ d.efc_force[rows]  # (6) on the free joint
        F, M = gen[:3], R_o @ gen[3:]  # world axes; body axes -> world, about p_o
        p_i = d.site_xpos[self._hand_sites[i]]
        return -np.concatenate([F, M + np.cross(p_o - p_i, F)])

    def _weld_rows(self, i: int) -> np.ndarray:
        d = self.data
        if self._eq[i] < 0:
            return np.zeros(0, dtype=int)
        return np.flatnonzero((d.efc_type == int(mujoco.mjtConstraint.mjCNSTR_EQUALITY))
                              & (d.efc_id == self._eq[i]))

    def _pad_rows(self, i: int) -> np.ndarray:
        d = self.data
        rows = np.flatnonzero(np.isin(d.efc_type, _CONTACT_ROWS))
        geoms = d.contact.geom[d.efc_id[rows]] if rows.size else np.zeros((0, 2), dtype=int)
        return rows[np.any(geoms == self._pad_geoms[i], axis=1)]

    def _hand_wrenches(self) -> np.ndarray:
        """(2, k) hand i's weld and (surface) pad i's contacts, the controller's convention."""
        lam = np.empty((2, 6))
        for i in range(2):
            rows = self._weld_rows(i)
            if self.surface:
                rows = np.concatenate([rows, self._pad_rows(i)])
            lam[i] = self._wrench(rows, i)
        return lam[:, self._rows]

    def pad_wrenches(self) -> np.ndarray:
        """(2, 6) the pads' contact wrenches of the last forward pass, lambda's convention."""
        return np.array([self._wrench(self._pad_rows(i), i) for i in range(2)])

    def pad_poses(self) -> list[np.ndarray]:
        """[(4, 4)] the pad frames now (origin at the grasp point, z = n_i into the object)."""
        d = self.data
        return [pose(d.xmat[b].reshape(3, 3), d.xpos[b]) for b in self._pad_bodies]

    def _object_in_pads(self) -> list[np.ndarray]:
        T_o = self.state().T_o
        return [np.linalg.inv(T_p) @ T_o for T_p in self.pad_poses()]

    def _pad_contacts(self) -> np.ndarray:
        """(2) contact points of each pad with the object (the state of the last forward pass)."""
        g = self.data.contact.geom  # (ncon, 2)
        return np.array([int(np.count_nonzero(np.any(g == pg, axis=1))) for pg in self._pad_geoms])

    def _release(self) -> None:
        """Switch the temporary welds off; the object's pose in each pad frame is the slip's zero,
        and the object's point at the centre of each pad's surface the point whose sliding is
        measured."""
        self.data.eq_active[self._temporary] = 0
        mujoco.mj_kinematics(self.model, self.data)
        self.released, self._X0 = True, self._object_in_pads()
        self._face = [np.array([0.0, 0.0, s, 1.0]) for s in self.pad_face_distance]  # pad frames
        self._face_o = [np.linalg.solve(X0, c) for X0, c in zip(self._X0, self._face)]  # object

    def grasp_record(self) -> dict:
        """The surface grasp at the last forward pass: see the module docstring."""
        lam = self.pad_wrenches()
        normals = [T[:3, 2] for T in self.pad_poses()]
        slip, slip_r = np.full((2, 3), np.nan), np.full(2, np.nan)
        if self.released:
            for i, (X, X0) in enumerate(zip(self._object_in_pads(), self._X0)):
                slip[i] = (X @ self._face_o[i] - self._face[i])[:3]
                slip_r[i] = np.linalg.norm(pin.log3(X0[:3, :3].T @ X[:3, :3]))
        return {"pad_lambda": lam,
                "normal_force": np.array([-lam[i, :3] @ normals[i] for i in range(2)]),
                "pad_contacts": self._pad_contacts(), "released": self.released,
                "slip_m": slip, "slip_position_m": np.linalg.norm(slip, axis=1),
                "slip_angle_rad": slip_r, "dropped": self.dropped}

    def _closure(self) -> tuple[float, float]:
        d = self.data
        pos = ori = 0.0
        for hs, os_ in zip(self._hand_sites, self._obj_sites):
            pos = max(pos, float(np.linalg.norm(d.site_xpos[hs] - d.site_xpos[os_])))
            Rh, Ro = d.site_xmat[hs].reshape(3, 3), d.site_xmat[os_].reshape(3, 3)
            ori = max(ori, float(np.linalg.norm(pin.log3(Rh.T @ Ro))))
        return pos, ori

    def mass_matrix_and_bias(self) -> tuple[np.ndarray, np.ndarray]:
        """(M (nv_r, nv_r), h (nv_r)) of the arms at the current state, in the controller's joint
        order (without the object), to compare with Pinocchio's."""
        m, d = self.model, self.data
        if self.floating:
            raise InvalidArgumentError("mass_matrix_and_bias: a fixed base only (the free joint's "
                                       "velocity is not Pinocchio's)")
        mujoco.mj_forward(m, d)
        M = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, M) if int(mujoco.__version__.split(".")[0]) >= 4 else mujoco.mj_fullM(m, M, d.M)
        idx = self._dadr
        return M[np.ix_(idx, idx)], d.qfrc_bias[idx].copy()


def _mul_inert(I: np.ndarray, v: np.ndarray) -> np.ndarray:
    """(n, 6) I v of MuJoCo's com-based inertias I (n, 10), motions v (n, 6): mju_mulInertVec."""
    i = I.T
    x = v.T
    return np.stack([i[0] * x[0] + i[3] * x[1] + i[4] * x[2] - i[8] * x[4] + i[7] * x[5],
                     i[3] * x[0] + i[1] * x[1] + i[5] * x[2] + i[8] * x[3] - i[6] * x[5],
                     i[4] * x[0] + i[5] * x[1] + i[2] * x[2] - i[7] * x[3] + i[6] * x[4],
                     i[8] * x[1] - i[7] * x[2] + i[9] * x[3],
                     i[6] * x[2] - i[8] * x[0] + i[9] * x[4],
                     i[7] * x[0] - i[6] * x[1] + i[9] * x[5]], axis=1)


def _cross_force(v: np.ndarray, f: np.ndarray) -> np.ndarray:
    """(n, 6) v x* f of motions v and forces f (rotation, then translation: mju_crossForce)."""
    w, u, t, F = v[:, :3], v[:, 3:], f[:, :3], f[:, 3:]
    return np.concatenate([np.cross(w, t) + np.cross(u, F), np.cross(w, F)], axis=1)

