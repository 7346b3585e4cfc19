"""Shared fixtures: the built-in JARI case, loaded once per test session; the dt-halving
check of the physics tests."""

from __future__ import annotations

import os

import pytest
from hypothesis import settings

from bmh.core import assemble
from bmh.model import load_case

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
