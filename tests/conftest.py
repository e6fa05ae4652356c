"""Shared fixtures: the paper's spec and built systems, made once per test session."""

from __future__ import annotations

import pytest

from flexmm.control.system import build_system
from flexmm.dynamics.system import SystemOptions
from flexmm.model.paper_arm import paper_spec_path
from flexmm.model.robot import build_models
from flexmm.model.spec import load_spec


@pytest.fixture(scope="session")
def paper_spec():
    return load_spec(paper_spec_path())


@pytest.fixture(scope="session")
def paper_models(paper_spec):
    return build_models(paper_spec)


@pytest.fixture(scope="session")
def s1_system(paper_spec):
    return build_system(paper_spec, SystemOptions(locked=True, feedforward="gravity"))


@pytest.fixture(scope="session")
def suspension_system(paper_spec):
    return build_system(paper_spec, SystemOptions(locked=False, feedforward="gravity"))
