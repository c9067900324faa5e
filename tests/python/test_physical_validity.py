"""Impossible models are rejected at construction (issue 9, item 1): link masses finite and >= 0
(read from the URDF text, since its parser reads a mass "nan" or "heavy" as 0 kg), link inertias
symmetric positive semidefinite, the object's mass finite > 0 and its inertia positive definite
and satisfying the triangle inequality, locked joints that exist, once, and are not the universe,
M positive definite at the neutral configuration; and a corrupted Pinocchio archive is a clear
ModelFileError, never a crash."""

import json
import subprocess
import sys
import textwrap

import numpy as np
import pinocchio as pin
import pytest

import bimanual

PLANAR = bimanual.TaskSpace.PLANAR


def link(name, mass="1", ixx="0.1", iyy="0.1", izz="0.1", ixy="0"):
    return (f'<link name="{name}"><inertial><origin xyz="0.1 0 0"/><mass value="{mass}"/>'
            f'<inertia ixx="{ixx}" ixy="{ixy}" ixz="0" iyy="{iyy}" iyz="0" izz="{izz}"/>'
            f"</inertial></link>")


def joint(name, parent, child):
    return (f'<joint name="{name}" type="revolute"><parent link="{parent}"/>'
            f'<child link="{child}"/><origin xyz="0.2 0 0"/><axis xyz="0 0 1"/>'
            f'<limit lower="-3" upper="3" effort="10" velocity="10"/></joint>')


def chain_urdf(**l2):
    """A planar three-link chain; `l2` overrides the second link's inertial attributes."""
    return ('<robot name="chain"><link name="base"/>' + link("l1") + link("l2", **l2)
            + link("l3") + joint("j1", "base", "l1") + joint("j2", "l1", "l2")
            + joint("j3", "l2", "l3") + "</robot>")


def object_model():
    return bimanual.ObjectModel.planar(1.0, 0.1, [0.1, 0, 0], [-0.1, 0, np.pi])


def from_urdf(xml, **kwargs):
    return bimanual.SystemModel.from_urdf_string(xml, "l2", "l3", PLANAR, object_model(), **kwargs)


def test_a_valid_chain_loads():
    assert from_urdf(chain_urdf()).nv == 3


@pytest.mark.parametrize("mass, received", [("nan", "'nan'"), ("heavy", "'heavy'"),
                                            ("inf", "'inf'"), ("1e400", "'1e400'")])
def test_unreadable_link_masses_name_the_link(mass, received):
    with pytest.raises(bimanual.ModelFileError,
                       match=rf"^urdf: link 'l2': expected a finite number for <inertial> "
                             rf"<mass value>, got {received}$"):
        from_urdf(chain_urdf(mass=mass))


def test_negative_mass_and_inertia_name_the_link(tmp_path):
    with pytest.raises(bimanual.ModelFileError,
                       match=r"^urdf: link 'l2': expected a mass finite and >= 0 \[kg\], got -1$"):
        from_urdf(chain_urdf(mass="-1"))
    with pytest.raises(bimanual.ModelFileError,
                       match=r"^robot: link 'l2' \(joint 'j2'\): expected a positive semidefinite "
                             r"rotational inertia, got smallest principal moment -0\.1"):
        from_urdf(chain_urdf(ixx="-0.1"))
    path = tmp_path / "chain.urdf"
    path.write_text(chain_urdf(mass="nan"))
    with pytest.raises(bimanual.ModelFileError, match=r"^urdf '.*chain\.urdf': link 'l2': "):
        bimanual.SystemModel.from_urdf_file(str(path), "l2", "l3", PLANAR, object_model())


def test_link_inertias_are_a_rigid_body_to_a_tolerance():
    """A moving body's principal moments must be >= 0 and satisfy I3 <= I1 + I2 to 1 % of its
    own moments or 0.25 % of the robot's largest (here 0.1): the rounding of printed inertias
    and the errors of milligram links pass, wrong inertias do not."""
    from_urdf(chain_urdf(ixx="0.1", iyy="0.1", izz="0.201"))  # I3 - I1 - I2 = 0.001 < 0.00201
    with pytest.raises(bimanual.ModelFileError, match=r"^robot: link 'l2' \(joint 'j2'\): expected "
                       r"principal moments satisfying the triangle inequality I3 <= I1 \+ I2"):
        from_urdf(chain_urdf(ixx="0.1", iyy="0.1", izz="0.5"))
    from_urdf(chain_urdf(mass="1e-6", ixx="1e-7", iyy="1e-7", izz="1e-7", ixy="2e-7"))  # 1 mg
    with pytest.raises(bimanual.ModelFileError, match=r"positive semidefinite"):
        from_urdf(chain_urdf(ixx="0.01", iyy="0.01", izz="0.01", ixy="0.05"))


def test_inertial_origin_is_three_decimal_numbers():
    """urdfdom drops a link's whole <inertial> (its mass too) for anything else."""
    good = chain_urdf()
    for bad in ("0.1 0", "", "0x1p-4 0 0", "0.1 0 0 0", "nan 0 0"):
        xml = good.replace('<origin xyz="0.1 0 0"/><mass value="1"/>',
                           f'<origin xyz="{bad}"/><mass value="1"/>', 2)
        with pytest.raises(bimanual.ModelFileError, match=r"expected three finite numbers for "
                           r"<inertial> <origin xyz>"):
            from_urdf(xml)


@pytest.mark.parametrize("path", [
    "tiago_description/robots/tiago_dual.urdf",   # an antenna of 1 mg with an indefinite inertia
    "pr2_description/urdf/pr2.urdf",              # a sensor mount breaking I3 <= I1 + I2
    "anymal_b_simple_description/robots/anymal.urdf",
    "talos_data/robots/talos_reduced.urdf", "baxter_description/urdf/baxter.urdf",
])
def test_real_robot_urdfs_load(path):
    urdf = bimanual.example_robot_data_dir() / path
    if not urdf.is_file():
        pytest.skip(f"{path} is not in this example-robot-data")
    model = pin.buildModelFromUrdf(str(urdf))
    frames = [f.name for f in model.frames if f.type == pin.FrameType.BODY]
    s = bimanual.SystemModel.from_urdf_file(str(urdf), frames[-2], frames[-1],
                                            bimanual.TaskSpace.SPATIAL, bimanual.ObjectModel())
    assert s.nv == model.nv


def test_massless_links_are_allowed_while_M_is_positive_definite():
    # l2 massless: the joints j2 still move l3.
    assert from_urdf(chain_urdf(mass="0", ixx="0", iyy="0", izz="0")).nv == 3


def test_a_joint_that_moves_no_mass_is_rejected():
    xml = chain_urdf().replace(link("l3"), link("l3", mass="0", ixx="0", iyy="0", izz="0"))
    with pytest.raises(bimanual.InvalidArgumentError,
                       match=r"^robot: expected a joint-space inertia M positive definite at the "
                             r"neutral configuration, got smallest diagonal entry M\[2, 2\] = 0 "
                             r"\(joint 'j3'\)"):
        from_urdf(xml)


def test_a_model_with_a_negative_inertia_is_rejected():
    model = pin.buildModelFromXML(chain_urdf())
    model.inertias[2] = pin.Inertia(-2.0, np.zeros(3), np.eye(3) * 0.1)
    with pytest.raises(bimanual.ModelFileError,
                       match=r"^robot: link 'l2' \(joint 'j2'\): expected a mass finite and >= 0 "
                             r"\[kg\], got -2$"):
        bimanual.from_pinocchio(model, "l2", "l3", PLANAR, object_model())


@pytest.mark.parametrize(
    "locked, pattern",
    [(["universe"], r"^locked_joints: expected names of the model's joints, got 'universe'"),
     (["j1", "j1"], r"^locked_joints: expected each joint once, got 'j1' twice$"),
     (["j9"], r"^locked_joints: unknown joint 'j9'; the model's joints are: j1 j2 j3$")])
def test_locked_joints(locked, pattern):
    xml = chain_urdf()
    with pytest.raises(bimanual.InvalidArgumentError, match=pattern):
        bimanual.SystemModel.from_urdf_string(xml, "l2", "l3", PLANAR, object_model(),
                                              locked_joints=locked)


@pytest.mark.parametrize(
    "mass, inertia, pattern",
    [(0.0, np.eye(3), r"^object\.mass: expected a finite positive"),
     (np.nan, np.eye(3), r"^object\.mass: "),
     (1.0, np.diag([1.0, 1.0, 3.0]),
      r"^object\.inertia: expected principal moments satisfying the triangle inequality "
      r"I3 <= I1 \+ I2 \(a rigid body\), got I1 = 1, I2 = 1, I3 = 3 \[kg m\^2\]$"),
     (1.0, np.diag([1.0, -1.0, 1.0]), r"^object\.inertia: "),
     (1.0, np.array([[1.0, 0.5, 0], [0, 1, 0], [0, 0, 1]]), r"^object\.inertia: ")])
def test_impossible_objects(mass, inertia, pattern):
    o = bimanual.ObjectModel()
    o.mass = mass
    o.inertia = inertia
    with pytest.raises(bimanual.InvalidArgumentError, match=pattern):
        o.validate()
    with pytest.raises(bimanual.InvalidArgumentError, match=pattern):
        bimanual.SystemModel.from_urdf_string(chain_urdf(), "l2", "l3", PLANAR, o)


# --- corrupted archives ---------------------------------------------------------------------------


def edits_of(archive):
    """A few one-number edits of a text archive (nq, nv, counts, indices), a truncation and
    garbage."""
    tokens = archive.split(" ")
    out = {}
    for i in (5, 6, 7, 12, 14, 20, 40, 60):
        for delta in (-1, 1, 1000):
            if tokens[i].lstrip("-").isdigit():
                t = list(tokens)
                t[i] = str(int(t[i]) + delta)
                out[f"token {i} {tokens[i]} -> {t[i]}"] = " ".join(t)
    for i in (27, 49, 159):  # a count that crashes the reader; a joint's extended velocity
        # size; a shifted field that crashed the first step after a clean read
        t = list(tokens)
        t[i] = "1000000000"
        out[f"token {i} -> 1e9"] = " ".join(t)
    out["truncated"] = archive[: len(archive) // 2]
    out["garbage"] = "22 serialization::archive 20 999999999999 1 2 3"
    return out


def run_case(archive):
    """In a fresh interpreter: build the system from the archive, then one step. Returns the
    exception's class name (or "ok") and message; a crash fails the test."""
    script = textwrap.dedent(
        """
        import json, sys
        import numpy as np
        import bimanual
        archive = sys.stdin.read()
        try:
            paper = bimanual.paper_planar_system("paper")
            s = bimanual.SystemModel.from_serialized_robot(archive, "a_hand", "b_hand",
                                                           bimanual.TaskSpace.PLANAR, paper.object)
            c = bimanual.Controller(s)
            tau = c.step(paper.reference_configuration, np.zeros(s.nv), [0.0, 0.9, 0.0],
                         np.zeros(3), np.zeros(3))
            print("RESULT" + json.dumps(["ok", str(np.all(np.isfinite(tau)))]))
        except bimanual.BimanualError as e:
            print("RESULT" + json.dumps([type(e).__name__, str(e)]))
        """
    )
    proc = subprocess.run([sys.executable, "-c", script], input=archive, capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 0, f"crashed (status {proc.returncode}): {proc.stderr[-2000:]}"
    line = next(li for li in proc.stdout.splitlines() if li.startswith("RESULT"))
    return json.loads(line[len("RESULT"):])


def test_corrupted_archives_never_crash():
    system = bimanual.paper_planar_system("paper")
    assert "a_hand" in system.frame_names
    archive = system.serialized_robot()
    assert run_case(archive)[0] == "ok"
    outcomes, messages = {}, {}
    for name, edited in edits_of(archive).items():
        kind, message = run_case(edited)
        outcomes[name], messages[name] = kind, message
        if kind != "ok":
            assert kind in ("ModelFileError", "InvalidArgumentError", "UnknownFrameError",
                            "SingularConfigurationError"), (name, kind, message)
        if kind == "ModelFileError":
            assert message.startswith("robot: "), (name, message)
    assert outcomes["token 5 6 -> 5"] == "ModelFileError", outcomes
    assert outcomes["token 27 -> 1e9"] == "ModelFileError", outcomes
    # the probe dies of a signal, or (on a loaded machine) runs out of its time limit first
    assert any(w in messages["token 27 -> 1e9"] for w in ("probe process", "did not finish")), \
        messages["token 27 -> 1e9"]
    assert outcomes["token 49 -> 1e9"] == "ModelFileError"
    assert "nvExtendeds" in messages["token 49 -> 1e9"]
    assert outcomes["token 159 -> 1e9"] == "ModelFileError", outcomes
    assert outcomes["truncated"] == "ModelFileError"
    assert outcomes["garbage"] == "ModelFileError"
    # an index edited out of range inside the model's range of numbers: Pinocchio's loader writes
    # outside a buffer while reading it, so only the probe process may read it; the refusal and
    # its message come from there (which check fires depends on what the stray write hit)
    assert outcomes["token 40 3 -> 1003"] == "ModelFileError", outcomes


def test_archive_probe_with_sigchld_ignored():
    """A caller that ignores SIGCHLD keeps no exit status of the probe process: its verdict on
    the pipe still decides (a good archive builds, a bad one is refused with the model check's
    message)."""
    script = textwrap.dedent(
        """
        import signal, sys
        import bimanual
        signal.signal(signal.SIGCHLD, signal.SIG_IGN)
        paper = bimanual.paper_planar_system("paper")
        archive = paper.serialized_robot()
        s = bimanual.SystemModel.from_serialized_robot(archive, "a_hand", "b_hand",
                                                       bimanual.TaskSpace.PLANAR, paper.object)
        assert s.nv == paper.nv
        tokens = archive.split(" ")
        tokens[40] = str(int(tokens[40]) + 1000)
        try:
            bimanual.SystemModel.from_serialized_robot(" ".join(tokens), "a_hand", "b_hand",
                                                       bimanual.TaskSpace.PLANAR, paper.object)
        except bimanual.ModelFileError as e:
            print("REFUSED", e)
        """
    )
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "REFUSED robot: " in proc.stdout, proc.stdout
