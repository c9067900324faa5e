"""Cases of the command line: ``python -m bimanual.cli simulate / reproduce / bench / example /
sweep``
with bad flags, bad files, bad output paths, plants that diverge, and valid runs as controls.

Each command runs in a scratch folder (its working directory, so a default ``results/`` lands
there) with a 60 s limit. A bad input must end with a nonzero exit status, no traceback, and a
message naming the flag, the key or the file; a valid one with status 0 and a finite
summary.json.
"""

from __future__ import annotations

from typing import Iterator, Sequence

import numpy as np

from cases import Case

TARGET = "CLI"
PLANAR = "{repo}/scenarios/planar_paper.toml"
BAXTER = "{repo}/scenarios/baxter_box.toml"
TALOS = "{repo}/scenarios/talos_box_standing.toml"  #: a floating base on its soles
CENTAURO = "{repo}/scenarios/centauro_box_standing.toml"  #: a floating base on its wheels
SIM = ("--short", "--no-video", "--out", "{tmp}/out")  #: a quick simulate run (0.5 s simulated)
BENCH = ("bench", "--fast", "--no-scaling", "--robots", "planar", "--states", "5", "--repeats", "1")
RATE = "{repo}/sweeps/rate.toml"
SWEEP = ("--short", "--limit", "2", "--workers", "1", "--no-progress", "--out", "{tmp}/out")


def cli(category: str, argv: Sequence[str], valid, expect: Sequence[str] = (), files=(),
        label: str = "") -> Case:
    """A case of ``python -m bimanual.cli *argv``; the call text is the command a user types,
    with ``label`` saying what is wrong with a file it names."""
    text = " ".join(a if a else "''" for a in argv).replace("{repo}/", "").replace("{tmp}/", "")
    text = text if len(text) < 120 else text[:100] + "..."
    return Case(category, TARGET, f"bimanual {text}" + (f" [{label}]" if label else ""), valid,
                tuple(expect) if valid is not True else (), argv=("bimanual.cli", *argv), files=tuple(files))


def _controls() -> Iterator[Case]:
    yield cli("control", ["example"], True)
    yield cli("control", ["example", "--variant", "authors"], True)
    yield cli("control", ["simulate", PLANAR, *SIM], True)
    yield cli("control", ["simulate", BAXTER, *SIM], True)
    yield cli("control", ["simulate", PLANAR, *SIM, "--plant", "mujoco"], True)
    yield cli("control", ["simulate", PLANAR, *SIM, "--set", "controller.type=model_free"], True)
    yield cli("control", [*BENCH, "--json", "{tmp}/bench.json"], True)
    yield cli("control", ["reproduce", "--fast", "--out", "{tmp}/out"], True)
    yield cli("control", ["sweep", RATE, *SWEEP], True)
    for command in ("simulate", "bench", "reproduce", "example", "sweep"):
        yield cli("control", [command, "--help"], True)
    for scenario in (TALOS, CENTAURO):  # the whole body, on both plants
        for plant in ("pinocchio", "mujoco"):
            yield cli("control", ["simulate", scenario, *SIM, "--plant", plant], True)


def _standing() -> Iterator[Case]:
    """A floating-base scenario's own keys, overridden with what they must refuse."""
    sets = [("robot.contacts=[]", ("contacts",)), ("robot.floating_base=false", ("contacts",)),
            ("robot.base_position=[0,0,nan]", ("base_position",)),
            ("robot.base_rpy_deg=[0,1e300,0]", ("base_rpy_deg",)),
            ('robot.contacts=[{frame="nope",type="surface"}]', ("frame",)),
            ('robot.contacts=[{frame="left_sole_link",type="wheel"}]', ("type",)),
            ('robot.contacts=[{frame="left_sole_link",type="surface",friction=-1}]', ("friction",)),
            ('robot.contacts=[{frame="left_sole_link",type="surface",half_lengths=[0,0.1]}]',
             ("half_lengths",)),
            ("controller.com_kp=-1", ("com_kp",)), ("controller.com_kd=nan", ("com_kd",)),
            ("controller.torque_limits=-5", ("torque_limits",))]
    for text, expect in sets:  # the label keeps the cut call texts apart
        yield cli("flag", ["simulate", TALOS, *SIM, "--set", text], False, expect,
                  label=" ".join(expect) + (" " + text.split(",")[-1] if "{" in text else ""))


def _flags() -> Iterator[Case]:
    for value, ok in (("nan", False), ("inf", False), ("-inf", False), ("0", False), ("-1", False),
                      ("1e-9", False), ("abc", False), ("''", False), ("0.005", True), ("1e300", False)):
        yield cli("flag", ["simulate", PLANAR, *SIM, "--horizon", value.strip("'")], ok, ("horizon",))
    yield cli("resource bomb", ["simulate", PLANAR, *SIM, "--horizon", "1e6"], False, ("horizon",))
    for value in ("bogus", "", "MUJOCO"):
        yield cli("flag", ["simulate", PLANAR, *SIM, "--plant", value], False, ("plant",))
    sets = [("=1", ("set", "key")), ("plant", ("plant", "=")), ("plant.step_s=", ("step_s",)),
            ("plant.step_s=nan", ("step_s",)), ("controller.kp=-1", ("kp",)), ("no_such.key=1", ("no_such",)),
            ("controller.rate_hz=1e-3", ("rate_hz", "horizon")), ('name="../../outside"', ("name",)),
            ("controller.cost=bogus", ("cost",)), ("run.gif_frames=1", ("gif_frames",))]
    for text, expect in sets:
        yield cli("flag", ["simulate", PLANAR, *SIM, "--set", text], False, expect)
    yield cli("resource bomb", ["simulate", PLANAR, *SIM, "--set", "plant.step_s=1e-9"], False, ("step_s",))
    yield cli("resource bomb", ["simulate", PLANAR, *SIM, "--set", "controller.type=model_free", "--set",
                                "controller.model_free.delay_steps=100000000"], False, ("delay_steps",))
    yield cli("resource bomb", ["simulate", PLANAR, *SIM, "--set", "run.short_horizon_s=1e6"], False,
              ("short_horizon_s", "horizon"))
    # plants that diverge: exit status 1 and a line naming the likely cause
    diverging = [(PLANAR, "controller.kp=1e12", ("kp", "k_p", "gains")),
                 (PLANAR, "controller.kd=1e9", ("kd", "k_d", "gains")),
                 (BAXTER, "object.mass=1e300", ("mass",)), (BAXTER, "robot.gravity=[0.0, 0.0, 1e300]", ("gravity",)),
                 (BAXTER, "controller.kp=1e12", ("kp", "k_p", "gains")),
                 (PLANAR, "plant.pinocchio.baumgarte_kp=1e15", ("baumgarte_kp",)),
                 (PLANAR, "controller.kp=1e6", ("kp", "k_p", "gains"))]
    for file, text, expect in diverging:
        yield cli("extreme value", ["simulate", file, *SIM, "--set", text], False, expect)
    yield cli("flag", ["simulate", PLANAR, *SIM, "--bogus"], False, ("--bogus",))
    yield cli("flag", ["simulate"], False, ("scenario",))
    yield cli("flag", [], False, ("command",))
    yield cli("flag", ["simulat", PLANAR], False, ("simulat",))
    yield cli("flag", ["example", "--variant", "bogus"], False, ("variant",))
    yield cli("flag", ["reproduce", "--variant", "bogus", "--fast", "--out", "{tmp}/out"], False, ("variant",))
    for flag, values in (("--repeats", ("-1", "0", "abc", "1.5")), ("--states", ("-1", "0", "abc"))):
        for value in values:
            args = list(BENCH)
            args[args.index(flag) + 1] = value
            yield cli("flag", args, False, (flag.strip("-"),))
    yield cli("resource bomb", [*BENCH[:-2], "--repeats", "1000000000"], False, ("repeats",))
    yield cli("resource bomb", [*BENCH[:-4], "--states", "100000000", "--repeats", "1"], False, ("states",))
    for robots, ok in (("", False), ("planar_chain_0", False), ("planar_chain_-1", False), ("bogus", False),
                       ("planar,", False), ("planar,planar", None), ("spatial_chain_100000", False)):
        args = list(BENCH)
        args[args.index("--robots") + 1] = robots
        category = "resource bomb" if "100000" in robots else "flag"
        yield cli(category, args, ok, ("robots", "robot", robots or "robots"))
    yield cli("flag", [*BENCH, "--binary", "/nonexistent/bimanual_bench"], False, ("binary",))
    yield cli("flag", [*BENCH, "--binary", "{tmp}/not_a_program"], False, ("binary",),
              files=(("not_a_program", b"#!/bin/sh\nexit 3\n"),))
    yield cli("flag", [*BENCH, "--binary", "{tmp}/empty"], False, ("binary",), files=(("empty", b""),))
    for flag, values in (("--workers", ("0", "-1", "abc", "1e9")), ("--limit", ("0", "x")),
                         ("--timeout", ("nan", "0", "-5", "1e9", "abc")), ("--scaling", ("0",))):
        for value in values:
            yield cli("flag", ["sweep", RATE, *SWEEP, flag, value], False, (flag.strip("-"),))
    for value in ("bogus://host:1", "tcp://127.0.0.1:9", "tcp://", "not an address"):
        yield cli("flag", ["sweep", RATE, *SWEEP, "--scheduler", value], False, ("scheduler",))


def _files() -> Iterator[Case]:
    """simulate FILE with FILE bad: the message must name the file (or the key in it)."""
    planar, baxter = open_bytes(PLANAR), open_bytes(BAXTER)
    bad = [("missing", "missing.toml", ()), ("a folder", "folder.toml", (("folder.toml/keep", b""),)),
           ("empty", "case.toml", b""), ("binary", "case.toml", bytes(range(256)) * 4),
           ("a non-UTF-8 byte", "case.toml", planar.replace(b"# The planar", b"# The \xff planar", 1)),
           ("arrays nested 100000 deep", "case.toml", b"x = " + b"[" * 100000 + b"]" * 100000 + b"\n"),
           ("a table repeated", "case.toml", planar + b"\n[controller]\nkp = 1.0\n")]
    for label, name, content in bad:
        files = content if isinstance(content, tuple) else ((name, content),)
        yield cli("file", ["simulate", "{tmp}/" + name, *SIM], False, (name,), files, label)
    locked = b'locked_joints = ["head_pan", '
    edits = [("locked_joints repeated", baxter.replace(locked, locked + b'"head_pan", '), ("locked_joints",)),
             ("locked_joints with universe", baxter.replace(locked, locked + b'"universe", '), ("locked_joints",)),
             ("a relative urdf that is missing", baxter.replace(
                 b'"example-robot-data:baxter_description/urdf/baxter.urdf"', b'"robot.urdf"'), ("urdf",)),
             ("a waypoint at 1e300 m",
              baxter.replace(b"position = [0.0, 0.0, 0.10]", b"position = [0.0, 0.0, 1e300]"),
              ("position", "waypoints")),
             ("a waypoint at nan", baxter.replace(b"position = [0.0, 0.0, 0.10]", b"position = [0.0, 0.0, nan]"),
              ("position", "waypoints"))]
    for label, content, expect in edits:
        assert content not in (planar, baxter), label
        yield cli("file", ["simulate", "{tmp}/case.toml", *SIM], False, expect, (("case.toml", content),), label)
    from runner import REPO

    # in the scratch folder the base scenario is named by its absolute path
    rate = open_bytes(RATE).replace(b"../scenarios/planar_paper.toml",
                                    str(REPO / "scenarios" / "planar_paper.toml").encode())
    sweeps = [("missing", "missing.toml", (), ("missing.toml",)),
              ("empty", "sweep.toml", b"", ("metrics",)),
              ("binary", "sweep.toml", bytes(range(256)) * 4, ("sweep.toml",)),
              ("an unknown key", "sweep.toml", b"bogus = 1\n" + rate, ("bogus",)),
              ("a missing base scenario", "sweep.toml",
               rate.replace(str(REPO / "scenarios" / "planar_paper.toml").encode(), b"nothere.toml"),
               ("nothere.toml",)),
              ("a misspelt scenario key", "sweep.toml",
               rate.replace(b'key = "controller.rate_hz"', b'key = "controller.rate_hzz"'),
               ("rate_hzz",)),
              ("an axis with two distributions", "sweep.toml",
               rate.replace(b"values = [", b"uniform = [1.0, 2.0]\nvalues = ["), ("exactly one",)),
              ("a negative rate", "sweep.toml", rate.replace(b"values = [100.0", b"values = [-100.0"),
               ("rate_hz",)),
              ("10^7 runs", "sweep.toml", rate.replace(b'set = ["controller.type=model_free"]',
                                                       b'set = ["controller.type=model_free"]\nruns = 1000000'),
               ("runs",))]
    for label, name, content, expect in sweeps:
        assert content != rate, label
        files = ((name, content),) if content != () else ()
        yield cli("file", ["sweep", "{tmp}/" + name, *SWEEP], False, expect, files, label)
    # without --out: the default results/<name> must stay under results/
    outside = planar.replace(b'name = "planar_paper"', b'name = "a/../../b"')
    yield cli("output path", ["simulate", "{tmp}/case.toml", "--short", "--no-video"], False, ("name",),
              (("case.toml", outside),), "name with a slash, default --out")


def _outputs() -> Iterator[Case]:
    file = (("a_file", b"x"),)
    outs = [("{tmp}/a_file", file), ("{tmp}/a_file/sub", file), ("/proc/bimanual-out", ()),
            ("{tmp}/" + "n" * 300, ()), ("/dev/null", ())]
    for out, files in outs:
        yield cli("output path", ["simulate", PLANAR, "--short", "--no-video", "--out", out], False, ("out",),
                  files=files)
        yield cli("output path", ["reproduce", "--fast", "--out", out], False, ("out",), files=files)
        # /dev/null is a place a JSON file may be thrown away: either
        yield cli("output path", [*BENCH, "--json", out + "/bench.json" if "a_file" in out else out],
                  None if out == "/dev/null" else False, ("json",), files=files)
    yield cli("output path", ["simulate", PLANAR, "--short", "--no-video", "--out", ""], None, ("out",))
    for out, files in outs[:3]:
        yield cli("output path", ["sweep", RATE, *SWEEP[:-2], "--out", out], False, ("out",),
                  files=files)


def open_bytes(path: str) -> bytes:
    from runner import REPO

    return (REPO / path.replace("{repo}/", "")).read_bytes()


def cases(rng: np.random.Generator) -> list:
    del rng
    return [*_controls(), *_flags(), *_standing(), *_files(), *_outputs()]
