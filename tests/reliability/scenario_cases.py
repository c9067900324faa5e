"""Cases of the scenario loader: ``load_scenario(path, overrides)`` then ``build(s, short=True)``
on the files of scenarios/, changed through ``--set`` overrides (every key of the schema, with
values chosen from its type and range), through edited copies of the files (one line changed,
removed or repeated), and as whole files that are not scenarios at all.

An error must name the key (``step_s``), or for a file that cannot be read, the file. The answer
of an accepted scenario is the numbers of its Setup (q0, horizon, controller and plant
settings), checked for finiteness.
"""

from __future__ import annotations

import dataclasses
import re
import tempfile
from pathlib import Path
from typing import Iterator, Optional

import numpy as np

from cases import Case
from runner import REPO

SCENARIOS = REPO / "scenarios"
TARGET = "scenario loader"
#: Keys whose value is a position or a force: 1e300 is a mistake, not merely a large number.
PHYSICAL = {"gravity", "position", "com_offset", "rotvec_deg", "corners", "initial_configuration"}
#: Keys whose value sets the work of a run: a huge one must be refused by a documented bound.
RESOURCES = {"horizon_s": "1e9", "short_horizon_s": "1e9", "gif_frames": "100000000",
             "delay_steps": "100000000", "proximal_max_iter": "1000000000", "rate_hz": "1e9",
             "torque_delay_s": "1e9", "latency_s": "1e9"}
#: [plant] keys of the MuJoCo plant's imperfections and events: tried with plant.type = mujoco.
MUJOCO_PLANT_KEYS = ("joint_friction_coulomb", "joint_friction_viscous", "torque_delay_s",
                     "torque_noise", "seed", "push_time_s", "push_duration_s", "push_force",
                     "push_profile", "mass_change_time_s", "mass_change_kg", "mass_change_offset")


def numbers_of(setup) -> dict:
    """The numbers of a Setup that a run would use."""
    out = {"q0": np.asarray(setup.q0, dtype=float), "horizon_s": float(setup.horizon_s)}
    for part in (setup.controller, setup.plant, setup.sensors):
        for f in dataclasses.fields(part):
            value = getattr(part, f.name)
            if value == float("inf") and f.metadata.get("allow_inf"):
                continue  # inf: no bound, or an event that never happens
            if isinstance(value, (int, float)) and not isinstance(value, bool):
                out[f"{type(part).__name__}.{f.name}"] = float(value)
    return out


def load_and_build(path: Path, overrides=(), text: Optional[bytes] = None, name: str = "case.toml"):
    """load_scenario + build (short), from the file or from ``text`` written in a scratch folder."""
    from bimanual.study import scenario

    if text is None:
        return numbers_of(scenario.build(scenario.load_scenario(path, list(overrides)), short=True))
    with tempfile.TemporaryDirectory() as d:
        copy = Path(d) / name
        copy.write_bytes(text)
        return numbers_of(scenario.build(scenario.load_scenario(copy, list(overrides)), short=True))


def _values(key) -> Iterator[tuple]:
    """(category, TOML text, valid) for one schema key, from its type, range and choices."""
    import typing

    hint, domain, name = key.hint, key.domain, key.path[-1]
    choices = key.field.metadata.get("choices")
    big = "false" if name in PHYSICAL else "none"
    # a domain is (">", 0), (">=", 0) or ("in", lower, upper) with lower >= 0 (bimanual.study.reader)
    op = domain[0] if domain else ""
    positive = op == ">" or (op == "in" and domain[1] > 0)
    if op == "in":
        big = "false"  # above a documented upper bound
    meta = key.field.metadata
    if hint is float:
        inf_ok = bool(meta.get("allow_inf"))  # inf: no bound (e.g. [grasp] f_max)
        yield from (("non-finite", "nan", False), ("non-finite", "inf", inf_ok), ("non-finite", "-inf", False),
                    ("extreme value", "1e300", big), ("wrong type", '"1.0"', False), ("wrong type", "[1.0]", False),
                    ("wrong type", "true", False))
        if op:
            yield "out of range", "-1.0", False
            yield "out of range", "0.0", not positive
        if name in RESOURCES:
            yield "resource bomb", RESOURCES[name], False
    elif hint is int:
        zero_ok = op == ">=" or (op == "in" and domain[1] <= 0)  # e.g. noslip iterations: 0 is off
        yield from (("out of range", "0", zero_ok), ("out of range", "-1", False), ("wrong type", "1.5", False),
                    ("wrong type", '"2"', False), ("out of range", "99999999999999999999", False))
        if name in RESOURCES:
            yield "resource bomb", RESOURCES[name], False
    elif hint is str:
        yield from (("wrong type", "1", False), ("wrong type", '["a"]', False))
        if meta.get("or_numbers"):  # a choice or a list of positive numbers (torque limits)
            yield from (("out of range", "[-1.0]", False), ("non-finite", "[nan]", False),
                        ("shape", "[]", False))
        if choices:
            yield from (("name", '"no_such_choice"', False), ("name", '""', False),
                        ("name", f'"{choices[0].upper()}"', False))
    elif hint is bool:
        yield from (("wrong type", "1", False), ("wrong type", '"yes"', False))
    elif typing.get_origin(hint) is tuple or hint is tuple:
        inner = typing.get_args(hint)
        if inner and typing.get_origin(inner[0]) is tuple:  # a 3x3 matrix or a list of corners
            yield from (("shape", "[]", False), ("shape", "[[1.0, 2.0]]", False),
                        ("wrong type", '[["a", 0.0, 0.0]]', False), ("non-finite", "[[nan, 0.0, 0.0]]", False))
        elif inner and inner[0] is str:
            return  # lists of names: in _names_of_lists
        elif len(inner) == 2 and inner[1] is Ellipsis:  # any number of numbers (squeeze_des)
            scalar_ok = bool(meta.get("scalar_ok"))
            yield from (("shape", "[]", True), ("shape", "[1.0]", True),
                        ("shape", "[1.0, 1.0, 1.0, 1.0]", False),  # more than k = 3 in the plane
                        ("shape", "[1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0]", False),
                        ("non-finite", "[nan]", False), ("extreme value", "[1e300]", False),
                        ("wrong type", '["a"]', False), ("wrong type", "1.0", scalar_ok),
                        ("wrong type", "true", False))
        elif not inner or inner[0] is float:
            yield from (("shape", "[]", False), ("shape", "[1.0]", False),
                        ("shape", "[1.0, 1.0, 1.0, 1.0]", False),
                        ("non-finite", "[nan, 1.0, 1.0]", False), ("extreme value", "[1e300, 1.0, 1.0]", big),
                        ("wrong type", '["a", 1.0, 1.0]', False), ("wrong type", "1.0", False))
            if domain:
                yield "out of range", "[-1.0, 1.0, 1.0]", False
    elif typing.get_origin(hint) is dict:
        yield from (("name", "{no_such_joint = 0.0}", False), ("non-finite", "{right_s0 = nan}", False),
                    ("wrong type", "[1.0]", False), ("wrong type", '{right_s0 = "a"}', False))


def _file_for(path: tuple) -> tuple:
    """(file, overrides that make the key used) for a key path: URDF keys on Baxter's file,
    the model-free and MuJoCo keys with their type chosen, the rest on the planar file."""
    top = path[0]
    surface_keys = ("contact_", "pad_", "temporary_weld")
    if path[-1] in ("contact_torsional_friction", "contact_rolling_friction"):  # need condim 6
        return "baxter_box_friction.toml", ("plant.mujoco.contact_condim=6",)
    if top == "grasp" or (path[:2] == ("plant", "mujoco")
                          and any(path[-1].startswith(p) for p in surface_keys)):
        return "baxter_box_friction.toml", ()  # a surface grasp: its keys have an effect
    if "contacts" in path:  # a floating base's world contacts: the point contacts have a radius
        return ("centauro_box_standing.toml" if path[-1] == "radius"
                else "talos_box_standing.toml"), ()
    if path[:2] in (("robot", "floating_base"), ("robot", "base_position"),
                    ("robot", "base_rpy_deg")) or path[-1] in ("com_task", "com_kp", "com_kd"):
        return "talos_box_standing.toml", ()
    if top in ("robot", "object") and path[-1] not in ("builtin", "variant") or "waypoints" in path:
        return "baxter_box.toml", ()
    if path[:2] == ("controller", "model_free"):
        return "planar_paper.toml", ("controller.type=model_free",)
    if path[:2] == ("plant", "mujoco") or (path[0] == "plant" and path[-1] in MUJOCO_PLANT_KEYS):
        return "planar_paper.toml", ("plant.type=mujoco",)
    return "planar_paper.toml", ()


def _overrides() -> Iterator[Case]:
    from bimanual.study.schema import schema_keys

    for name in ("planar_paper.toml", "baxter_box.toml", "centauro_box.toml",
                 "baxter_box_friction.toml", "baxter_heavy_box.toml", "talos_box_standing.toml",
                 "centauro_box_standing.toml"):
        yield Case("control", TARGET, f"load_scenario({name})", True,
                   run=lambda name=name: load_and_build(SCENARIOS / name))
    for file, extra in (("planar_paper.toml", ("controller.cost=contact_force",)),
                        ("planar_paper.toml", ("controller.type=model_free",)),
                        ("planar_paper.toml", ("plant.type=mujoco",)),
                        ("baxter_box.toml", ("controller.rate_hz=400", "plant.step_s=2.5e-4"))):
        yield Case("control", TARGET, f"load_scenario({file}, {list(extra)})", True,
                   run=lambda file=file, extra=extra: load_and_build(SCENARIOS / file, extra))
    for key in schema_keys():
        if key.is_table or key.is_table_list or key.path[-1] in ("urdf", "builtin", "locked_joints"):
            continue
        dotted = ".".join(str(p) for p in key.path)
        file, extra = _file_for(key.path)
        for category, value, valid in _values(key):
            ok = None if valid == "none" else (valid is True)
            text = f"{dotted}={value}"
            yield Case(category, TARGET, f"load_scenario({file}, --set {text})", ok, (key.path[-1],),
                       run=lambda file=file, extra=extra, text=text: load_and_build(SCENARIOS / file,
                                                                                    (*extra, text)))
    yield from _names_of_lists()
    for text, expect in (("plant.step_s", ("plant.step_s", "=")), ("=1", ("key",)),
                         ("plant..step_s=1", ("plant",)),
                         ("no_such_table.key=1", ("no_such_table",)), ("plant.no_such_key=1", ("no_such_key",)),
                         ("plant.step_s=[1e-4", ("step_s",)),
                         ("plant.step_s=" + "[" * 5000 + "]" * 5000, ("step_s",))):
        yield Case("flag", TARGET, f"load_scenario(planar_paper.toml, --set {text[:40]})", False, expect,
                   run=lambda text=text: load_and_build(SCENARIOS / "planar_paper.toml", (text,)))


def _names_of_lists() -> Iterator[Case]:
    from bimanual.systems import BAXTER_LOCKED_JOINTS

    locked = list(BAXTER_LOCKED_JOINTS)
    for label, value, ok in (("a duplicate", locked + [locked[0]], False),
                             ("universe", locked + ["universe"], False),
                             ("unknown", locked + ["no_such_joint"], False), ("empty name", locked + [""], False),
                             ("not a list", '"head_pan"', False), ("list of numbers", "[1, 2]", False)):
        text = value if isinstance(value, str) else "[" + ", ".join(f'"{j}"' for j in value) + "]"
        yield Case("name", TARGET, f"load_scenario(baxter_box.toml, --set robot.locked_joints={label})", ok,
                   ("locked_joints",), run=lambda text=text: load_and_build(
                       SCENARIOS / "baxter_box.toml", (f"robot.locked_joints={text}",)))


def _edits() -> Iterator[Case]:
    """Edited copies of the files: each ``key = value`` line with a bad value, removed, or
    repeated (a TOML error that must still name the key)."""
    for file in ("planar_paper.toml", "baxter_box.toml"):
        lines = (SCENARIOS / file).read_text().splitlines(keepends=True)
        table, seen = "", {}
        for i, line in enumerate(lines):
            header = re.match(r"\s*(\[+)([^\]]+)\]+", line)
            if header:
                table = header.group(2)
                if header.group(1) == "[[":  # an array of tables: name its entries by index
                    seen[table] = seen.get(table, -1) + 1
                    table = f"{table}[{seen[table]}]"
                continue
            m = re.match(r"(\s*)([A-Za-z0-9_]+)(\s*=\s*)(.*?)(\s*(#.*)?)$", line.rstrip("\n"))
            if not m or (table == "robot.initial_configuration" and m.group(2) != "right_s0"):
                continue
            key, value = m.group(2), m.group(4)
            if value.startswith("[") and value.count("[") != value.count("]"):
                continue  # a list that goes on over several lines
            where = f"[{table}] {key}" if table else key
            # an error may name the key or its table (e.g. the waypoint a removed position moves)
            expect = (key, table.split(".")[-1].split("[")[0]) if table else (key,)
            text_ok = None if value.startswith('"') else False  # a name may be any text
            for label, new, ok in (("= nan", f"{m.group(1)}{key} = nan\n", False),
                                   ('= "text"', f'{m.group(1)}{key} = "text"\n', text_ok),
                                   ("removed", "", None), ("repeated", line + line, False)):
                if label == "= nan" and value.startswith('"'):
                    continue
                text = "".join(lines[:i] + [new] + lines[i + 1:]).encode()
                yield Case("file", TARGET, f"load_scenario({file} with {where} {label})", ok, expect,
                           run=lambda text=text: load_and_build(None, text=text))


def _whole_files() -> Iterator[Case]:
    """Files that are not scenarios: the error must name the file."""
    planar = (SCENARIOS / "planar_paper.toml").read_bytes()
    nested = b"x = " + b"[" * 100000 + b"]" * 100000 + b"\n"
    files = [("empty", b"", ("robot", "trajectory", "case.toml")),
             ("binary", bytes(range(256)) * 4, ("case.toml",)),
             ("a non-UTF-8 byte in a comment", planar.replace(b"# The planar", b"# The \xff planar", 1),
              ("case.toml",)),
             ("a NUL byte", planar.replace(b"\n", b"\n\0", 1), ("case.toml",)),
             ("a byte-order mark", b"\xef\xbb\xbf" + planar, ("case.toml",)),
             ("arrays nested 100000 deep", nested, ("case.toml",)),
             ("a table repeated", planar + b"\n[controller]\nkp = 1.0\n", ("controller", "case.toml")),
             ("an unknown table", planar + b"\n[no_such_table]\nx = 1\n", ("no_such_table",)),
             ("an unknown top-level key", b"no_such_key = 1\n" + planar, ("no_such_key",)),
             ("name with a slash", planar.replace(b'name = "planar_paper"', b'name = "../../outside"'), ("name",)),
             ("name empty", planar.replace(b'name = "planar_paper"', b'name = ""'), ("name",))]
    for label, text, expect in files:
        ok = None if label in ("a byte-order mark", "name empty") else False
        yield Case("file", TARGET, f"load_scenario(planar_paper.toml as {label})", ok, expect,
                   run=lambda text=text: load_and_build(None, text=text))
    crlf = planar.replace(b"\n", b"\r\n")
    yield Case("control", TARGET, "load_scenario(planar_paper.toml with CRLF line ends)", True,
               run=lambda: load_and_build(None, text=crlf))
    for label, path, expect in (("missing", "no_such_file.toml", ("no_such_file.toml",)),
                                ("a folder", ".", ("folder",))):
        yield Case("file", TARGET, f"load_scenario({label})", False, expect,
                   run=lambda path=path: load_and_build(SCENARIOS / path))


def cases(rng: np.random.Generator) -> list:
    del rng
    return [*_overrides(), *_edits(), *_whole_files()]
