"""The scenario schema: every key checked from its dataclass field, keys without effect refused,
overrides checked like the file, defaults from ``bimanual.sim.settings``, no traceback on bad input.

The key-by-key tests are parametrised over ``schema_keys()``: a key added to the schema is tested
without editing this file.
"""

from __future__ import annotations

import ast
import copy
import math
import re
import subprocess
import sys
import textwrap
import typing
from dataclasses import fields
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from bimanual.sim.settings import ControllerSettings, PlantSettings
from bimanual.study import reader, scenario, schema
from bimanual.study.reader import ScenarioError, key_name
from bimanual.study.scenario import (
    build,
    load_scenario,
    parse_override,
    read_document,
    read_scenario,
)
from bimanual.study.schema import Scenario, schema_keys, schema_text

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = ROOT / "scenarios"
SHIPPED = sorted(SCENARIOS.glob("*.toml"))
BAXTER = SCENARIOS / "baxter_box.toml"
PLANAR = SCENARIOS / "planar_paper.toml"
TALOS = SCENARIOS / "talos_box_standing.toml"  # a floating base on its soles
CENTAURO = SCENARIOS / "centauro_box_standing.toml"  # on point contacts (radius)
MODULES = (reader, schema, scenario)

#: Keys that only the built-in planar system takes (every other key is tested on baxter_box).
BUILTIN_ONLY = {("robot", "builtin"), ("robot", "variant"), ("trajectory", "corners"),
                ("trajectory", "duration_s"), ("trajectory", "closed")}


def doc_of(path: Path) -> dict:
    return read_document(path)


def base_doc(path: tuple) -> tuple:
    """(document, file) in which the key at ``path`` has an effect."""
    if path in BUILTIN_ONLY:
        return doc_of(PLANAR), PLANAR
    if "contacts" in path:  # the world contacts of a floating base
        file = CENTAURO if path[-1] == "radius" else TALOS
        return doc_of(file), file
    doc = doc_of(BAXTER)
    if path[:2] == ("controller", "model_free"):
        doc["controller"] = {k: v for k, v in doc["controller"].items() if not k.startswith("posture")}
        doc["controller"].update(type="model_free", model_free={})
    return doc, BAXTER


def set_in(doc: dict, path: tuple, value) -> dict:
    node = doc
    for p in path[:-1]:
        if isinstance(node, dict) and p not in node:
            node[p] = {}
        node = node[p]
    node[path[-1]] = value
    return doc


def bad_values(k: schema.SchemaKey) -> list:
    """Values the key must refuse, from its type and range."""
    if k.is_table or k.is_table_list:
        return [3, "x"]
    hint = k.hint
    if hint is bool:
        return [1, "true"]
    if hint is int:
        out = [1.5, True, "1"]
        return out + ([k.domain[1] - 1] if k.domain else [])
    if hint is float:
        # a key that takes inf (no bound) still refuses -inf
        out = ["x", True, math.nan, -math.inf if k.field.metadata.get("allow_inf") else math.inf]
        if k.domain:
            out.append(k.domain[1] if k.domain[0] == ">" else k.domain[1] - 1)
        return out
    if hint is str:
        return ["not-a-choice", 3] if k.field.metadata.get("choices") else [3, ["a"]]
    if typing.get_origin(hint) is dict:
        return [3, {"a": "x"}, {"a": True}]
    parts, variadic = reader.tuple_parts(hint, k.default)
    if variadic:
        inner = parts[0]
        return ["x", [3]] if inner is str else ["x", [[1.0]], [["a", 1.0, 2.0]]]
    out = ["x", [1.0] * (len(parts) + 1), [math.nan] * len(parts)]
    if k.domain:
        out.append([-1.0] * len(parts))
    return out


KEYS = list(schema_keys())
CASES = [(k, v) for k in KEYS for v in bad_values(k)]


def _id(case) -> str:
    k, v = case
    return f"{reader.dotted(k.path)}={v!r}"


def error_of(doc: dict, path: Path, overrides=()) -> str:
    with pytest.raises(ScenarioError) as e:
        read_scenario(doc, path, overrides)
    return str(e.value)


# --- the shipped files -------------------------------------------------------------------------------
@pytest.mark.parametrize("path", SHIPPED, ids=[p.stem for p in SHIPPED])
def test_every_shipped_scenario_loads_and_builds(path):
    s = load_scenario(path)
    assert s.name == path.stem
    setup = build(s)  # frames, joints, initial configuration, reach of every waypoint
    assert setup.name == s.name and setup.controller == s.controller and setup.plant == s.plant
    assert setup.horizon_s == s.horizon() and build(s, short=True).horizon_s == s.run.short_horizon_s
    for plant in ("pinocchio", "mujoco"):  # both plant tables may be there; --plant picks one
        if plant == "pinocchio" and s.plant.type == "mujoco" and s.sensors.enabled:
            # wrist sensors and the imperfections are the MuJoCo plant's: refused, and said so
            with pytest.raises(ScenarioError, match="has no effect with .plant. type = 'pinocchio'"):
                load_scenario(path, [f"plant.type={plant}"])
            continue
        assert load_scenario(path, [f"plant.type={plant}"]).plant.type == plant


def test_the_planar_scenario_runs_its_own_controller():
    """[controller] type and cost are read, not dropped."""
    s = load_scenario(PLANAR, ["controller.cost=contact_force"])
    assert build(s).controller.cost == "contact_force"
    s = load_scenario(PLANAR, ["controller.type=model_free", "controller.model_free.delay_steps=2"])
    assert build(s).controller.model_free.delay_steps == 2


# --- every key -----------------------------------------------------------------------------------------
@pytest.mark.parametrize("case", CASES, ids=[_id(c) for c in CASES])
def test_every_key_rejects_a_bad_value(case):
    k, bad = case
    doc, path = base_doc(k.path)
    message = error_of(set_in(doc, k.path, bad), path)
    name = key_name(k.path, table=k.is_table)
    assert message.startswith(f"{path}: {name}: expected "), message
    assert re.search(r"got|more than once", message), message


@pytest.mark.parametrize("k", [k for k in KEYS if k.field.metadata.get("required")],
                         ids=lambda k: reader.dotted(k.path))
def test_required_keys(k):
    doc, path = base_doc(k.path)
    node = doc
    for p in k.path[:-1]:
        node = node[p]
    del node[k.path[-1]]
    assert f"{key_name(k.path, table=k.is_table)}: missing; expected" in error_of(doc, path)


@pytest.mark.parametrize("k", KEYS, ids=lambda k: reader.dotted(k.path))
def test_schema_text_names_every_key_with_its_unit(k):
    text = schema_text()
    if k.is_table or k.is_table_list:
        head = f"[[{reader.dotted(k.path)}]]" if k.is_table_list else f"[{reader.dotted(k.path)}]"
        assert re.search(rf"^{re.escape(head)}\s", text, re.M), head
        return
    line = re.search(rf"^  {re.escape(k.path[-1])}\b.*$", text[text.index(_header(k)):], re.M)
    assert line, f"{k.path} not in the schema text"
    if k.unit:
        assert f"[{k.unit}]" in line.group(0), line.group(0)
    assert k.doc.split()[0] in line.group(0)


def _header(k) -> str:
    section = tuple(p for p in k.path[:-1] if not isinstance(p, int))
    if not section:
        return ""
    return f"[[{'.'.join(section)}]]" if isinstance(k.path[-2], int) else f"[{'.'.join(section)}]"


def test_the_module_docstring_is_the_generated_schema():
    text = schema_text()
    body = "\n".join("    " + line if line else "" for line in text.splitlines())
    assert body in schema.__doc__


def test_defaults_are_those_of_sim_settings():
    doc = doc_of(BAXTER)
    del doc["controller"], doc["plant"]
    s = read_scenario(doc, BAXTER)
    assert s.controller == ControllerSettings() and s.plant == PlantSettings()
    assert s.plant.step_s == 2.5e-4
    for k in KEYS:  # the schema's defaults of the run settings are the dataclasses' own
        if k.path[0] in ("controller", "plant") and not (k.is_table or k.is_table_list):
            value = {"controller": ControllerSettings(), "plant": PlantSettings()}[k.path[0]]
            for p in k.path[1:]:
                value = getattr(value, p)
            assert k.default == value, k.path
    assert Scenario.__dataclass_fields__["controller"].default == ControllerSettings()
    assert Scenario.__dataclass_fields__["plant"].default == PlantSettings()


# --- keys that have no effect ------------------------------------------------------------------------------
NO_EFFECT = [
    (BAXTER, {"controller": {"posture_kp": 25.0}}, ["controller.type=model_free"],
     r"\[controller\] posture_kp: has no effect with type = 'model_free'"),
    (BAXTER, {"controller": {"model_free": {"mass": 2.0}}}, [],
     r"\[controller.model_free\]: has no effect with \[controller\] type = 'full_model'"),
    (PLANAR, {}, ["controller.type=model_free", "controller.cost=contact_force"],
     r"\[controller\] cost: expected 'torque' with type = 'model_free'"),
    (BAXTER, {"plant": {"weld_solref": [0.002, 1.0]}}, [],
     r"\[plant\] weld_solref: not a key of \[plant\]; it belongs in \[plant.mujoco\] weld_solref"),
    (BAXTER, {"plant": {"weld_solimp": [0.9, 0.9, 0.001]}}, [],
     r"it belongs in \[plant.mujoco\] weld_solimp"),
    (PLANAR, {"plant": {"integrator": "rk4"}}, [], r"it belongs in \[plant.pinocchio\] integrator"),
    (PLANAR, {"plant": {"baumgarte_kp": 1e4}}, [], r"it belongs in \[plant.pinocchio\] baumgarte_kp"),
    (BAXTER, {"controller": {"delay_steps": 1}}, [],
     r"it belongs in \[controller.model_free\] delay_steps"),
    (BAXTER, {"controller": {"model_free_mass": 1.0}}, [],
     r"\[controller\] model_free_mass: not a key of \[controller\] any more; it is "
     r"\[controller.model_free\] mass now"),
    (PLANAR, {"object": {"mass": 2.0, "size": [0.1, 0.1, 0.1]}}, [],
     r"\[object\]: has no effect with builtin = 'planar_paper'"),
    (PLANAR, {"robot": {"frame_a": "a_hand"}}, [], r"\[robot\] frame_a: has no effect with builtin"),
    (PLANAR, {"robot": {"urdf": "x.urdf"}}, [], r"\[robot\] urdf: has no effect with builtin"),
    (PLANAR, {"robot": {"gravity": [0.0, -9.81, 0.0]}}, [], r"\[robot\] gravity: has no effect"),
    (PLANAR, {"robot": {"locked_joints": []}}, [], r"\[robot\] locked_joints: has no effect"),
    (PLANAR, {"trajectory": {"waypoints": [{"duration_s": 1.0}]}}, [],
     r"\[trajectory\] waypoints: has no effect with builtin"),
    (BAXTER, {"robot": {"variant": "paper"}}, [], r"\[robot\] variant: has no effect with a URDF"),
    (BAXTER, {"trajectory": {"corners": [[0, 0, 0], [1, 1, 1]]}}, [],
     r"\[trajectory\] corners: has no effect with a URDF robot"),
    (BAXTER, {"trajectory": {"closed": False}}, [], r"\[trajectory\] closed: has no effect"),
    (BAXTER, {"trajectory": {"waypoints": []}}, [],
     r"\[trajectory\] waypoints: expected a non-empty list of tables \[\[trajectory.waypoints\]\], "
     r"got \[\]"),
    (PLANAR, {"trajectory": {"corners": [[0.0, 0.9, 0.0]]}}, [],
     r"\[trajectory\] corners: expected a list of >= 2 corners"),
]


def _merge(doc: dict, extra: dict) -> dict:
    for name, value in extra.items():
        if isinstance(value, dict) and isinstance(doc.get(name), dict):
            _merge(doc[name], value)
        else:
            doc[name] = value
    return doc


@pytest.mark.parametrize("path, extra, overrides, pattern", NO_EFFECT,
                         ids=[f"{p.stem}:{e or o}" for p, e, o, _ in NO_EFFECT])
def test_keys_without_effect_are_errors(path, extra, overrides, pattern):
    message = error_of(_merge(doc_of(path), copy.deepcopy(extra)), path, overrides)
    assert message.startswith(f"{path}: ") and re.search(pattern, message), message


def test_model_free_settings_are_read_with_the_model_free_controller():
    doc = doc_of(BAXTER)
    del doc["controller"]["posture_kp"], doc["controller"]["posture_kd"]
    doc["controller"].update(type="model_free", model_free={"mass": 2.5, "initial_estimate":
                                                            "static_hold"})
    mf = read_scenario(doc, BAXTER).controller.model_free
    assert (mf.mass, mf.initial_estimate, mf.delay_steps) == (2.5, "static_hold", 1)


# --- overrides ---------------------------------------------------------------------------------------------
def test_overrides_change_the_result():
    s = load_scenario(BAXTER, ["plant.step_s=2.5e-4", "plant.mujoco.weld_solref=[0.001, 1.0]",
                               "plant.type=mujoco", "controller.kp=300",
                               "trajectory.waypoints.1.duration_s=2.0", "name=other",
                               "robot.initial_configuration.right_s0=0.5"])
    assert s.plant.step_s == 2.5e-4 and s.plant.mujoco.weld_solref == (0.001, 1.0)
    assert s.plant.type == "mujoco" and s.controller.kp == 300.0 and s.name == "other"
    assert s.trajectory.waypoints[1].duration_s == 2.0
    assert s.robot.initial_configuration["right_s0"] == 0.5
    assert load_scenario(BAXTER, ["controller.kp=1", "controller.kp=2"]).controller.kp == 2.0
    assert load_scenario(BAXTER).plant.step_s == 5e-4  # the file is not changed


def test_overrides_leave_the_document_alone():
    doc = doc_of(BAXTER)
    before = copy.deepcopy(doc)
    read_scenario(doc, BAXTER, ["plant.step_s=2.5e-4", "trajectory.waypoints.0.duration_s=1",
                                "robot.q_locked.head_pan=0.1"])
    assert doc == before


@pytest.mark.parametrize("case", CASES, ids=[_id(c) for c in CASES])
def test_an_override_is_checked_exactly_like_the_file(case):
    """The message of a bad override is the file's message, with the override named first."""
    k, bad = case
    doc, path = base_doc(k.path)
    from_file = error_of(set_in(copy.deepcopy(doc), k.path, bad), path)
    text = ".".join(str(p) for p in k.path) + "=" + _toml_value(bad)
    from_override = error_of(doc, path, [text])
    assert from_override == from_file.replace(f"{path}: ", f"{path}: override {text!r}: ", 1)


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float) and not math.isfinite(v):
        return "nan" if math.isnan(v) else "inf" if v > 0 else "-inf"
    if isinstance(v, str):
        return '"' + v + '"'
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k} = {_toml_value(x)}" for k, x in v.items()) + "}"
    return repr(v)


def test_an_override_of_an_unknown_key_names_the_override():
    message = error_of(doc_of(BAXTER), BAXTER, ["plant.stepp=1"])
    assert message == (f"{BAXTER}: override 'plant.stepp=1': [plant] stepp: unknown key (did you "
                       f"mean 'step_s'?); expected one of ['type', 'step_s', "
                       f"'joint_friction_coulomb', 'joint_friction_viscous', 'torque_delay_s', "
                       f"'torque_noise', 'seed', 'push_time_s', 'push_duration_s', 'push_force', "
                       f"'push_profile', 'mass_change_time_s', 'mass_change_kg', "
                       f"'mass_change_offset', 'pinocchio', 'mujoco']")
    assert "override 'plant.pinocchio.weld_solref=[0.001, 1.0]': [plant.pinocchio] weld_solref" in \
        error_of(doc_of(BAXTER), BAXTER, ["plant.pinocchio.weld_solref=[0.001, 1.0]"])
    assert "override 'name.x=1': [name] is 'baxter_box', not a table" in \
        error_of(doc_of(BAXTER), BAXTER, ["name.x=1"])
    assert "[trajectory.waypoints] is a list of 5; expected an index 0..4, got '7'" in \
        error_of(doc_of(BAXTER), BAXTER, ["trajectory.waypoints.7.duration_s=1"])


def test_a_cross_check_names_the_override_that_caused_it():
    message = error_of(doc_of(BAXTER), BAXTER, ["plant.type=mujoco", "plant.step_s=2e-3"])
    assert "override 'plant.step_s=2e-3'" in message
    message = error_of(doc_of(BAXTER), BAXTER, ["plant.type=mujoco",
                                                "plant.mujoco.weld_solref=[0.0005, 1.0]"])
    assert "override 'plant.mujoco.weld_solref=[0.0005, 1.0]': [plant.mujoco] weld_solref: " \
           "expected a time constant >= 2 step_s = 0.001 s" in message


@pytest.mark.parametrize("text, value", [
    ("plant.type=mujoco", "mujoco"),  # a bare word is a string
    ('plant.type="mujoco"', "mujoco"),
    ("plant.step_s = 5e-4", 5e-4),
    ("plant.mujoco.weld_solref=[0.001, 1.0]", [0.001, 1.0]),
    ("trajectory.closed=false", False),
    ("robot.q_locked={head_pan = 0.1}", {"head_pan": 0.1}),
    ("robot.urdf=example-robot-data:baxter_description/urdf/baxter.urdf",
     "example-robot-data:baxter_description/urdf/baxter.urdf"),
])
def test_parse_override(text, value):
    assert parse_override(text) == (tuple(text.split("=")[0].strip().split(".")), value)


@pytest.mark.parametrize("text, pattern", [
    ("foo", r"override 'foo': expected section.key=value .*no '=' found"),
    ("=1", r"expected a key path"),
    ("plant..step_s=1", r"expected a key path"),
    ("plant step_s=1", r"expected a key path"),
    ("plant.step_s=", r"expected a value after '='"),
    ("plant.step_s=[1,", r"expected a TOML value .*got '\[1,'"),
    ('plant.type="mujoco', r"expected a TOML value"),
    ("plant.step_s=1 w = 2", r"expected a TOML value"),
    ("plant.step_s=" + "[" * 3000, r"expected a TOML value"),
])
def test_malformed_overrides(text, pattern):
    with pytest.raises(ScenarioError, match=pattern):
        parse_override(text)
    with pytest.raises(ScenarioError, match=pattern):
        load_scenario(BAXTER, [text])


# --- reading never tracebacks ------------------------------------------------------------------------------
@pytest.mark.parametrize("content, pattern", [
    (b'name = "\xff"\n', r"not UTF-8 text: byte 0xff on line 1"),
    (b"name = \n", r"not valid TOML"),
    (b"[robot]\n[robot]\n", r"not valid TOML"),
    (b"v = " + b"[" * 5000 + b"]" * 5000, r"not valid TOML"),
    (b"a" + b".a" * 3000 + b" = 1\n", r"a: unknown key"),
    (b"", r"\[robot\]: missing; expected a table"),
])
def test_unreadable_files(tmp_path, content, pattern):
    f = tmp_path / "x.toml"
    f.write_bytes(content)
    with pytest.raises(ScenarioError, match=rf"^{re.escape(str(f))}: {pattern}"):
        load_scenario(f)


def test_a_folder_or_a_missing_file(tmp_path):
    with pytest.raises(ScenarioError, match="is a folder; expected a scenario file"):
        load_scenario(tmp_path)
    with pytest.raises(ScenarioError, match="does not exist; expected a scenario file"):
        load_scenario(tmp_path / "none.toml")


@pytest.mark.parametrize("overrides, pattern", [
    (['robot.locked_joints=["head_pan", "head_pan"]'],
     r"\[robot\] locked_joints: expected distinct entries, got \['head_pan'\] more than once"),
    (["robot.damping=nan"], r"\[robot\] damping: expected a number >= 0, got nan"),
    (["robot.damping=inf"], r"\[robot\] damping: expected a number >= 0, got inf"),
    (["robot.gravity=[0, 0, -inf]"], r"\[robot\] gravity: expected a list of 3 numbers"),
    (["object.mass=1e400"], r"\[object\] mass: expected a positive number, got inf"),
    (["object.mass=" + "9" * 400], r"\[object\] mass: expected a positive number"),
    (["object.mass=true"], r"\[object\] mass: expected a positive number, got True"),
    (["controller.kp=false"], r"\[controller\] kp: expected a positive number, got False"),
    (["run.gif_frames=60.0"], r"\[run\] gif_frames: expected an integer in \[2, 1000\], got 60.0"),
    (["robot.q_locked=" + "{a = " * 50 + "1" + "}" * 50],
     r"\[robot\] q_locked: expected a table of name = number, got \{'a': \{'a': \{'a': \{\.\.\.\}"),
    (["object.inertia=[[1, 0, 0], [0, 1, 0], [0, 0, 1]]"], r"exactly one of 'size'"),
    (["robot.q_locked.nojoint=0.1"], r"\[robot\] q_locked: joint 'nojoint' is not in locked_joints"),
    (["robot.urdf=none.urdf"], r"\[robot\] urdf: expected a URDF file, .*none.urdf does not exist"),
    (["controller.rate_hz=333"], r"\[plant\] step_s: expected a step that divides the control "
                                 r"period 1/333 s, got 0.0005 s"),
    (["plant.mujoco.weld_solimp=[1.0, 0.9999, 0.001]"], r"expected d0 and dmax <= 0.9999"),
])
def test_bad_values_are_scenario_errors(overrides, pattern):
    with pytest.raises(ScenarioError, match=rf"^{re.escape(str(BAXTER))}: override .*{pattern}"):
        load_scenario(BAXTER, overrides)


def test_a_bad_inertia():
    doc = doc_of(BAXTER)
    del doc["object"]["size"]
    for inertia, pattern in [([[1, 0, 0], [0, 1, 0]], "expected a 3x3 matrix"),
                             ([[1, 0.5, 0], [0, 1, 0], [0, 0, 1]], "expected a symmetric matrix"),
                             ([[1, 0, 0], [0, 1, 0], [0, 0, -1]], "expected a positive definite")]:
        doc["object"]["inertia"] = inertia
        assert re.search(rf"\[object\] inertia: {pattern}", error_of(doc, BAXTER))
    doc["object"]["inertia"] = [[0.1, 0, 0], [0, 0.2, 0], [0, 0, 0.3]]
    assert read_scenario(doc, BAXTER).object.inertia[2] == (0.0, 0.0, 0.3)


TOML_VALUES = st.recursive(
    st.none() | st.booleans() | st.integers(-10**20, 10**20) | st.floats(allow_nan=True)
    | st.text(max_size=8),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=6), inner,
                                                                max_size=3),
    max_leaves=8)


@settings(max_examples=300, derandomize=True, deadline=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(st.sampled_from(KEYS), TOML_VALUES)
def test_any_value_of_any_key_is_a_scenario_or_a_scenario_error(k, value):
    doc, path = base_doc(k.path)
    if value is None:  # TOML has no null: drop the key instead
        node = doc
        for p in k.path[:-1]:
            node = node.setdefault(p, {}) if isinstance(node, dict) else node[p]
        node.pop(k.path[-1], None)
    else:
        set_in(doc, k.path, value)
    try:
        read_scenario(doc, path)
    except ScenarioError as e:
        assert str(e).startswith(f"{path}: ")


# --- build ------------------------------------------------------------------------------------------------
def test_build_of_a_urdf_robot():
    s = load_scenario(BAXTER)
    setup = build(s)
    T_a, T_b = (np.asarray(T) for T in setup.system.hand_poses(setup.q0))
    assert np.allclose(setup.T_o0[:3, 3], 0.5 * (T_a[:3, 3] + T_b[:3, 3]), atol=1e-12)
    assert np.allclose(setup.T_o0[:3, :3], np.eye(3))
    assert np.allclose(setup.system.object.inertia, pin.Inertia.FromBox(2.0, 0.2, 0.45, 0.2).inertia)
    assert setup.system.object.mass == 2.0 and setup.object_size == (0.2, 0.45, 0.2)
    assert set(setup.q_locked) == set(s.robot.locked_joints)
    assert setup.urdf.is_file() and setup.reference.poses.shape == (6, 4, 4)
    assert np.allclose(setup.reference.poses[1][:3, 3] - setup.T_o0[:3, 3], [0.0, 0.0, 0.10])
    assert np.allclose(setup.reference.poses[3][:3, :3],
                       pin.exp3(np.radians([0.0, 0.0, 25.0])) @ setup.T_o0[:3, :3])
    shifted = build(load_scenario(BAXTER, ["object.com_offset=[0.0, 0.0, 0.02]"]))
    assert np.allclose(shifted.T_o0[:3, 3] - setup.T_o0[:3, 3], [0.0, 0.0, 0.02])
    assert build(load_scenario(BAXTER, ["robot.q_locked.head_pan=0.3"])).q_locked["head_pan"] == 0.3
    scaled = build(load_scenario(BAXTER, ["object.inertia_scale=2.5"]))
    assert np.allclose(scaled.system.object.inertia, 2.5 * np.asarray(setup.system.object.inertia),
                       rtol=1e-14, atol=0)
    assert scaled.system.object.mass == setup.system.object.mass
    with pytest.raises(ScenarioError, match="inertia_scale"):
        load_scenario(BAXTER, ["object.inertia_scale=0"])


def test_build_of_the_builtin_planar_system():
    from bimanual.systems import paper_planar_system

    setup = build(load_scenario(PLANAR))
    expected = paper_planar_system("paper")
    assert setup.system.serialized_robot() == expected.serialized_robot()
    assert np.array_equal(setup.q0, expected.reference_configuration)
    assert np.allclose(setup.reference.sample(0.0)[0], [0.0, 0.9, 0.0])
    assert np.allclose(setup.reference.sample(1.5)[0], [-0.5, 0.5, math.pi / 3])
    assert setup.reference.duration == 4.5 and setup.horizon_s == 4.5 and setup.urdf is None
    opened = build(load_scenario(PLANAR, ["trajectory.closed=false"]))
    assert np.allclose(opened.reference.sample(4.5)[0], [0.5, 0.5, -math.pi / 3])


@pytest.mark.parametrize("path, overrides, pattern", [
    (BAXTER, ["trajectory.waypoints.1.position=[1.5, 0.0, 0.0]"],
     r"\[trajectory.waypoints\[1\]\]: outside the robot's reach"),
    (BAXTER, ["robot.frame_a=no_hand"], r"\[robot\] frame_a: unknown frame 'no_hand'"),
    (BAXTER, ['robot.locked_joints=["no_joint"]'], r"\[robot\] locked_joints: unknown joint"),
    (BAXTER, ["robot.initial_configuration.foo=1"],
     r"\[robot.initial_configuration\]: expected one value for each free joint .* unknown \['foo'\]"),
    (BAXTER, ["robot.frame_b=right_gripper"], r"\[robot\] frame_b: expected a frame other than "
                                              r"frame_a"),
    (PLANAR, ["trajectory.corners=[[0.0, 1.0, 0.0], [0.5, 0.5, 0.0]]"],
     r"\[trajectory\] corners: expected the first corner at the object's initial pose "
     r"\[0.0, 0.9, 0.0\]"),
])
def test_build_errors_name_the_key(path, overrides, pattern):
    with pytest.raises(ScenarioError, match=rf"^{re.escape(str(path))}: override '.*': {pattern}"):
        build(load_scenario(path, overrides))


# --- Python version and layering ---------------------------------------------------------------------------
@pytest.mark.parametrize("module", MODULES, ids=lambda m: m.__name__)
def test_syntax_of_python_3_9(module):
    ast.parse(Path(module.__file__).read_text(), feature_version=(3, 9))


def test_annotations_evaluate_on_python_3_9():
    """get_type_hints evaluates the schema's annotations: no ``X | Y`` (3.10+) among them."""
    tables = [k.hint for k in KEYS if k.is_table] + [Scenario]
    for cls in tables:
        for f in fields(cls):
            assert "|" not in str(f.type), f"{cls.__name__}.{f.name}: {f.type}"


def test_tomli_before_python_3_11():
    code = textwrap.dedent(f"""
        import sys
        sys.modules["tomllib"] = None  # as on Python 3.9 and 3.10
        from bimanual.study import scenario
        assert scenario.tomllib.__name__ == "tomli", scenario.tomllib
        assert scenario.load_scenario({str(BAXTER)!r}, ["plant.type=mujoco"]).plant.type == "mujoco"
        assert "bimanual.study.paper" not in sys.modules, "the scenario reader imports no study"
    """)
    subprocess.run([sys.executable, "-c", code], check=True)


def test_pyproject_asks_for_tomli_before_python_3_11():
    pyproject = read_document(ROOT / "pyproject.toml")
    assert pyproject["project"]["requires-python"] == ">=3.9"
    deps = [d.replace(" ", "") for d in pyproject["project"]["dependencies"]]
    assert any(d.startswith("tomli>=") and d.endswith(';python_version<"3.11"') for d in deps), deps
