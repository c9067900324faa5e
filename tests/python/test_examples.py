"""The command line's example runs headless and prints the torques of the paper's planar system
at q0 for both costs, the same numbers as the Python API."""

import re
import subprocess
import sys

import numpy as np
import pytest

import bimanual

NUMBER = r"[-+]?\d+(?:\.\d*)?(?:e[-+]?\d+)?"


def run_cli(*args):
    proc = subprocess.run([sys.executable, "-m", "bimanual.cli", *args], capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    return proc.stdout


def printed_vectors(stdout, label):
    """Every `label [...] = [numbers]` line, as arrays, in order."""
    pattern = rf"^\s*{label}\s+\[[^\]]*\]\s*=\s*\[([^\]]*)\]"
    return [np.array([float(x) for x in re.findall(NUMBER, m)])
            for m in re.findall(pattern, stdout, flags=re.MULTILINE)]


@pytest.mark.parametrize("variant", ["paper", "authors"])
def test_cli_example_prints_tau(variant):
    stdout = run_cli("example", "--variant", variant)
    assert "tau" in stdout
    taus = printed_vectors(stdout, "tau")
    lambdas_a = printed_vectors(stdout, "lambda_a")
    assert len(taus) == 2 and len(lambdas_a) == 2, stdout
    system = bimanual.paper_planar_system(variant)
    q0 = system.reference_configuration
    for cost, tau, lambda_a in zip((bimanual.CostKind.TORQUE, bimanual.CostKind.CONTACT_FORCE),
                                   taus, lambdas_a):
        ctrl = bimanual.Controller(system, cost=cost)
        ctrl.step(q0, np.zeros(6), np.array([0.0, 0.9, 0.0]), np.zeros(3), np.zeros(3))
        np.testing.assert_allclose(tau, ctrl.tau, atol=1e-4, err_msg=f"printed tau ({cost.name})")
        np.testing.assert_allclose(lambda_a, ctrl.lambda_a, atol=1e-4,
                                   err_msg=f"printed lambda_a ({cost.name})")


def test_cli_rejects_an_unknown_variant():
    proc = subprocess.run([sys.executable, "-m", "bimanual.cli", "example", "--variant", "x"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode != 0
    assert "invalid choice" in proc.stderr and "paper" in proc.stderr


README = __import__("pathlib").Path(__file__).resolve().parents[2] / "README.md"


@pytest.mark.skipif(not README.is_file(), reason="README.md is not next to the tests")
def test_readme_python_block_runs_and_tracks_its_claims():
    """The README's 'Python, in a dozen lines' runs as printed; its tau is the API's tau and the
    model-free step returns finite torques."""
    text = README.read_text()
    block = re.search(r"## Python, in a dozen lines\n\n```python\n(.*?)```", text, re.S).group(1)
    scope = {}
    exec(compile(block, str(README), "exec"), scope)
    system, q = scope["system"], scope["q"]
    ref = bimanual.Controller(system, cost=bimanual.CostKind.CONTACT_FORCE, kp=200.0, kd=40.0)
    expected = ref.step(q, np.zeros(system.nv), np.array([0.0, 0.9, 0.0]), np.zeros(3), np.zeros(3))
    np.testing.assert_allclose(scope["ctrl"].tau, expected, rtol=0, atol=0)
    assert np.all(np.isfinite(scope["tau"])) and scope["tau"].shape == (system.nu,)
    assert set(scope["terms"]) >= {"M", "h", "J_g", "M_hat", "h_hat", "P_qr", "G_o"}


def test_cli_reports_a_bad_setting_without_a_traceback(tmp_path):
    """A bad scenario value ends the command with exit code 2 and one line naming file and key."""
    scenario = README.parent / "scenarios" / "baxter_box.toml"
    if not scenario.is_file():
        pytest.skip("scenarios/ is not next to the tests")
    bad = tmp_path / "bad.toml"
    bad.write_text(scenario.read_text().replace("mass = 2.0 ", "mass = -2.0 ", 1))
    proc = subprocess.run([sys.executable, "-m", "bimanual.cli", "simulate", str(bad), "--short",
                           "--out", str(tmp_path / "out")], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert re.search(r"error: .*bad\.toml: \[object\] mass: expected a positive number, got -2\.0",
                     proc.stderr), proc.stderr
