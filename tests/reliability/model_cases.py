"""Cases of the models: SystemModel from URDF text, URDF files and Pinocchio archives (one number
changed), its setters and hand_poses, ObjectModel's fields and factories, the paper's planar
system with overridden parameters, baxter_box_system and from_pinocchio.

A model that is built without error is then used: a Controller on it makes one step at the
reference configuration (``fixtures.step_at_reference``), because a bad model accepted at
construction typically fails, crashes or answers NaN only there.
"""

from __future__ import annotations

import re
import tempfile
from pathlib import Path
from typing import Iterator

import numpy as np

import bimanual
import fixtures as fx
from api_cases import enum_variants, object_variants, pose_variants, spd_variants
from bimanual import ObjectModel, SystemModel, TaskSpace
from bimanual.systems import BAXTER_HOLD_POSTURE, BAXTER_LOCKED_JOINTS
from cases import Case, array_variants, combine, scalar_variants, string_variants

LINK = "right_lower_elbow"  #: the link of arm a whose inertial block the URDF edits change


def baxter_urdf() -> str:
    return (bimanual.example_robot_data_dir() / "baxter_description" / "urdf" / "baxter.urdf").read_text()


def use_baxter(system: SystemModel) -> dict:
    """Give a Baxter-like system the box of ``baxter_box_system`` and the holding posture (by
    joint name), then make one step."""
    system.object = fx.system("baxter").object
    system.reference_configuration = np.array([BAXTER_HOLD_POSTURE[n] for n in system.joint_names])
    return fx.step_at_reference(system)


def _inertial_edit(xml: str, old: str, new: str) -> str:
    """The URDF with ``old`` replaced by ``new`` inside LINK's <inertial> block only."""
    start = xml.index(f'<link name="{LINK}">')
    end = xml.index("</link>", start)
    block = xml[start:end]
    assert old in block, old
    return xml[:start] + block.replace(old, new, 1) + xml[end:]


def _entity_bomb() -> str:
    """XML whose entities expand to 10^9 characters ("billion laughs")."""
    entities = ['<!ENTITY e0 "aaaaaaaaaa">'] + [f'<!ENTITY e{i} "{f"&e{i - 1};" * 10}">' for i in range(1, 9)]
    return '<?xml version="1.0"?><!DOCTYPE robot [' + "".join(entities) + ']><robot name="&e8;"/>'


def _urdf() -> Iterator[Case]:
    xml = baxter_urdf()
    target = "SystemModel.from_urdf_*"
    frames = ("right_gripper", "left_gripper")

    def from_string(xml, frame_a=frames[0], frame_b=frames[1], task_space=TaskSpace.SPATIAL,
                    object=None, locked_joints=BAXTER_LOCKED_JOINTS):
        s = SystemModel.from_urdf_string(xml, frame_a, frame_b, task_space,
                                         ObjectModel() if object is None else object,
                                         list(locked_joints) if isinstance(locked_joints, tuple) else locked_joints)
        return use_baxter(s) if object is None else fx.step_at_reference(s)

    yield Case("control", target, "from_urdf_string(baxter.urdf)", True, run=lambda: from_string(xml))
    mass, inertia = '<mass value="2.07206"/>', 'ixx="0.00711582686"'
    physical = [(f"mass {v}", mass, f'<mass value="{v}"/>', ok)
                for v, ok in (("nan", False), ("heavy", False), ("", False), ("-1", False),
                              ("inf", False), ("1e300", False), ("0", None), ("1e-300", None))]
    physical += [(f"ixx {v}", inertia, f'ixx="{v}"', ok)
                 for v, ok in (("-1", False), ("nan", False), ("0", False), ("1e300", False))]
    physical += [("inertia breaking the triangle inequality (izz > ixx + iyy)", 'izz="0.00926852064"',
                  'izz="0.5"', False),
                 ("inertia not positive definite (ixy = 1)", 'ixy="0.00036036173"', 'ixy="1"', False),
                 ("inertial origin nan", 'xyz="0.02611 0.00159 -0.01117"', 'xyz="nan 0 0"', False)]
    for label, old, new, ok in physical:
        edited = _inertial_edit(xml, old, new)
        yield Case("impossible model", target, f"from_urdf_string({LINK} {label})", ok,
                   ("mass", "inertia", LINK, "urdf") if ok is not True else (),
                   run=lambda edited=edited: from_string(edited))
    massless = re.sub(r'(<link name="right_[^"]*">.*?<mass value=")[^"]*(")', r"\g<1>0\2", xml, flags=re.S)
    massless = re.sub(r'(<link name="right_[^"]*">.*?<inertia )[^/]*/>',
                      r'\1ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>', massless, flags=re.S)
    # the held object's mass enters M_hat through J_a, J_b: an arm without mass may be fine
    yield Case("impossible model", target, "from_urdf_string(arm a massless)", None,
               ("mass", "M", "singular"), run=lambda: from_string(massless))
    joint = xml.index('<joint name="right_e1"')
    axis = xml.index("<axis", joint)
    axis_end = xml.index("/>", axis) + 2
    for label, text, ok in (("axis 0 0 0", '<axis xyz="0 0 0"/>', False),
                            ("axis nan 0 0", '<axis xyz="nan 0 0"/>', False),
                            ("axis 0 0 2 (not unit)", '<axis xyz="0 0 2"/>', None)):
        edited = xml[:axis] + text + xml[axis_end:]
        yield Case("impossible model", target, f"from_urdf_string(right_e1 {label})", ok,
                   ("axis", "right_e1", "urdf"), run=lambda edited=edited: from_string(edited))
    syntax = [("empty", ""), ("not XML", "not xml at all"), ("truncated at half", xml[: len(xml) // 2]),
              ("no robot element", "<?xml version='1.0'?><nothing/>"),
              ("a </link> missing", xml.replace("</link>", "", 1)),
              ("a duplicate link", xml.replace("</robot>", f'<link name="{LINK}"/></robot>')),
              ("a joint whose child is the root", xml.replace("</robot>", '<joint name="cycle" '
               'type="fixed"><parent link="right_gripper"/><child link="base"/></joint></robot>')),
              ("entity expansion bomb", _entity_bomb())]
    for label, text in syntax:
        category = "resource bomb" if "bomb" in label else "file"
        yield Case(category, target, f"from_urdf_string({label})", False, ("urdf",),
                   run=lambda text=text: from_string(text))

    def from_file(content, name="robot.urdf", folder=False):
        with tempfile.TemporaryDirectory() as d:
            path = Path(d) / name.replace("\0", "")
            if folder:
                path.mkdir()
            elif content is not None:
                path.write_bytes(content)
            given = str(path) if "\0" not in name else str(Path(d) / name)  # a path with NUL
            s = SystemModel.from_urdf_file(given, *frames, TaskSpace.SPATIAL, ObjectModel(),
                                           list(BAXTER_LOCKED_JOINTS))
            return use_baxter(s)

    raw = xml.encode()
    files = [("control", "a copy of baxter.urdf", raw, {}, True),
             ("file", "missing", None, {}, False), ("file", "a folder", None, {"folder": True}, False),
             ("file", "empty", b"", {}, False), ("file", "binary", bytes(range(256)) * 8, {}, False),
             ("file", "a non-UTF-8 byte in a comment", raw.replace(b"<robot", b"<!-- \xff --><robot", 1),
              {}, None),
             ("file", "NUL in the path", raw, {"name": "ro\0bot.urdf"}, False)]
    for category, label, content, kw, ok in files:
        yield Case(category, target, f"from_urdf_file({label})", ok, ("urdf", "path") if ok is not True else (),
                   run=lambda content=content, kw=kw: from_file(content, **kw))
    for arg in ("frame_a", "frame_b"):
        yield from combine(target, "from_urdf_string(baxter.urdf)", from_string, {"xml": xml}, arg,
                           string_variants(frames[arg == "frame_b"]))
    yield Case("name", target, "from_urdf_string(frame_b=frame_a)", False, ("frame_b", "frame_a"),
               run=lambda: from_string(xml, frame_b=frames[0]))
    # a valid frame at the elbow: the grasp no longer closes there, so a singular task is a fair answer
    yield Case("name", target, "from_urdf_string(frame_a=a joint's frame right_e1)", None, ("frame_a", "singular"),
               run=lambda: from_string(xml, frame_a="right_e1"))
    locked = list(BAXTER_LOCKED_JOINTS)
    for category, label, value, ok in (
            ("name", "a duplicate", locked + [locked[0]], False),
            ("name", "universe", locked + ["universe"], False),
            ("name", "unknown", locked + ["no_such_joint"], False), ("name", "empty name", locked + [""], False),
            ("control", "one more arm joint (right_w2)", locked + ["right_w2"], True),
            ("out of range", "all of arm a (nv < 2k)",
             locked + [n for n in BAXTER_HOLD_POSTURE if n.startswith("right")], False),
            ("wrong type", "a str", "head_pan", False), ("wrong type", "None", None, False),
            ("wrong type", "list of int", [1, 2], False)):
        yield Case(category, target, f"from_urdf_string(locked_joints={label})", ok,
                   ("locked_joints", "robot") if ok is not True else (),
                   run=lambda value=value: from_string(xml, locked_joints=value))
    yield from combine(target, "from_urdf_string(baxter.urdf)", from_string, {"xml": xml}, "task_space",
                       enum_variants(TaskSpace.SPATIAL, bimanual.CostKind.TORQUE))

    def with_q_locked(q_locked):
        s = SystemModel.from_urdf_string(xml, *frames, TaskSpace.SPATIAL, ObjectModel(), locked, q_locked)
        return use_baxter(s)

    import pinocchio as pin

    neutral = pin.neutral(pin.buildModelFromXML(xml))
    yield from combine(target, "from_urdf_string(baxter.urdf)", with_q_locked, {}, "q_locked",
                       array_variants(neutral, huge=False, optional=True))


def load_archive(s: SystemModel, text: str):
    """A system from the archive ``text`` with the frames, object, gravity and reference
    configuration of ``s``, then one step at the reference."""
    system = SystemModel.from_serialized_robot(text, s.frame_a, s.frame_b, s.task_space, s.object)
    system.gravity = np.asarray(s.gravity)
    if system.nq == s.nq:
        system.reference_configuration = np.asarray(s.reference_configuration)
    return fx.step_at_reference(system)


def _archives(rng: np.random.Generator) -> Iterator[Case]:
    """The paper system's Pinocchio text archive with one number changed (structure integers and
    numbers chosen by the seed), truncated, or replaced."""
    target = "SystemModel.from_serialized_robot"
    s = fx.system("paper")
    archive = s.serialized_robot()
    tokens = archive.split(" ")

    def load(text):
        return load_archive(s, text)

    yield Case("control", target, "from_serialized_robot(paper archive)", True, run=lambda: load(archive))
    ints = [i for i, t in enumerate(tokens) if re.fullmatch(r"-?\d+", t)]
    floats = [i for i, t in enumerate(tokens) if re.fullmatch(r"-?\d\.\d+e[+-]\d+", t)]
    structure = ints[:60]
    later = sorted(rng.choice(ints[60:], size=min(40, len(ints) - 60), replace=False).tolist())
    picks = [(i, e) for i in structure for e in ("+1", "1000000000")] + [(i, "+1") for i in later]
    picks += [(int(i), e) for i in sorted(rng.choice(floats, size=30, replace=False).tolist())
              for e in ("nan", "negated", "1e300")]
    for i, edit in picks:
        old = tokens[i]
        new = {"+1": lambda t: str(int(t) + 1), "negated": lambda t: t[1:] if t.startswith("-") else "-" + t
               }.get(edit, lambda t: edit)(old)
        text = " ".join(tokens[:i] + [new] + tokens[i + 1:])
        # A changed number may leave a consistent model that is singular at the reference
        # configuration: rejected by the step's rank test, which says so.
        yield Case("corrupted archive", target, f"from_serialized_robot(token {i}: {old} -> {new})", None,
                   ("robot", "archive", "singular"), run=lambda text=text: load(text))
    for cut in sorted(rng.integers(1, len(archive), size=10).tolist()):
        yield Case("corrupted archive", target, f"from_serialized_robot(truncated at character {cut})",
                   None, ("robot", "archive"), run=lambda cut=cut: load(archive[:cut]))
    for label, text in (("empty", ""), ("not an archive", "hello"), ("archive version 99",
                        archive.replace("serialization::archive 20", "serialization::archive 99", 1)),
                        ("URDF text instead", baxter_urdf()[:2000])):
        yield Case("corrupted archive", target, f"from_serialized_robot({label})", False, ("robot", "archive"),
                   run=lambda text=text: load(text))


def _setters() -> Iterator[Case]:
    target = "SystemModel setters"
    s = fx.system("paper")

    def set_and_step(name, value):
        system = fx.fresh("paper")
        setattr(system, name, value)
        return fx.step_at_reference(system)

    valid = {"damping": (np.full(s.nv, 0.5), dict(negated=False, zeros=True), ("damping",)),
             "actuation": (np.asarray(s.actuation), dict(zeros=False, free_shape=True), ("actuation", "S")),
             "gravity": (np.asarray(s.gravity), dict(zeros=True), ("gravity",)),
             "reference_configuration": (np.asarray(s.reference_configuration), {},
                                         ("reference_configuration", "q"))}
    for name, (value, domain, expect) in valid.items():
        yield from combine(target, f"SystemModel.{name} = ... then step", lambda value, name=name:
                           set_and_step(name, value), {}, "value", array_variants(value, huge=False, **domain),
                           expect)
    objects = [(c, l, v, None if l == "ObjectModel()" else ok)  # the default object is an object
               for c, l, v, ok in object_variants(s.object, "object")]
    yield from combine(target, "SystemModel.object = ... then step", lambda value: set_and_step("object", value),
                       {}, "value", iter(objects), ("object",))

    def hand_poses(q):
        return s.hand_poses(q)

    yield from combine(target, "SystemModel(paper).hand_poses", hand_poses, {}, "q",
                       array_variants(np.asarray(s.reference_configuration), huge=False))


def _objects() -> Iterator[Case]:
    target = "ObjectModel"
    box = fx.system("baxter").object

    def set_field(name, value):
        system = fx.fresh("baxter")
        o = system.object
        setattr(o, name, value)
        system.object = o
        return fx.step_at_reference(system)

    fields = {"mass": scalar_variants(box.mass, positive=True, huge=False),
              "inertia": spd_variants(np.asarray(box.inertia)),
              "grasp_a": pose_variants(np.asarray(box.grasp_a)),
              "grasp_b": pose_variants(np.asarray(box.grasp_b))}
    for name, variants in fields.items():
        yield from combine(target, f"ObjectModel(box).{name} = ... then step", lambda value, name=name:
                           set_field(name, value), {}, "value", variants, (name,))
    for label, diagonal in (("triangle violated (1, 1, 3)", [1.0, 1.0, 3.0]),
                            ("triangle at equality (1, 1, 2)", [1.0, 1.0, 2.0])):
        yield Case("impossible model", target, f"ObjectModel(box).inertia = {label} then step",
                   None if "equality" in label else False, ("inertia", "triangle"),
                   run=lambda d=diagonal: set_field("inertia", 0.01 * np.diag(d)))

    T_a, T_b = (np.asarray(T) for T in fx.system("baxter").hand_poses(fx.state("baxter")[0]))
    T_o = np.eye(4)
    T_o[:3, 3] = 0.5 * (T_a[:3, 3] + T_b[:3, 3])
    valid = {"mass": 2.0, "inertia": np.asarray(box.inertia), "object_pose": T_o, "hand_a_pose": T_a,
             "hand_b_pose": T_b}

    def from_poses(**kw):
        o = ObjectModel.from_poses(**kw)
        return {"mass": o.mass, "inertia": o.inertia, "grasp_a": o.grasp_a, "grasp_b": o.grasp_b}

    yield from combine(target, "ObjectModel.from_poses", from_poses, valid, "mass",
                       scalar_variants(2.0, positive=True, huge=False))
    yield from combine(target, "ObjectModel.from_poses", from_poses, valid, "inertia",
                       spd_variants(valid["inertia"]))
    yield from combine(target, "ObjectModel.from_poses", from_poses, valid, "object_pose", pose_variants(T_o))

    def planar(**kw):
        o = ObjectModel.planar(**kw)
        return {"mass": o.mass, "inertia": o.inertia, "grasp_a": o.grasp_a, "grasp_b": o.grasp_b}

    valid = {"mass": 2.0, "izz": 0.0142, "grasp_a": np.array([0.15, 0.0, 0.0]),
             "grasp_b": np.array([-0.15, 0.0, np.pi])}
    yield from combine(target, "ObjectModel.planar", planar, valid, "izz",
                       scalar_variants(0.0142, positive=True, huge=False), ("izz", "inertia"))
    yield from combine(target, "ObjectModel.planar", planar, valid, "grasp_a",
                       array_variants(valid["grasp_a"], huge=False))


def _paper_system() -> Iterator[Case]:
    target = "paper_planar_system"

    def build(variant="paper", **overrides):
        return fx.step_at_reference(bimanual.paper_planar_system(variant, **overrides))

    yield from combine(target, "paper_planar_system", build, {}, "variant", string_variants("paper"))
    params = bimanual.PlanarPaperParameters.paper()
    domains = {"link_mass": dict(negated=False, zeros=None), "link_length": dict(negated=False, zeros=False),
               "link_inertia_mass": dict(negated=False, zeros=None), "q0": {}, "object_z0": {}}
    for name, domain in domains.items():
        yield from combine(target, "paper_planar_system", build, {}, name,
                           array_variants(np.asarray(getattr(params, name)), huge=False, **domain))
    scalars = {"link_width": dict(positive=True), "base_x_a": {}, "base_x_b": {},
               "object_mass": dict(positive=True), "object_izz": dict(positive=True), "gravity": {},
               "damping": dict(nonnegative=True)}
    for name, domain in scalars.items():
        yield from combine(target, "paper_planar_system", build, {}, name,
                           scalar_variants(getattr(params, name) or 1.0, huge=False, **domain))
    yield Case("impossible model", target, "paper_planar_system(base_x_a=base_x_b: bases coincide)", None,
               ("base_x_a", "base_x_b", "singular"), run=lambda: build(base_x_a=-0.25))
    yield Case("name", target, "paper_planar_system(bogus=1.0)", False, ("bogus",),
               run=lambda: build(bogus=1.0))
    yield Case("name", target, "paper_planar_system(_private=1.0)", False, ("_private",),
               run=lambda: build(_private=1.0))


def _baxter_and_pinocchio() -> Iterator[Case]:
    target = "baxter_box_system / from_pinocchio"
    q = fx.state("baxter")[0]

    def baxter(q=None, mass=2.0, size=(0.3, 0.2, 0.2)):
        return fx.step_at_reference(bimanual.baxter_box_system(q, mass, size))

    yield from combine(target, "baxter_box_system", baxter, {}, "q", array_variants(q, huge=False, optional=True))
    yield from combine(target, "baxter_box_system", baxter, {}, "mass",
                       scalar_variants(2.0, positive=True, huge=False))
    yield from combine(target, "baxter_box_system", baxter, {}, "size",
                       array_variants(np.array([0.3, 0.2, 0.2]), huge=False, negated=False, zeros=False))
    paper = fx.system("paper")

    def from_pinocchio(model):
        system = bimanual.from_pinocchio(model, paper.frame_a, paper.frame_b, paper.task_space, paper.object)
        system.reference_configuration = np.asarray(paper.reference_configuration)
        return fx.step_at_reference(system)

    def edited(what: str):
        import pinocchio as pin

        model = bimanual.to_pinocchio(paper)
        inertia = model.inertias[2]
        if what == "mass -1":
            inertia.mass = -1.0
        elif what == "mass nan":
            inertia.mass = float("nan")
        elif what == "lever nan":
            inertia.lever = np.array([np.nan, 0.0, 0.0])
        elif what == "rotational inertia -1":
            inertia.inertia = -np.eye(3)
        model.inertias[2] = pin.Inertia(inertia.mass, inertia.lever, inertia.inertia)
        return model

    yield from combine(target, "from_pinocchio", from_pinocchio, {}, "model",
                       object_variants(bimanual.to_pinocchio(paper), "model"))
    for what in ("mass -1", "mass nan", "lever nan", "rotational inertia -1"):
        yield Case("impossible model", target, f"from_pinocchio(a_joint2 body {what})", False,
                   ("mass", "inertia", "lever", "model", "robot"),
                   run=lambda what=what: from_pinocchio(edited(what)))


def cases(rng: np.random.Generator) -> list:
    return [*_urdf(), *_archives(rng), *_setters(), *_objects(), *_paper_system(),
            *_baxter_and_pinocchio()]
