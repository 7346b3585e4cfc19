"""Shared fixtures: the built-in JARI case, loaded once per test session."""

from __future__ import annotations

import pytest

from bmh.core import assemble
from bmh.model import load_case


@pytest.fixture(scope="session")
def jari_specs():
    return load_case("bmh50m", "jari")


@pytest.fixture(scope="session")
def jari_core(jari_specs):
    model, env = jari_specs
    return assemble.equilibrate(assemble.build(model, env))
