"""The named errors themselves: one tree, picklable (they cross process pools in sweeps),
their fields kept."""

from __future__ import annotations

import pickle

import pytest

from flexmm.errors import DivergenceError, FlexmmError, FlexmmWarning, ModelError, SpecError
from flexmm.results import ResultsError

ERRORS = [
    SpecError("robot.toml", "control.bandwidth", "a number > 0.01", -1.0),
    SpecError("robot.toml", "model.urdf", "a value (the key is required)"),
    ModelError("arm.urdf: link 'link1': negative mass -10 kg"),
    DivergenceError(0.646, 323, "joint3", 1.02e6, "the controller gains may be unstable"),
    DivergenceError(0.0, 50, "vehicle pose", 1e-7, "", "vehicle equilibrium (Newton)"),
    ResultsError("out/S1: results.npz is corrupt or truncated"),
]


@pytest.mark.parametrize("error", ERRORS, ids=lambda e: type(e).__name__)
def test_errors_survive_pickling_with_their_fields(error):
    copy = pickle.loads(pickle.dumps(error))
    assert type(copy) is type(error)
    assert str(copy) == str(error)
    assert vars(copy) == vars(error)
    assert isinstance(copy, FlexmmError)


def test_user_errors_are_value_errors_and_divergence_a_runtime_error():
    assert all(issubclass(c, ValueError) for c in (SpecError, ModelError, ResultsError))
    assert issubclass(DivergenceError, RuntimeError)
    assert issubclass(FlexmmWarning, UserWarning)
    assert not issubclass(FlexmmWarning, FlexmmError)


def test_divergence_names_what_diverged():
    assert str(ERRORS[3]).startswith("simulation diverged at t = 0.646 s (step 323): ")
    assert str(ERRORS[4]).startswith("vehicle equilibrium (Newton) diverged at t = 0 s")
    assert ERRORS[3].hint in str(ERRORS[3])
