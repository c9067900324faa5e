"""Online identification of the held object in the closed loop (``[identification]``): the
core's ``ObjectIdentifier`` (recursive least squares on the object's regressor) fed by
``bimanual.sim.monitoring``, its convergence test, and the run's ``identification`` record."""

from __future__ import annotations

import numpy as np

from bimanual._core import ObjectIdentifier, parameters_from_object

#: The identified estimate must stay within the convergence thresholds this long [s].
CONVERGENCE_WINDOW_S = 0.5


class OnlineIdentification:
    """The identifier of one run, in the reference frame of the believed CoM frame at the start
    (``prior``); ``model_update`` holds the identified object once it has converged."""

    def __init__(self, setup, prior, period: float):
        from bimanual.sim.settings import SensorSettings

        ident = setup.identification
        sens = getattr(setup, "sensors", None) or SensorSettings()
        self.setup, self.prior, self.period = setup, prior, float(period)
        self.identifier = ObjectIdentifier(
            prior, forgetting=ident.forgetting, force_noise=max(sens.noise_force, 0.05),
            moment_noise=max(sens.noise_moment, 0.005), prior_mass_std=ident.prior_mass_std,
            prior_com_std=ident.prior_com_std, prior_inertia_std=ident.prior_inertia_std)
        self._history: list = []
        self.model_update: dict | None = None

    def update(self, t: float, Y: np.ndarray, w: np.ndarray, use_sensor: np.ndarray) -> dict:
        """One sample at t [s]: the (filtered) regressor Y (6, 10) and the hands' wrench w (6)
        on the object, used when the run's source delivers it (both sensors trusted, or the
        joints); returns the log's entries and records the model update once converged."""
        ident, idf = self.setup.identification, self.identifier
        if t >= ident.start_s and (ident.source == "joints" or np.all(use_sensor)):
            idf.update(Y, w)
        est = np.asarray(idf.consistent_estimate)
        mass = float(est[0])
        com = est[1:4] / mass
        mass_std, com_std = float(np.asarray(idf.std)[0]), np.asarray(idf.com_std)
        ok = idf.identified
        com_ok = [ok["com_x"], ok["com_y"], ok["com_z"]]
        # Converged: the posterior std under the thresholds, and the estimate steady within them
        # over the last CONVERGENCE_WINDOW_S (the std alone trusts every sample as independent;
        # the filtered readings and the regressor's estimated accelerations are not).
        self._history.append((t, mass, com.copy()))
        while self._history[0][0] < t - CONVERGENCE_WINDOW_S:
            self._history.pop(0)
        masses = np.array([h[1] for h in self._history])
        coms = np.array([h[2] for h in self._history])
        axes = np.flatnonzero(com_ok)
        steady = (t - self._history[0][0] >= CONVERGENCE_WINDOW_S - 0.5 * self.period
                  and np.ptp(masses) < ident.converged_mass_std * mass
                  and (axes.size == 0 or np.max(np.ptp(coms[:, axes], axis=0)) < ident.converged_com_std))
        converged = bool(ok["mass"] and mass_std < ident.converged_mass_std * mass and any(com_ok)
                         and all(s < ident.converged_com_std for s, o in zip(com_std, com_ok) if o)
                         and steady)
        if converged and ident.update_model and self.model_update is None:
            self.model_update = {"t_s": t, "object": idf.object_model()}
        return {"ident_mass": mass, "ident_com": com, "ident_mass_std": mass_std,
                "ident_com_std": com_std, "ident_converged": converged}

    def summary(self, true_object, t: np.ndarray, mass: np.ndarray) -> dict:
        """The ``identification`` record of summary.json: the true and estimated mass, the CoM's
        error [m] (all axes, and the axes the motion excited), the inertia's relative error (about
        the CoM, Frobenius norm), the time after which the mass stays within 5 % of the true one, and
        when the controller was given the identified object. ``t`` (N) and ``mass`` (N) the
        estimate's history."""
        idf = self.identifier
        X = np.asarray(true_object.grasp_a) @ np.linalg.inv(np.asarray(self.prior.grasp_a))
        truth = np.asarray(parameters_from_object(true_object, X))  # in the reference frame
        est = np.asarray(idf.consistent_estimate)
        c_true, c_est = truth[1:4] / truth[0], est[1:4] / est[0]
        ok = idf.identified
        excited = np.array([ok["com_x"], ok["com_y"], ok["com_z"]], dtype=bool)
        est_obj = idf.object_model()
        I_true, I_est = np.asarray(true_object.inertia), np.asarray(est_obj.inertia)
        within = np.abs(np.asarray(mass) - truth[0]) <= 0.05 * truth[0]
        bad = np.flatnonzero(~within)
        if not within.any():
            t5 = None
        elif bad.size == 0:
            t5 = float(t[0])
        else:
            t5 = float(t[bad[-1] + 1]) if bad[-1] + 1 < len(t) else None
        upd = self.model_update
        return {"mass_true_kg": float(truth[0]), "mass_estimated_kg": float(est[0]),
                "mass_error_pct": float(100 * abs(est[0] - truth[0]) / truth[0]),
                "com_error_m": float(np.linalg.norm(c_est - c_true)),
                "com_error_excited_m": float(np.linalg.norm((c_est - c_true)[excited])) if excited.any() else None,
                "com_excited_axes": [a for a, e in zip("xyz", excited) if e],
                "com_true_m": c_true.tolist(), "com_estimated_m": c_est.tolist(),
                "inertia_error_relative": float(np.linalg.norm(I_est - I_true) / np.linalg.norm(I_true)),
                "mass_within_5pct_from_s": t5,
                "model_updated_at_s": float(upd["t_s"]) if upd else None,
                "information_eigenvalues": np.asarray(idf.information_eigenvalues).tolist(),
                "identified": dict(ok), "samples": int(idf.samples)}
