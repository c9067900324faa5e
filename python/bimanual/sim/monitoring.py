"""What the controller knows about the forces beyond its model: the estimators of issue 12 in the
closed loop (``[monitor]``, ``[identification]``).

Every equation is the core's (``bimanual._core``); this module only wires them to the run's
signals, in the order a real controller would see them. At each control instant t_(k+1), after
the plant held tau_k:

1. the encoders' reading (``[sensors]`` encoder_noise, encoder_resolution) goes through the
   ``JointStateEstimator``: (q, qdot, qddot) estimates; the controller reads (q, qdot) from it;
2. the ``MomentumObserver`` of the arms (De Luca and Mattone 2005) turns (q, qdot, tau_k minus
   the stated joint friction) into the external joint torque and the joint side's grasp wrenches
   lambda_j, which use no object model;
3. the wrist readings y (``bimanual.sim.sensors``: noise, bias, latency, faults) pass through the
   observer's own first-order filter, so y_f and lambda_j are comparable (lambda_j delayed by the
   sensors' stated latency);
4. the ``WrenchFusion`` Kalman filter predicts with the change of the controller's predicted
   wrenches lambda_hat and corrects with the trusted sensors (a late reading moved on by the
   model's change over its latency): the fused estimate of the wrench at t_(k+1)^- (the plant's
   ``lambda_end`` of period k, its truth);
5. the object's motion from the arms (``ObjectMotion``: the believed CoM frame, fixed on the
   object) gives the regressor Y of the object's 10 inertial parameters, filtered like lambda_j;
   the ``WrenchMonitor`` tests each sensor against the joint side, and the joint side's wrench
   on the object against F(Y) pi (no sensor enters it: a sensor fault cannot look like an object
   event); the ``ObjectIdentifier`` regresses the filtered sensors' (or the joint side's) wrench
   on F(Y);
6. the decisions become events (``events``), and the reaction of ``[monitor] reaction`` is applied
   before the next step; the identified object reaches the controller once it has converged.

The noise model of the tests (``bimanual.sim.monitor_noise``) is what the sensors' datasheet
and the plant's stated imperfections say ([sensors], [plant]); no number of a run enters a
threshold (docs/sensing.md).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from bimanual._core import (
    FirstOrderFilter,
    JointStateEstimator,
    MomentumObserver,
    ObjectMotion,
    WrenchMonitor,
    object_regressor,
    parameters_from_object,
    object_wrench_on_object,
)
from bimanual.sim.events import Event, injected_events
from bimanual.sim.identification import OnlineIdentification
from bimanual.sim.monitor_noise import NoiseModel

SENSOR_NAMES = ("a", "b")


class Monitoring:
    """The estimators and tests of one run (see the module docstring)."""

    def __init__(self, setup, full_model, period: float, make_model_free=None):
        from bimanual.sim.settings import SensorSettings

        believed_object = full_model.ctrl.system.object
        self.make_model_free = make_model_free
        # [monitor] enabled: the residual tests and their decisions; the estimators (encoders,
        # observer, fusion) also run for the identification alone
        self.tests = bool(setup.monitor.enabled)
        self.true_object = full_model.true_object
        self.model_free_from_s = None
        self._applied = False
        # With a model to identify the object test waits for the identified model: against the
        # known-wrong prior it would only report the error it is told about.
        self._object_test = not setup.identification.enabled
        self.setup, self.period = setup, float(period)
        system, mon = setup.system, setup.monitor
        sens = getattr(setup, "sensors", None) or SensorSettings()
        self.sens, self.plant_settings = sens, setup.plant
        self.k, self.nv = setup.k, system.nv
        if self.k != 6:
            from bimanual._core import InvalidArgumentError

            raise InvalidArgumentError("[monitor] enabled: expected a spatial system (k = 6); "
                                       "the object's regressor has 10 spatial parameters")
        k = self.k
        self.has_sensor = np.array([sens.wrists in ("a", "both"), sens.wrists in ("b", "both")])
        self.uses_encoders = sens.encoder_noise > 0 or sens.encoder_resolution > 0
        # ideal encoders: the estimator still runs (it gives q-ddot), on a reading noise of 1 nrad
        self.encoders = JointStateEstimator(
            self.nv, self.period, noise=sens.encoder_noise if self.uses_encoders else 1e-9,
            resolution=sens.encoder_resolution, jerk_density=mon.jerk_density)
        self.observer = MomentumObserver(system, mon.observer_gain, self.period)
        self.filter = FirstOrderFilter(mon.observer_gain, self.period, 2 * k)
        self.filter_Y = FirstOrderFilter(mon.observer_gain, self.period, 60)
        self.noise = NoiseModel(setup, sens, self.encoders, self.period, k)
        self.fusion = None  # made at the first sample: its process noise needs (J^T)^+
        # the identification's and the tests' frame: the believed CoM frame at the start, fixed
        # on the object (rigidly attached to hand a); the tests start from the believed object
        self.prior = believed_object
        self.monitor = WrenchMonitor(k, self.period, pi=parameters_from_object(believed_object),
                                     alpha=mon.false_alarm_probability,
                                     persistence=mon.persistence, force_range=sens.range_force,
                                     moment_range=sens.range_moment)
        self.motion = ObjectMotion(system, np.linalg.inv(np.asarray(believed_object.grasp_a)))
        self.gravity = np.asarray(system.gravity, dtype=float)
        self.identification = (OnlineIdentification(setup, believed_object, self.period)
                               if setup.identification.enabled else None)
        self.latency_steps = self.noise.latency_steps
        self.lambda_j_history = []
        self.lambda_hat_history = []
        self.excluded = np.zeros(2, dtype=bool)
        self.events: list[Event] = []
        self._seen_sensor = [False, False]
        self.state = None
        self._M, self._steps = None, 0
        self.started = False
        self.switch_to_model_free = False
        self.arrived = np.zeros(2, dtype=bool)
        self.warmup_s = 10.0 / mon.observer_gain
        self.reset(np.asarray(setup.q0, dtype=float))

    # --- the controller's view of the state ----------------------------------------------------
    def reset(self, q: np.ndarray) -> None:
        """The arms at rest at q (the run's start). The observer's residual starts at 0, and so
        do the filtered readings and regressor: all three then follow the same dynamics."""
        self.encoders.reset(q)
        self.observer.reset(q, np.zeros(self.nv))
        self.filter.reset(np.zeros(2 * self.k))
        self.filter_Y.reset(np.zeros(60))
        self.started = False

    def estimated_state(self):
        """(q, qdot, qddot) of the encoders' estimator."""
        e = self.encoders
        return np.array(e.q), np.array(e.v), np.array(e.a)

    def controller_state(self, s):
        """What the controller reads at t_k: the plant's state, with (q, qdot) from the encoders'
        estimator when the encoders are not ideal."""
        if not self.uses_encoders:
            return s
        q, v, _ = self.estimated_state()
        return replace(s, q=q, v=v)

    # --- one control instant -------------------------------------------------------------------
    def after_hold(self, t: float, after, extras: dict, tau: np.ndarray, ctrl, record) -> dict:
        """The estimators at t = t_(k+1) (see the module docstring): ``after`` the plant's state
        then (its q when the encoders are ideal), ``extras`` the period's sensor readings
        (``ft_measured`` (2, k), NaN: the sample did not arrive; ``q_measured``), ``tau`` the
        torque held, ``ctrl`` the controller (its prediction lambda_hat for the period; its
        mass matrix for the covariances), ``record`` the plant's period (its ``lambda_end``, the
        truth, only for the fused estimate's NEES in the log). Returns the log's entries."""
        q_measured = extras["q_measured"] if self.uses_encoders else np.asarray(after.q)
        y = extras.get("ft_measured")
        lambda_hat = ctrl.lambda_hat
        if self._M is None or self._steps % 20 == 0:  # M, J_a change slowly: their covariance use
            terms = ctrl.ctrl.terms()
            self._M, self._J_a = np.asarray(terms["M"]), np.asarray(terms["J_a"])
        self._steps += 1
        k = self.k
        self.encoders.update(q_measured)
        q, v, a = self.estimated_state()
        self.observer.update(q, v, np.asarray(tau) - self.noise.friction(v))
        lam_j = np.array(self.observer.lambda_estimate)  # (2k)
        self.lambda_j_history.append(lam_j)
        if len(self.lambda_j_history) > self.latency_steps + 1:
            self.lambda_j_history.pop(0)
        lam_j_cmp = self.lambda_j_history[0]  # delayed by the sensors' latency
        # wrist readings
        have = self.has_sensor.copy()
        yv = np.full(2 * k, np.nan) if y is None else np.asarray(y, dtype=float).ravel()
        missing = ~have | np.array([not np.all(np.isfinite(yv[i * k:(i + 1) * k])) for i in range(2)])
        self.arrived |= ~missing
        y_in = np.where(np.isfinite(yv), yv, 0.0)
        fill = np.array(self.filter.value)
        for i in range(2):  # a missing sample holds the filter's input at its last output
            if missing[i]:
                y_in[i * k:(i + 1) * k] = fill[i * k:(i + 1) * k]
        yf = np.array(self.filter.update(y_in))
        # fusion: predict with the model's change, correct with the trusted sensors
        lh = np.asarray(lambda_hat, dtype=float).ravel()
        trusted = ~missing & ~self.excluded
        # a reading L periods late measured the wrench of L periods ago: the model's predicted
        # change since then bridges the latency
        self.lambda_hat_history.append(lh)
        if len(self.lambda_hat_history) > self.latency_steps + 1:
            self.lambda_hat_history.pop(0)
        y_fuse = y_in + (lh - self.lambda_hat_history[0])
        if self.fusion is None:
            self.fusion = self.noise.fusion(self.observer)
            x0 = np.where(np.repeat(trusted, k), y_fuse, lh)
            self.fusion.reset(x0, np.diag(np.square(self.noise.sensor)))
        self.fusion.predict(lh)
        self.fusion.update(y_fuse, [bool(trusted[0]), bool(trusted[1])])
        fused = np.array(self.fusion.state)
        # the object's motion and regressor, through the same filter as lambda_j (F(Y) pi = F(Y pi)
        # for constant parameters)
        m = self.motion.compute(q, v, a)
        R, p_o = np.asarray(m["R"]), np.asarray(m["p"])
        Y = np.asarray(object_regressor(R, m["v_lin"], m["omega"], m["a_lin"], m["alpha"],
                                        self.gravity))
        Yf = np.asarray(self.filter_Y.update(Y.ravel())).reshape(6, 10)
        T_a, T_b = self.setup.system.hand_poses(q)
        p_a, p_b = np.asarray(T_a)[:3, 3], np.asarray(T_b)[:3, 3]
        A = self._wrench_map(p_a, p_b, R, p_o)  # (6, 2k): lambda -> the hands' wrench on the object
        # The object residual uses the joint side alone, so that a sensor fault cannot look like
        # an object event; the sensors are tested against the same joint side.
        Sigma_j, b_j = self.noise.joint_side(self.observer, self._M, v, tau)
        w_j = A @ lam_j
        Sigma_w = (A @ (Sigma_j + np.diag(np.square(b_j))) @ A.T
                   + self.noise.motion(self.prior, self._J_a, R))
        Sigma_y = self.noise.sensors_filtered()
        # The tests start once the filters have forgotten their start (the observer's r and the
        # filtered readings both start at 0 and follow the same dynamics; ten time constants) and
        # every sensor has delivered a first sample (a sensor with latency has none at first).
        armed = self.tests and t >= self.warmup_s and bool(np.all(self.arrived[self.has_sensor]))
        if armed:
            obj = dict(Y=Yf, w=w_j, Sigma_w=Sigma_w, R=R) if self._object_test else {}
            # a wrist without a sensor is not tested: its rows are the joint side itself (a zero
            # residual, never missing), so it never reports a dropout nor withdraws an object event
            y_test, yf_test, absent = y_in.copy(), yf.copy(), ~self.has_sensor
            for i in np.flatnonzero(absent):
                rows = slice(i * k, (i + 1) * k)
                y_test[rows] = yf_test[rows] = np.asarray(lam_j_cmp, dtype=float).ravel()[rows]
            flags = missing & ~absent
            self.state = self.monitor.update(t=t, y=y_test, y_filtered=yf_test, Sigma_y=Sigma_y,
                                             lambda_j=lam_j_cmp, Sigma_j=Sigma_j, b_j=b_j,
                                             missing=(bool(flags[0]), bool(flags[1])), **obj)
        use_sensor = ~missing & ~self.excluded  # the identification's sensors
        out = {"fusion_nees": float(self.fusion.nees(np.asarray(record.lambda_end).ravel())),
               "fused": fused.reshape(2, k), "fused_std": np.sqrt(np.diag(np.asarray(
            self.fusion.covariance))).reshape(2, k), "lambda_joint": lam_j.reshape(2, k),
            "q_estimated": q, "v_estimated": v}
        if armed:
            self._events(t)
        st = self.state or {}
        out.update({"stat_sensor": np.array([st.get("d_a", np.nan), st.get("d_b", np.nan)]),
                    "stat_object": float(st.get("d_o", np.nan)) if self._object_test and armed
                    else np.nan, "threshold_sensor": float(st.get("threshold_sensor", np.nan)),
                    "threshold_object": float(st.get("threshold_object", np.nan)),
                    "sensor_excluded": self.excluded.copy()})
        if self.identification is not None:
            lam_w = yf if self.setup.identification.source == "sensors" else lam_j
            out.update(self.identification.update(t, Yf, A @ lam_w, use_sensor))
        self.started = True
        return out

    # --- reactions and the run's records --------------------------------------------------------
    def react(self, ctrl, t: float):
        """The controller for the next step: the identified object once it has converged
        (``[identification] update_model``), the model-free controller after an object event
        (``[monitor] reaction = "model_free"``); else ``ctrl`` itself."""
        update = self.identification.model_update if self.identification is not None else None
        if update is not None and not self._applied and hasattr(ctrl, "set_object"):
            obj = update["object"]
            ctrl.set_object(obj)
            self._applied = True
            # the tests from now on against the identified object, in the same reference frame
            X = np.asarray(obj.grasp_a) @ np.linalg.inv(np.asarray(self.prior.grasp_a))
            self.monitor.reset(pi=parameters_from_object(obj, X))
            self._object_test = True
        if self.switch_to_model_free and self.model_free_from_s is None and self.make_model_free:
            self.model_free_from_s = t
            return self.make_model_free()
        return ctrl

    def records(self, log) -> dict:
        """The run's records (``Log.records``): the injected events, the detections, the
        reaction, and the identification's summary."""
        out = {}
        if self.tests:
            out.update(injected=injected_events(self.setup),
                       events=[e.as_dict() for e in self.events],
                       reaction=self.setup.monitor.reaction, model_free_from_s=self.model_free_from_s)
        if self.identification is not None and "ident_mass" in log.extras:
            t = log.t + 1.0 / log.control_rate_hz
            out["identification"] = self.identification.summary(
                self.true_object, t, np.asarray(log.extras["ident_mass"]))
        return out

    def monitor_faulty(self, i: int) -> bool:
        return bool(self.state["sensors"][i]["faulty"]) if self.state else False

    def _wrench_map(self, p_a, p_b, R, p) -> np.ndarray:
        """(6, 2k) the linear map lambda -> w of ``object_wrench_on_object``, column by column."""
        k = self.k
        A = np.empty((6, 2 * k))
        e = np.eye(2 * k)
        for j in range(2 * k):
            A[:, j] = object_wrench_on_object(e[j, :k], e[j, k:], p_a, p_b, R, p)
        return A

    # --- decisions ---------------------------------------------------------------------------
    def _events(self, t: float) -> None:
        """New decisions of the monitor become events (and reactions)."""
        st = self.state
        for i, sensor in enumerate(st["sensors"]):
            if sensor["faulty"] and not self._seen_sensor[i]:
                self._seen_sensor[i] = True
                self.events.append(Event("sensor_fault", f"sensor_{SENSOR_NAMES[i]}", t,
                                         float(sensor["onset_time"]), {"fault": sensor["kind"]}))
                if self.setup.monitor.reaction == "exclude_sensor":
                    self.excluded[i] = True
                    self._restart_fusion_rows(i)
        o = st["object"]
        # the state of an event that is decided (between events the start of a new run over the
        # threshold may already be set while kind and detected_time are the last event's)
        if o["kind"] == "none" or o["detected_time"] is None or o["start_time"] is None \
                or o["detected_time"] < o["start_time"]:
            return
        onset = float(o["start_time"])
        mine = [e for e in self.events if e.source == "object" and e.onset_s == onset]
        if o.get("withdrawn"):  # a sensor fault decided after it explains it
            self.events = [e for e in self.events if e not in mine]
            return
        detail = {"event": o["kind"]}
        if o["kind"] == "external_wrench":
            detail.update(force_n=float(o["force_norm"]), peak_force_n=float(o["peak_force"]),
                          direction=np.asarray(o["direction"]).tolist())
        else:
            detail.update(mass_change_kg=float(o["dm"]), mass_change_std_kg=float(o["dm_std"]))
        if mine:
            e = mine[0]
            if e.kind != o["kind"]:  # reclassified while it settled: decided only now
                e.kind, e.detected_s, e.detail = o["kind"], t, detail
            elif o["kind"] == "object_change" or float(o["force_norm"]) >= e.detail.get("force_n", 0):
                e.detail = detail  # a change's estimate refines as it settles; a push: at its peak
        else:
            self.events.append(Event(o["kind"], "object", t, onset, detail))
        if self.setup.monitor.reaction == "model_free":
            self.switch_to_model_free = True

    def _restart_fusion_rows(self, i: int) -> None:
        """Sensor i leaves the fusion: its rows restart from the model's prediction, as uncertain
        as one reading (the faulty readings before the decision had pulled the estimate off;
        coasting on from there would keep that offset for good)."""
        k = self.k
        rows = slice(i * k, (i + 1) * k)
        x = np.array(self.fusion.state)
        P = np.array(self.fusion.covariance)
        x[rows] = self.lambda_hat_history[-1][rows]
        P[rows, :] = 0.0
        P[:, rows] = 0.0
        P[rows, rows] = np.diag(np.square(self.noise.sensor[rows]))
        self.fusion.reset(x, P)

    # --- identification ------------------------------------------------------------------------
