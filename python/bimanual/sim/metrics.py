"""Numbers of a run, from its ``Log``: the one home of every metric the reports print.

Force components are flattened contact by contact: [a: (f, m); b: (f, m)] (planar: [a: f_x, f_y,
m_z; b: ...]). Relative errors divide by the size of the simulated force over the same steps.
"""

from __future__ import annotations

import numpy as np

from bimanual._core import force_split
from bimanual.sim.log import Log

FORCE_SAMPLING = ("after_update", "end_of_hold")
#: A surface grasp holds the object while it slides less than this on each pad and no pad loses
#: contact [m].
HELD_SLIP_M = 0.01
#: The welds load from zero force at t = 0; "settled" metrics start here [s].
SETTLE_S = 0.2


def rms(x: np.ndarray) -> np.ndarray:
    """Root mean square over time (axis 0)."""
    return np.sqrt(np.mean(np.square(x), axis=0))


def flat(lam: np.ndarray) -> np.ndarray:
    """(N, nc, k) -> (N, nc k), contact by contact."""
    return lam.reshape(lam.shape[0], -1)


def force_and_moment_columns(log: Log) -> tuple[np.ndarray, np.ndarray]:
    """Columns of ``flat`` that hold forces [N] and moments [N m]."""
    k, nc = log.k, len(log.contact_names)
    n_f = 2 if log.planar else 3
    cols = np.arange(nc * k).reshape(nc, k)
    return cols[:, :n_f].ravel(), cols[:, n_f:].ravel()


def split_one(G_o: np.ndarray, lam: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eq. (16) of one force lam (nc, k) with G_o (nc k, k): (lambda_m, lambda_s), shaped as lam."""
    lm, ls = force_split(G_o, lam.reshape(-1))
    return np.asarray(lm).reshape(lam.shape), np.asarray(ls).reshape(lam.shape)


def split(log: Log, lam: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eq. (16) at every step with the plant's grasp matrix: (lambda_m, lambda_s), (N, nc, k) each.
    The orthogonal projector onto range(G_o) does not depend on where the CoM is assumed, so the
    plant's and a rough model's grasp matrices split a force alike."""
    lm, ls = np.empty_like(lam), np.empty_like(lam)
    n, nc, k = lam.shape
    for i in range(n):
        lm[i], ls[i] = split_one(log.G[i].reshape(nc * k, k), lam[i])
    return lm, ls


def relative_errors(d: np.ndarray, ref: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per column: 100 RMS(d) / RMS(ref) and 100 max|d| / max|ref| [%] (0 where ref is 0)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        pct = 100.0 * rms(d) / rms(ref)
        pct_max = 100.0 * np.max(np.abs(d), axis=0) / np.max(np.abs(ref), axis=0)
    return (np.nan_to_num(pct, nan=0.0, posinf=0.0), np.nan_to_num(pct_max, nan=0.0, posinf=0.0))


def prediction_metrics(log: Log, lam: np.ndarray, valid: np.ndarray) -> dict:
    """Predicted (``lambda_hat``) vs simulated ``lam`` (N, nc, k) over the ``valid`` steps."""
    d = flat(log.lambda_hat - lam)[valid]
    ref = flat(lam)[valid]
    pct, pct_max = relative_errors(d, ref)
    fc, mc = force_and_moment_columns(log)
    return {
        "force_prediction_error_pct": pct.tolist(),
        "force_prediction_error_max_pct": pct_max.tolist(),
        "force_prediction_error_rms": rms(d).tolist(),
        "force_prediction_error_abs_max": np.max(np.abs(d), axis=0).tolist(),
        # max over time and components of |error| over max |lambda|, forces and moments apart
        "force_prediction_relative_error_force": float(np.max(np.abs(d[:, fc])) / np.max(np.abs(ref[:, fc]))),
        "force_prediction_relative_error_moment": float(
            np.max(np.abs(d[:, mc])) / max(np.max(np.abs(ref[:, mc])), 1e-12)),
        "force_rms": rms(ref).tolist(),
    }


def torque_sq_mean(log: Log) -> float:
    """Mean over the control steps of tau^T tau [N^2 m^2]."""
    return float(np.mean(np.sum(np.square(log.tau), axis=1)))


def tracking_metrics(log: Log) -> dict:
    """Pose error of the object's CoM: per component, and as a distance and an angle."""
    e = log.pose_error
    n_p = 2 if log.planar else 3
    pos = np.linalg.norm(e[:, :n_p], axis=1)
    ang = np.linalg.norm(e[:, n_p:], axis=1)
    return {
        "tracking_error_max": np.max(np.abs(e), axis=0).tolist(),
        "tracking_error_rms": rms(e).tolist(),
        "position_error_max_m": float(np.max(pos)),
        "position_error_rms_m": float(np.sqrt(np.mean(pos ** 2))),
        "orientation_error_max_rad": float(np.max(ang)),
        "orientation_error_rms_rad": float(np.sqrt(np.mean(ang ** 2))),
    }


def grasp_metrics(log: Log) -> dict:
    """A surface grasp's numbers (MuJoCo plant, ``bimanual.sim.mujoco_plant``), {} otherwise.

    Over the periods that end after the temporary welds' release: ``slip_max_m`` and
    ``slip_max_rad`` (largest over both pads of the sliding at the pad's centre and the rotation
    in the pad's frame since the release), ``normal_force_min_n`` (per pad [a, b], the least
    normal force), ``dropped`` (a pad lost contact), ``object_held`` (slip under ``HELD_SLIP_M``
    and not dropped). None where the welds were never released."""
    ex = log.extras
    if "released" not in ex:
        return {}
    released = np.asarray(ex["released"], dtype=bool)
    dropped = bool(np.any(ex["dropped"]))
    end = log.t + 1.0 / log.control_rate_hz  # (N) [s] the end of each period
    out = {
        # the welds go at the first plant step of the first released period (on the control grid)
        "released_at_s": float(log.t[np.argmax(released)]) if released.any() else None,
        "dropped": dropped,
        "dropped_at_s": float(end[np.argmax(np.asarray(ex["dropped"]))]) if dropped else None,
        "stopped": log.stopped or None,
    }
    if not released.any():
        normal = np.asarray(ex["normal_force"])  # (N, 2)
        return {**out, "object_held": None, "slip_max_m": None, "slip_max_rad": None,
                "normal_force_min_n": np.min(normal, axis=0).tolist()}
    slip = np.asarray(ex["slip_position_m"])[released]  # (n, 2) [m]
    angle = np.asarray(ex["slip_angle_rad"])[released]  # (n, 2) [rad]
    normal = np.asarray(ex["normal_force"])[released]  # (n, 2) [N]
    slip_max = float(np.max(slip))
    return {**out, "object_held": bool(slip_max < HELD_SLIP_M and not dropped),
            "slip_max_m": slip_max, "slip_max_rad": float(np.max(angle)),
            "slip_max_m_per_pad": np.max(slip, axis=0).tolist(),
            "normal_force_min_n": np.min(normal, axis=0).tolist()}


LIMIT_STATUSES = ("analytic", "constrained", "relaxed", "infeasible")


def limit_metrics(log: Log) -> dict:
    """The full-model controller's limits (``bimanual.sim.run``): ``status_counts`` (control
    steps per status: analytic, constrained, relaxed, infeasible), ``torque_limit_ratio_max``
    (the largest |tau_i| / limit_i of the commanded torque over the run, against the robot's
    effort limits whether the controller enforces them or not; None without effort limits), and
    the squeeze the controller commanded (``squeeze_min_n``, ``squeeze_max_n``). {} for a
    controller that reports none of this (model-free)."""
    ex = log.extras
    if "limit_status" not in ex:
        return {}
    statuses = list(ex["limit_status"])
    out = {"status_counts": {name: statuses.count(name) for name in LIMIT_STATUSES}}
    ratios = ex.get("torque_ratio")
    out["torque_limit_ratio_max"] = float(np.max(ratios)) if ratios else None
    z = ex.get("internal_forces")
    if z:
        squeeze = np.asarray(z)[:, 0]
        out["squeeze_min_n"], out["squeeze_max_n"] = float(squeeze.min()), float(squeeze.max())
    return out


def _wrench_rms(err: np.ndarray) -> list:
    """[force, moment] RMS of the per-step norms of (N, 2, 6) wrench errors over finite rows."""
    e = err.reshape(len(err), -1, 6)
    ok = np.all(np.isfinite(e), axis=(1, 2))
    if not ok.any():
        return [None, None]
    f = np.linalg.norm(e[ok][:, :, :3], axis=2)
    m = np.linalg.norm(e[ok][:, :, 3:], axis=2)
    return [float(np.sqrt(np.mean(f ** 2))), float(np.sqrt(np.mean(m ** 2)))]


def fusion_metrics(log: Log) -> dict:
    """The force estimates against the plant's contact force (``bimanual.sim.monitoring``), from
    ``SETTLE_S`` on, {} without the monitor: ``fused_force_error_rms`` with ``fused``, ``model``
    and ``sensor`` entries, each [force N, moment N m] (RMS over the steps of the per-hand error
    norms; the sensors' missing samples left out), and ``fusion_consistency``: the mean NEES of
    the fused estimate (chi-square with 12 degrees of freedom when consistent), and the fraction
    of steps whose NEES lies in that distribution's central 95 % interval."""
    ex = log.extras
    if "fused" not in ex:
        return {}
    from bimanual._core import chi_square_quantile

    settled = log.t >= SETTLE_S
    truth = log.lambda_end[settled]
    out = {"fused_force_error_rms": {
        "fused": _wrench_rms(np.asarray(ex["fused"])[settled] - truth),
        "model": _wrench_rms(log.lambda_hat[settled] - log.lambda_after[settled]),
        "sensor": _wrench_rms(np.asarray(ex["ft_measured"])[settled] - truth)
        if "ft_measured" in ex else [None, None]}}
    nees = np.asarray(ex.get("fusion_nees", []), dtype=float)
    if nees.size:
        nees = nees[settled]
        dof = 2 * log.k
        lo, hi = chi_square_quantile(dof, 0.025), chi_square_quantile(dof, 0.975)
        out["fusion_consistency"] = {
            "nees_mean": float(np.mean(nees)), "dof": dof,
            "fraction_within_95": float(np.mean((nees >= lo) & (nees <= hi))),
            "interval_95": [float(lo), float(hi)]}
    return out


def run_summary(log: Log) -> dict:
    """The ``run`` record of a scenario's summary.json."""
    out = {
        "plant": log.plant,
        "controller": log.controller,
        "cost": log.cost,
        "control_rate_hz": float(log.control_rate_hz),
        "duration_s": float(len(log.t) / log.control_rate_hz),
        "plant_step_s": float(log.plant_step_s),
        **tracking_metrics(log),
        "torque_sq_mean": torque_sq_mean(log),
        "torque_max_abs": np.max(np.abs(log.tau), axis=0).tolist(),
        "squeeze_force_rms": rms(flat(log.lambda_s_hat)).tolist(),
        "true_squeeze_force_rms": rms(flat(split(log, log.lambda_after)[1])).tolist(),
        "closure_error_max": float(np.max(log.closure_position)),
        "closure_orientation_error_max": float(np.max(log.closure_orientation)),
        "prediction_steps_excluded": int(np.count_nonzero(~log.valid)),
        "wall_time_s": float(log.wall_time_s),
    }
    out.update(prediction_metrics(log, log.lambda_after, log.valid))  # sampled after the update
    keys = ("force_prediction_error_pct", "force_prediction_relative_error_force",
            "force_prediction_relative_error_moment")
    settled = log.valid & (log.t >= SETTLE_S)
    if np.any(settled):
        st = prediction_metrics(log, log.lambda_after, settled)
        out["settled"] = {"from_s": SETTLE_S, **{k: st[k] for k in keys}}
    end = prediction_metrics(log, log.lambda_end, log.valid)
    out["end_of_hold"] = {k: end[k] for k in keys}
    out.update(grasp_metrics(log))
    out.update(limit_metrics(log))
    out.update(fusion_metrics(log))
    rec = log.records
    if "events" in rec:
        from bimanual.sim.events import match_detections

        out.update(match_detections(rec["injected"], rec["events"], float(log.t[-1]) + 1.0 /
                                    log.control_rate_hz if len(log.t) else 0.0))
        out["reaction"] = rec.get("reaction")
    if "identification" in rec:
        out["identification"] = rec["identification"]
    if "standing" in rec:  # a robot on its world contacts (bimanual.sim.standing_metrics)
        out.update(rec["standing"])
    return out
