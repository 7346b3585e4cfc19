"""Shared fixtures: the built-in JARI case, loaded once per test session; the dt-halving
check of the physics tests. The skip rule: a skip is a failure unless it waits for an
optional dependency that is really missing."""

from __future__ import annotations

import importlib.util
import os
import re
import shutil

import pytest
from hypothesis import settings

from bmh.core import assemble
from bmh.model import load_case

pytest_plugins = ["pytester"]  # tests/test_skip_rule.py runs pytest on small test files

# Hypothesis profiles (docs/testing.md): "default" keeps the property-based suite bounded in
# the default test run; HYPOTHESIS_PROFILE=nightly runs 20x the examples with a longer
# per-example deadline (a hang guard, not a speed measurement)
settings.register_profile("default", max_examples=40, deadline=10_000, print_blob=True)
settings.register_profile("nightly", max_examples=800, deadline=30_000, print_blob=True)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "default"))


@pytest.fixture(scope="session")
def jari_specs():
    return load_case("bmh50m", "jari")


@pytest.fixture(scope="session")
def jari_core(jari_specs):
    model, env = jari_specs
    return assemble.equilibrate(assemble.build(model, env))


def _peaks_converge_in_dt(core, channels, rel=0.01):
    """Halving dt (1e-4 -> 5e-5 s) moves no max/min of ``channels`` by more than ``rel`` of
    the channel's largest magnitude."""
    import numpy as np

    from bmh import responses as resp

    ref = resp.compute_responses(assemble.run(core, dt=5e-5, output_interval=1e-4))
    run = resp.compute_responses(assemble.run(core, dt=1e-4, output_interval=1e-4))
    for k in channels:
        for f in (np.max, np.min):
            a, b = f(run[k].values), f(ref[k].values)
            scale = np.abs(ref[k].values).max()
            assert abs(a - b) <= rel * scale, (k, f.__name__, a, b)


@pytest.fixture(scope="session")
def peaks_converge_in_dt():
    return _peaks_converge_in_dt


# -- the skip rule ---------------------------------------------------------------------------
# A skip hides a test, so only one kind is allowed: one whose reason starts "needs NAME" (or
# "needs NAME and NAME", "needs NAME, NAME") where at least one NAME is really missing -- a
# Python module no import can find, a program not on PATH, or an absolute path that is not an
# executable file. Any other skip (a missing shipped file, a guard for code that has landed,
# a dependency that is installed after all) turns into a failure naming the test and the
# reason, so CI cannot go green past it. xfail is not a skip and is not touched. The closing
# line of pytest is unchanged: a broken skip is counted among the failed (or errors, when it
# happens in a fixture) there.

_NEEDS = re.compile(r"needs (?P<names>[\w./-]+(?:(?:,| and) [\w./-]+)*)")


def _is_missing(name: str) -> bool:
    if name.startswith("/"):
        return not (os.path.isfile(name) and os.access(name, os.X_OK))
    try:
        spec = importlib.util.find_spec(name)
    except (ImportError, ValueError):  # a parent package is missing, or a name that is no module
        spec = None
    return spec is None and shutil.which(name) is None


def skip_problem(reason: str) -> str | None:
    """Why a skip with ``reason`` breaks the rule above, or None when it is allowed."""
    text = reason.removeprefix("Skipped: ").strip()
    m = _NEEDS.match(text)
    if m is None:
        return f"a skip must say 'needs <optional dependency>' (reason: {text!r})"
    names = re.split(r",\s*|\s+and\s+", m.group("names"))
    if not any(_is_missing(n) for n in names):
        return f"the skip waits for {', '.join(names)}, which is installed (reason: {text!r})"
    return None


def _skip_reason(longrepr: object) -> str:
    if isinstance(longrepr, tuple) and len(longrepr) == 3:  # (path, line, "Skipped: ...")
        return str(longrepr[2])
    return str(longrepr)


def _police(rep: pytest.CollectReport | pytest.TestReport) -> None:
    if not rep.skipped or hasattr(rep, "wasxfail"):
        return
    problem = skip_problem(_skip_reason(rep.longrepr))
    if problem is not None:
        rep.outcome = "failed"
        rep.longrepr = f"unexpected skip of {rep.nodeid}: {problem}"


@pytest.hookimpl(wrapper=True)
def pytest_runtest_makereport(item, call):
    rep = yield
    _police(rep)
    return rep


@pytest.hookimpl(wrapper=True)
def pytest_make_collect_report(collector):
    rep = yield  # a module-level skip (pytest.skip(allow_module_level=True), importorskip)
    _police(rep)
    return rep
