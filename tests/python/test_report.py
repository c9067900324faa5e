"""``bimanual.report``: every figure and animation is written, report.md has its sections, says
which claims hold with measured numbers, marks the assumed settings, and the animations have the
frames they should.

The paper study runs for 0.05 s (ten control periods at 200 Hz, two sweep rates); a scenario run
is Baxter for 0.05 s on the Pinocchio plant.
"""

from __future__ import annotations

import json
import re
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from bimanual._core import InvalidArgumentError
from bimanual.report import animation, paper as paper_report, paper_markdown, scenario as scenario_report
from bimanual.report import scenario_figures, scenario_markdown
from bimanual.report.style import num, rate_label
from bimanual.sim import metrics
from bimanual.sim.metrics import SETTLE_S
from bimanual.study import paper

ROOT = Path(__file__).resolve().parents[2]
PAPER_SECTIONS = ("## Setup", "## Definitions", "## The paper's claims and ours", "## Figures",
                  "## Force prediction error against the loop rate", "## What the sampling instant changes",
                  "## The model-free controller's first estimate", "## The plant", "## All runs")
SCENARIO_SECTIONS = ("## Results", "## Figures")
HORIZON_S = 0.05


def _frames(path: Path) -> int:
    with Image.open(path) as im:
        return im.n_frames


# --- the paper study ---------------------------------------------------------------------------
@pytest.fixture(scope="module", params=paper.VARIANTS)
def study(request, tmp_path_factory):
    s = paper.variant_settings(request.param, fast=True)
    s = replace(s, horizon_s=HORIZON_S, sweep_rates_hz=(200.0, 1000.0))
    summary, logs = paper.run_variant(s)
    out = tmp_path_factory.mktemp(f"report_{request.param}")
    ticks = []
    files = paper_report.write_all(summary, logs, s, out, tick=ticks.append, started=0.0)
    return s, summary, logs, out, files, ticks, (out / "report.md").read_text()


def test_paper_writes_every_output(study):
    _, summary, _, out, files, ticks, _ = study
    assert set(files) == set(paper_report.OUTPUTS)
    assert len(ticks) == len(paper_report.OUTPUTS)
    for name in paper_report.OUTPUTS:
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    written = json.loads((out / "summary.json").read_text())
    assert written["schema"] == summary["schema"] and "wall_time_s" in written


def test_motion_gif_has_the_expected_frames(study):
    s, _, logs, out, *_ = study
    expected = len(animation.frame_indices(len(logs["case1"].t), s.gif_frames))
    assert expected == min(s.gif_frames, len(logs["case1"].t))
    assert _frames(out / "motion.gif") == expected


def test_report_has_every_section_and_embeds_every_figure(study):
    *_, text = study
    positions = [text.find(h) for h in PAPER_SECTIONS]
    assert all(p >= 0 for p in positions), [h for h, p in zip(PAPER_SECTIONS, positions) if p < 0]
    assert positions == sorted(positions), "sections out of order"
    for name in paper_report.FIGURES + ("motion.gif",):
        assert f"]({name})" in text, f"report.md does not embed {name}"


def test_claims_give_the_measured_torque_ratio_and_say_what_is_not_reproduced(study):
    _, summary, _, _, _, _, text = study
    runs = summary["runs"]
    ratio = runs["case1"]["torque_sq_mean"] / runs["case2"]["torque_sq_mean"]
    assert f"mean τᵀτ case 1 / case 2 = {num(ratio)}" in text
    assert re.search(r"^\*\*Not reproduced by this run\*\*: .+\.$", text, re.M)
    claims = summary["paper_claims"]
    for value in (claims["model_free_worst_error_pct_200hz"], claims["model_free_worst_error_pct_1000hz"]):
        assert f"| {num(value)} % at " in text
    assert f"the least accuracy is in the {claims['model_free_worst_component']} component" in text
    paper_ratio = claims["model_free_worst_error_pct_200hz"] / claims["model_free_worst_error_pct_1000hz"]
    assert f"the error falls {num(paper_ratio)}×" in text
    # the numbers compared with 24.6 % are ours at the variant's sampling
    sampling = summary["settings"]["force_sampling"]
    worst = max(runs["model_free_200hz"][f"force_prediction_error_pct_{sampling}"])
    assert f"worst component {num(worst)} %" in text


def test_setup_marks_every_assumed_setting(study):
    _, summary, _, _, _, _, text = study
    assumed = set(summary["assumed_settings"])
    rows = paper_markdown.setting_rows(summary["settings"])
    assert {k for _, keys, _ in rows for k in keys} >= assumed, "an assumed setting has no row"
    table = {line.split(" | ")[0][2:]: line for line in text.splitlines() if line.startswith("| ")}
    for label, keys, _ in rows:
        marked = "**assumption**" in table[label]
        assert marked == bool(assumed & set(keys)), f"{label}: {table[label]}"


def test_force_texts_name_their_sampling(study):
    _, summary, _, _, _, _, text = study
    at = {"after_update": "right after the torque update",
          "end_of_hold": "at the end of the hold interval"}[summary["settings"]["force_sampling"]]
    assert summary["runs"]["case1"]["force_sampling"] == summary["settings"]["force_sampling"]
    for fig in ("Fig. 6 — RMS of the motion-inducing force", "Fig. 7 — RMS of the squeeze force"):
        assert f"{fig}, both cases; the plant's force sampled {at}." in text
    assert f"Force numbers at this variant's sampling: the plant's force {at}." in text
    assert f"RMS λ_m of the plant's force sampled {at}" in text


def test_first_estimate_section_names_the_default_and_both_choices(study):
    _, summary, _, _, _, _, text = study
    section = text.split("## The model-free controller's first estimate")[1].split("\n## ")[0]
    default = summary["settings"]["model_free_initial_estimate"]
    assert f"default is **`{default}`**" in section
    for rec in summary["initial_estimate_comparison"]:
        mark = " (default)" if rec["initial_estimate"] == default else ""
        assert (f"| {rate_label(rec['control_rate_hz'])} | `{rec['initial_estimate']}`{mark} | "
                f"{'(' + ', '.join(num(x) for x in rec['startup_force_error_max']) + ')'} |") in section


# --- a scenario run ----------------------------------------------------------------------------
@pytest.fixture(scope="module")
def baxter():
    from bimanual.sim import run
    from bimanual.study.scenario import build, facts, load_scenario

    s = load_scenario(ROOT / "scenarios" / "baxter_box.toml")
    setup = build(s, short=True, check_reach=False)
    return setup, run(setup, horizon_s=HORIZON_S), facts(s)


def _scenario_summary(log) -> dict:
    return {"schema": 1, "scenario": log.name, "short": True, "horizon_s": HORIZON_S,
            "run": metrics.run_summary(log)}


def _weld_rows() -> list[dict]:
    rows = []
    for dm in (0.99, 0.9999):
        for h in (2.5e-4, 5e-4):
            for tc in (0.001, 0.002):
                rows.append({"solimp_dmax": dm, "step_s": h, "time_constant_s": tc, "diverged": False,
                             "force_prediction_relative_error_force": 1e-2 * tc / dm,
                             "force_prediction_relative_error_moment": 2e-3,
                             "settled_relative_error_force": 1e-3 * tc * (1 - dm + 1e-3),
                             "settled_relative_error_moment": 1e-4, "closure_error_max": 1e-8,
                             "closure_orientation_error_max": 1e-6, "position_error_max_m": 1e-5,
                             "orientation_error_max_rad": 1e-5, "wall_time_s": 0.1})
    rows.append({"solimp_dmax": 0.9999, "step_s": 1e-3, "time_constant_s": 0.002, "diverged": True})
    return rows


@pytest.mark.parametrize("renderer", ["mujoco", "fallback"])
def test_scenario_writes_every_output(baxter, tmp_path, monkeypatch, renderer):
    setup, log, facts = baxter
    if renderer == "fallback":  # MuJoCo cannot render: the matplotlib 3-D figure
        def fail(*_):
            raise RuntimeError("no OpenGL context")
        monkeypatch.setattr(animation, "mujoco_frames", fail)
    else:  # MuJoCo's images stand in for the renderer (no OpenGL needed here)
        monkeypatch.setattr(animation, "mujoco_frames",
                            lambda log_, setup_, idx, size: [np.full((size[1], size[0], 3), 10 * i, np.uint8)
                                                             for i in range(len(idx))])
    summary = _scenario_summary(log)
    summary["agreement_study"] = {"horizon_s": HORIZON_S, "rows": _weld_rows()}
    files = scenario_report.write_all(summary, log, setup, facts, tmp_path, short=True, frames=6,
                                      started=0.0)
    expected = set(scenario_figures.FIGURES) | {scenario_figures.WELD_STUDY, "motion.gif",
                                                "motion_frame.png", "summary.json", "report.md"}
    assert expected <= set(files)
    for name in files:
        assert (tmp_path / name).is_file() and (tmp_path / name).stat().st_size > 0, name
    n = len(animation.frame_indices(len(log.t), scenario_report.SHORT_FRAMES))
    assert _frames(tmp_path / "motion.gif") == n
    which = summary["animation"]["renderer"]
    assert which.startswith("MuJoCo offscreen" if renderer == "mujoco" else "matplotlib 3-D figure")
    text = (tmp_path / "report.md").read_text()
    assert which in text and "](motion.gif)" in text and "](wrenches.png)" in text
    for heading in SCENARIO_SECTIONS + ("## MuJoCo's welds",):
        assert heading in text, heading
    assert "| 0.9999 | 1 | 2 | diverged |" in text  # six digits: 0.9999 does not print as 1
    assert json.loads((tmp_path / "summary.json").read_text())["animation"]["renderer"] == which


def test_fallback_figure_is_readable(baxter):
    """A figure a person can read: a proper size, equal metres on every axis, labels."""
    setup, log, _ = baxter
    idx = animation.frame_indices(len(log.t), 3)
    fig, update = animation.stick_figure_3d(log, setup, idx, dpi=100)
    update(1)
    ax = fig.axes[0]
    w, h = fig.get_size_inches() * fig.dpi
    assert w >= 600 and h >= 450
    spans = np.array([np.ptp(ax.get_xlim()), np.ptp(ax.get_ylim()), np.ptp(ax.get_zlim())])
    aspect = np.asarray(ax.get_box_aspect())
    assert np.allclose(aspect / np.linalg.norm(aspect), spans / np.linalg.norm(spans))
    assert (ax.get_xlabel(), ax.get_ylabel(), ax.get_zlabel()) == ("x [m]", "y [m]", "z [m]")
    animation.plt.close(fig)


def test_scenario_markdown_sections_without_a_study(baxter):
    setup, log, facts = baxter
    summary = _scenario_summary(log)
    text = scenario_markdown.build(summary, log, setup, facts, ["tracking.png"], SETTLE_S)
    assert text.startswith(f"# `bimanual simulate {facts['file']}`")
    assert f"hands `{facts['frames'][0]}` = a" in text and facts["locked_joints"][0] in text
    assert "## MuJoCo's welds" not in text and "](tracking.png)" in text
    assert "| a: f_x | a: f_y | a: f_z | a: m_x | a: m_y | a: m_z | b: f_x |" in text


def test_planar_log_figures(study, tmp_path):
    """Scenario figures of a planar log (k = 3: f_x, f_y, m_z per contact)."""
    _, _, logs, *_ = study
    log = logs["case1"]
    summary = {"run": metrics.run_summary(log)}
    files = scenario_figures.write(summary, log, [f"q{i}" for i in range(6)], tmp_path, 40, SETTLE_S)
    assert files == list(scenario_figures.FIGURES)
    assert all((tmp_path / f).stat().st_size > 0 for f in files)


# --- pieces --------------------------------------------------------------------------------------
@pytest.mark.parametrize("x, digits, text", [(0.9999, 6, "0.9999"), (0.9999, 3, "1"), (1.5e-7, 3, "1.5e-7"),
                                             (0.0123, 3, "0.0123"), (200.0, 3, "200"), (0.0, 3, "0"),
                                             (-2.5, 3, "-2.5"), (123456.0, 3, "1.23e5")])
def test_number_format(x, digits, text):
    assert num(x, digits) == text


def test_mp4_needs_ffmpeg(tmp_path):
    if animation.ffmpeg_available():
        pytest.skip("ffmpeg is installed")
    fig = animation.plt.figure()
    with pytest.raises(InvalidArgumentError, match="needs ffmpeg"):
        animation.save_animation(fig, lambda i: (), 2, tmp_path / "x.mp4", 10, 50)
    animation.plt.close(fig)


def test_layers_point_down_and_modules_stay_small():
    src = ROOT / "python" / "bimanual"
    for layer in ("sim", "study"):
        for f in (src / layer).glob("*.py"):
            imports = re.findall(r"^\s*(?:from|import) bimanual\.report\b", f.read_text(), re.M)
            assert not imports, f"{layer}/{f.name} imports the report layer"
    for f in (src / "report").glob("*.py"):
        assert len(f.read_text().splitlines()) <= 400, f.name


def test_mujoco_frames_have_the_asked_size(baxter):
    """The real offscreen renderer, where this machine has an OpenGL context for MUJOCO_GL."""
    setup, log, _ = baxter
    idx = animation.frame_indices(len(log.t), 2)
    try:
        images = animation.mujoco_frames(log, setup, idx, (64, 48))
    except Exception as e:  # noqa: BLE001 - no OpenGL here
        pytest.skip(f"MuJoCo cannot render here: {type(e).__name__}")
    assert len(images) == len(idx) and images[0].shape == (48, 64, 3)
