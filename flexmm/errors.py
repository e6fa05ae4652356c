"""Exception tree of flexmm: every failure a user can cause has a named error.

``FlexmmError`` is the root; catch it to handle anything flexmm raises on purpose.
``FlexmmWarning`` is the category of every warning flexmm issues on purpose (a result that is
computed but should be looked at: a command beyond the joint limits, results made from inputs
that have changed since).
"""

from __future__ import annotations

__all__ = [
    "MISSING",
    "DivergenceError",
    "FlexmmError",
    "FlexmmWarning",
    "ModelError",
    "SpecError",
    "ValidityError",
    "shorten",
]


#: Longest echo of a bad value in a message, characters: a 1 MB value must not print 1 MB.
MAX_ECHO = 200


def shorten(text: str, limit: int = MAX_ECHO) -> str:
    """``text`` cut to about ``limit`` characters, saying how long it was."""
    if len(text) <= limit:
        return text
    return f"{text[: limit - 20]}… ({len(text)} characters)"


class _Missing:
    """The `SpecError` value of a key that is not there."""

    def __repr__(self) -> str:
        return "MISSING"

    def __reduce__(self) -> str:
        return "MISSING"  # one object, also across processes


MISSING = _Missing()


class FlexmmError(Exception):
    """Base class of every error flexmm raises on purpose."""


class FlexmmWarning(UserWarning):
    """Category of the warnings flexmm issues on purpose; filter it to silence or raise them."""


class SpecError(FlexmmError, ValueError):
    """A sidecar (spec) value is missing, of the wrong type or out of range.

    Attributes:
        file: the spec file (or ``"<spec>"`` for an in-memory value).
        key: dotted key path inside the file, e.g. ``"vehicle.suspension.damping_ratio"``.
        expected: what would have been accepted.
        got: what was found: `MISSING` when the key is not there, None when there is no
            value to show (e.g. a file too big to read).
    """

    def __init__(self, file: str, key: str, expected: str, got: object = None):
        self.file = str(file)
        self.key = key
        self.expected = expected
        self.got = got
        if got is MISSING:
            found = " (missing)"
        elif got is None:
            found = ""
        else:
            found = f" (got {shorten(repr(got))})"
        super().__init__(f"{self.file}: key '{key}': expected {expected}{found}")

    def __reduce__(self):
        # rebuilt from its fields, so that it survives pickling (process pools, sweeps)
        return type(self), (self.file, self.key, self.expected, self.got)


class ModelError(FlexmmError, ValueError):
    """A model (URDF, FE body, link description) does not fit what flexmm needs.

    The message names the file, link, joint, node or quantity at fault.
    """


class ValidityError(FlexmmError, RuntimeError):
    """A run left the small-perturbation range where its linear equations hold
    (`flexmm.dynamics.validity`); the message names the quantity, where and when."""


class DivergenceError(FlexmmError, RuntimeError):
    """A simulation state became non-finite or grew beyond a bound.

    Attributes:
        time: simulation time of the failing step, s.
        step: index of the failing step (or iteration, for an iterative solve).
        coordinate: index (or name) of the worst coordinate.
        norm: norm of the state when it was stopped.
        hint: what may be at fault.
        what: what diverged ("simulation" unless an iterative solve says otherwise, e.g.
            "vehicle equilibrium (Newton)"), the message's first word(s).
    """

    def __init__(
        self,
        time: float,
        step: int,
        coordinate: object,
        norm: float,
        hint: str = "",
        what: str = "simulation",
    ):
        self.time = time
        self.step = step
        self.coordinate = coordinate
        self.norm = norm
        self.hint = hint
        self.what = what
        msg = (
            f"{what} diverged at t = {time:.6g} s (step {step}): coordinate {coordinate}, "
            f"state norm {norm:.3g}"
        )
        if hint:
            msg += f". Hint: {hint}"
        super().__init__(msg)

    def __reduce__(self):
        # rebuilt from its fields, so that it survives pickling (process pools, sweeps)
        return type(self), (self.time, self.step, self.coordinate, self.norm, self.hint, self.what)
