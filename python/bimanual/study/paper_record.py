"""The record of one run of the paper's study in summary.json (``runs``, schema 2).

Forces of arm a (the paper's "right arm", Figs. 4, 5, 9), per component (x, y, theta). The plant's
force can be sampled right after each torque update or at the end of each hold interval; every
force metric exists with both suffixes, ``_after_update`` and ``_end_of_hold``, and the key
without a suffix carries the variant's own sampling (``force_sampling``). Since schema 2 that holds
for ``motion_force_rms`` and ``squeeze_force_rms`` too: the split (16) of the plant's force at the
variant's instant (the controller's own split is ``predicted_motion_force_rms`` /
``predicted_squeeze_force_rms``).
"""

from __future__ import annotations

import numpy as np

from bimanual.sim import metrics
from bimanual.sim.log import Log

FORCE_SAMPLING = metrics.FORCE_SAMPLING
#: The start-up window of the model-free controller's first estimate [s].
STARTUP_S = 0.25


def _arm_a(lam: np.ndarray) -> np.ndarray:
    return lam[:, 0, :]


def run_record(log: Log, sampling: str) -> dict:
    """The RUN record: tracking, torque, forces and prediction errors of one run."""
    valid = log.valid
    out = {
        "control_rate_hz": float(log.control_rate_hz),
        "duration_s": float(len(log.t) / log.control_rate_hz),
        "plant_step_s": float(log.plant_step_s),
        **{k: v for k, v in metrics.tracking_metrics(log).items()
           if k in ("tracking_error_max", "tracking_error_rms")},
        "torque_sq_mean": metrics.torque_sq_mean(log),
    }
    per = {}
    for s in FORCE_SAMPLING:
        lam = log.force(s)
        lm, ls = metrics.split(log, lam)
        d = _arm_a(log.lambda_hat - lam)
        pct, pct_max = metrics.relative_errors(d[valid], _arm_a(lam)[valid])
        dd = np.abs(d)
        dd[~valid] = -np.inf
        startup = valid & (log.t < STARTUP_S)
        per[s] = {
            "motion_force_rms": metrics.rms(metrics.flat(lm)).tolist(),
            "squeeze_force_rms": metrics.rms(metrics.flat(ls)).tolist(),
            "force_prediction_error_pct": pct.tolist(),
            "force_prediction_error_max_pct": pct_max.tolist(),
            "force_prediction_error_max_time_s": log.t[np.argmax(dd, axis=0)].tolist(),
            "force_rms_arm_a": metrics.rms(_arm_a(lam)[valid]).tolist(),
            "startup_force_error_max": (np.max(np.abs(d[startup]), axis=0).tolist()
                                        if np.any(startup) else [0.0] * d.shape[1]),
        }
    for key, value in per[sampling].items():
        out[key] = value
    for s in FORCE_SAMPLING:
        for key, value in per[s].items():
            out[f"{key}_{s}"] = value
    lm_hat, ls_hat = metrics.flat(log.lambda_m_hat), metrics.flat(log.lambda_s_hat)
    out.update({
        "closure_error_max": float(np.max(log.closure_position)),
        "wall_time_s": float(log.wall_time_s),
        "controller": log.controller,
        "cost": log.cost,
        "force_sampling": sampling,
        "closure_orientation_error_max": float(np.max(log.closure_orientation)),
        "controlled_point_tracking_error_max": np.max(np.abs(log.controlled_point_error), axis=0).tolist(),
        "predicted_motion_force_rms": metrics.rms(lm_hat).tolist(),
        "predicted_squeeze_force_rms": metrics.rms(ls_hat).tolist(),
        "true_motion_force_rms": per["after_update"]["motion_force_rms"],
        "true_squeeze_force_rms": per["after_update"]["squeeze_force_rms"],
        "prediction_steps_excluded": int(np.count_nonzero(~valid)),
    })
    return out
