"""Property-based tests of every public entry point with inputs that hypothesis draws
(tests/reliability/generated_cases.py): for the array, number, integer, name, enum and object
arguments of the API, any key
of the scenario loader, any token of a Pinocchio archive and the command line's flags. Each
example runs in its own forked worker (tests/reliability/runner.py), so that a crash or a hang
is a failing example that hypothesis shrinks, not the end of the test session.

The property: no crash, no hang, no traceback, no NaN answer; a valid input answered; an
invalid one rejected by an error that names the argument. The examples are seeded
(``derandomize``); BIMANUAL_HYPOTHESIS_EXAMPLES scales their number (default 1: the CI share).
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings

RELIABILITY = Path(__file__).resolve().parents[1] / "reliability"
sys.path.insert(0, str(RELIABILITY))
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # forked workers: no BLAS thread pool

import generated_cases as gen  # noqa: E402
import runner  # noqa: E402

SCALE = float(os.environ.get("BIMANUAL_HYPOTHESIS_EXAMPLES", "1"))


def _settings(n: int):
    return settings(max_examples=max(1, int(n * SCALE)), derandomize=True, database=None,
                    deadline=None, suppress_health_check=list(HealthCheck))


@pytest.fixture(scope="module", autouse=True)
def warm():
    import fixtures
    import whole_body_cases

    fixtures.warm()  # the systems every worker inherits
    yield
    # Drop the sites' closures and the cached systems before the interpreter exits, so that
    # nanobind finds no instance alive at shutdown.
    gen.SITES.clear()
    for f in (fixtures.system, fixtures.terms, fixtures.state, whole_body_cases.system,
              whole_body_cases.state):
        f.cache_clear()


def _check(case):
    result = runner.run_cases([case], jobs=1)[0]
    assert result.outcome == "ok", f"{case.call}: {result.outcome}: {result.detail}"


@_settings(300)
@given(gen.generated_case())
def test_api_arguments(case):
    _check(case)


@_settings(25)
@given(gen.scenario_case())
def test_scenario_keys(case):
    _check(case)


@_settings(40)
@given(gen.archive_case())
def test_archive_tokens(case):
    _check(case)


@_settings(4)
@given(gen.cli_case())
def test_command_line_flags(case):
    _check(case)


def test_sites_cover_the_public_api():
    """The drawn API inputs reach every kind of entry point the enumerated cases do."""
    targets = {s.target for s in gen.sites()}
    for expected in ("free functions", "Controller(...)", "Controller methods", "ModelFreeController",
                     "ObjectModel", "SystemModel setters", "paper_planar_system",
                     "WholeBodyController(...)", "WholeBodyController methods",
                     "SystemModel contacts"):
        assert expected in targets, sorted(targets)
    assert len(gen.sites()) >= 100
