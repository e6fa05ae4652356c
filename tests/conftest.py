"""Shared fixtures: the paper's spec and built systems, made once per test session."""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

import numpy as np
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


def _commit_by_hand(folder: Path, arrays: dict, **changes) -> None:
    """Store ``arrays`` as the results folder's npz and commit it in metadata.json as save()
    would (content-addressed name, true sha256, ``changes`` merged), without save()'s
    checks: a foreign but self-consistent folder."""
    path = folder / "metadata.json"
    document = json.loads(path.read_text())
    (folder / document["npz_file"]).unlink()
    scratch = folder / "scratch.npz"
    np.savez(scratch, **arrays)
    digest = hashlib.sha256(scratch.read_bytes()).hexdigest()
    name = f"results-{digest[:16]}.npz"
    os.replace(scratch, folder / name)
    document.update(changes, npz_file=name, npz_sha256=digest)
    path.write_text(json.dumps(document))


@pytest.fixture()
def commit_by_hand():
    """`_commit_by_hand`: forge a results folder's committed npz."""
    return _commit_by_hand
