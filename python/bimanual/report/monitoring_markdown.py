"""report.md sections of a run with the monitor (``bimanual.sim.monitoring``): the detections
against the injected events, the force estimates' errors and the fusion's consistency, the
identification of the held object and the tracking study beside it. Every number comes from the
summary."""

from __future__ import annotations

from bimanual.report.style import num, table, vec

#: The issue's bar for a detection [s].
DETECTION_BAR_S = 0.05


def _ms(x) -> str:
    return "-" if x is None else f"{num(1000 * x)} ms"


def _pair(x) -> str:
    if not x or x[0] is None:
        return "-"
    return f"{num(x[0])} N, {num(x[1])} N m"


def detections_section(summary: dict) -> list[str]:
    r = summary["run"]
    if "detections" not in r:
        return []
    rows = []
    for d in r["detections"]:
        what = d["kind"] + (f" ({d['fault']})" if d.get("fault") else "")
        ok = d["attributed"] and d["latency_s"] is not None and d["latency_s"] <= DETECTION_BAR_S
        rows.append((what, d["source"], f"{num(d['injected_s'])} s",
                     "-" if d["detected_s"] is None else f"{num(d['detected_s'])} s",
                     _ms(d["latency_s"]), d["isolated_source"] or "-",
                     d["detected_kind"] or "-", "yes" if ok else "no"))
    L = ["## Detections", "",
         f"The monitor's reaction: {r.get('reaction')}. A detection passes when its kind and "
         f"source are right and it comes within {num(1000 * DETECTION_BAR_S)} ms.", ""]
    if rows:
        L += table(("injected", "source", "at", "detected", "latency", "isolated source",
                    "detected as", "within bar"), rows)
    else:
        L.append("No event was injected in this run.")
    L += ["", f"False alarms (detections no injected event explains): {r['false_alarms']}."]
    for d in r.get("false_alarm_events", []):
        L.append(f"- {d['kind']} of {d['source']} at {num(d['detected_s'])} s")
    return L + [""]


def fusion_section(summary: dict) -> list[str]:
    r = summary["run"]
    e = r.get("fused_force_error_rms")
    if not e:
        return []
    rows = [("model's prediction (virtual sensor)", _pair(e["model"])),
            ("wrist sensors' readings", _pair(e["sensor"])),
            ("fused estimate", _pair(e["fused"]))]
    L = ["## Force estimates", "",
         "RMS over the run (after the first 0.2 s) of the per-hand error norm against the plant's "
         "contact wrench (force, moment):", "", *table(("estimate", "error RMS"), rows), ""]
    c = r.get("fusion_consistency")
    if c:
        L += [f"Consistency of the fused estimate: mean NEES {num(c['nees_mean'])} for "
              f"{c['dof']} degrees of freedom (a consistent filter gives {c['dof']}); "
              f"{num(100 * c['fraction_within_95'])} % of the steps lie in the chi-square "
              f"distribution's central 95 % interval {vec(c['interval_95'])}.", ""]
    return L


def identification_section(summary: dict) -> list[str]:
    r = summary["run"]
    i = r.get("identification")
    if not i:
        return []
    rows = [("mass: true, estimated", f"{num(i['mass_true_kg'])} kg, {num(i['mass_estimated_kg'], 4)} kg "
                                      f"({num(i['mass_error_pct'])} %)"),
            ("CoM error: all axes, excited axes " + "".join(i["com_excited_axes"]),
             f"{num(100 * i['com_error_m'])} cm, "
             + ("-" if i["com_error_excited_m"] is None else f"{num(100 * i['com_error_excited_m'])} cm")),
            ("inertia error (relative, Frobenius)", num(i["inertia_error_relative"])),
            ("mass within 5 % from", "-" if i["mass_within_5pct_from_s"] is None
             else f"{num(i['mass_within_5pct_from_s'])} s"),
            ("controller given the identified object at", "-" if i["model_updated_at_s"] is None
             else f"{num(i['model_updated_at_s'])} s")]
    L = ["## Identification of the held object", "", *table(("quantity", "value"), rows), ""]
    st = summary.get("identification_study")
    if st:
        L += ["Tracking after the model update (from "
              f"{num(st['from_s'])} s), the same run with each controller:", "",
              *table(("controller", "position error RMS", "orientation error RMS"),
                     [(row["variant"], f"{num(1000 * row['position_error_rms_m'])} mm",
                       f"{num(row['orientation_error_rms_rad'])} rad") for row in st["rows"]]), "",
              f"The identified model's error is closer to the true model's than to the wrong "
              f"model's: {'yes' if st['closer_to_true'] else 'no'}.", ""]
    return L


def monitoring_section(summary: dict) -> list[str]:
    return [*detections_section(summary), *fusion_section(summary), *fusion_sweep_section(summary),
            *identification_section(summary)]


def fusion_sweep_section(summary: dict) -> list[str]:
    st = summary.get("fusion_sweep")
    if not st:
        return []
    rows = [(f"{num(r['noise_force_n'])} N", f"{num(100 * r['mass_error'] + 0.0)} %",
             f"{num(r['model_force_rms_n'])} N", f"{num(r['sensor_force_rms_n'])} N",
             f"{num(r['fused_force_rms_n'])} N",
             "-" if r["nees_mean"] is None else f"{num(r['nees_mean'])} / {r['nees_dof']}",
             "-" if r["fraction_within_95"] is None else f"{num(100 * r['fraction_within_95'])} %")
            for r in st["rows"]]
    return ["## Fusion sweep", "",
            f"The scenario without its events for {num(st['horizon_s'])} s, over sensor noise "
            f"(force std per axis; the moment noise scaled alike) and errors of the controller's "
            f"object mass. Force error RMS against the plant's contact force:", "",
            *table(("sensor noise", "mass error", "model", "sensor", "fused", "mean NEES / dof",
                    "NEES in 95 % interval"), rows), "",
            f"The fused estimate is the best of the three in every row: "
            f"{'yes' if st['fused_best_everywhere'] else 'no'} (best per row: "
            f"{', '.join(st['best'])}).", ""]
