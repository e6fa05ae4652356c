"""Generators and outcome classification of the input campaign (issue 7).

Shared by the tests (tests/reliability/test_spec_campaign.py, test_urdf_corpus.py) and by
``campaign_summary.py``, which runs the same derandomised generators and prints the table of
docs/reliability.md. Every generated input must end in one of the *named* outcomes:

* ``valid``: it loads, and what is built from it is finite;
* ``SpecError`` / ``ModelError`` / ``DivergenceError`` / ``FlexmmError``: a flexmm error whose
  message names the file (and, for SpecError, the key and what was expected);
* ``known: LinAlgError in dynamics/equilibrium.py`` — a defect outside this issue's files,
  reported to the lead (docs/reliability.md, "Left for flexmm/dynamics").

Anything else raises `Unexplained`, which fails the test.
"""

from __future__ import annotations

import copy
import math
import sys
import traceback
from collections import Counter
from datetime import date, datetime
from pathlib import Path
from typing import Any

import numpy as np
from hypothesis import HealthCheck, settings
from hypothesis import strategies as st

from flexmm.errors import DivergenceError, FlexmmError, ModelError, SpecError
from flexmm.model.paper_arm import paper_spec_path, paper_urdf_path

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

SPEC_PATH = paper_spec_path()
URDF_PATH = paper_urdf_path()
with SPEC_PATH.open("rb") as _handle:
    BASE_SPEC: dict[str, Any] = tomllib.load(_handle)
BASE_URDF = URDF_PATH.read_text()

#: Example counts: the whole tests/reliability suite stays < 60 s on two cores.
EXAMPLES = {
    "spec_parse": 600,
    "spec_build": 80,
    "spec_numbers": 100,
    "spec_matrices": 100,
    "urdf_mutation": 300,
}
KNOWN_EQUILIBRIUM_DEFECT = "known: LinAlgError in dynamics/equilibrium.py"

#: Every outcome, per generator, of this process's runs (read by campaign_summary.py).
OUTCOMES: dict[str, Counter] = {name: Counter() for name in EXAMPLES}


def campaign_settings(name: str) -> settings:
    """Derandomised (reproducible in CI), no deadline, no example database."""
    return settings(
        max_examples=EXAMPLES[name],
        deadline=None,
        derandomize=True,
        database=None,
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
    )


class Unexplained(AssertionError):
    """An input ended in something other than a valid result or a named flexmm error."""


class NonFinite(Unexplained):
    """An input loaded, but what was built from it holds NaN or inf."""


# -- the spec: paths, values, mutations -------------------------------------------------------


def _paths(node: Any, prefix: tuple = ()) -> list[tuple]:
    out = []
    if isinstance(node, dict):
        for key, value in node.items():
            out.append((*prefix, key))
            out.extend(_paths(value, (*prefix, key)))
    elif isinstance(node, list):
        for i, value in enumerate(node):
            if isinstance(value, (list, dict)):
                out.extend(_paths(value, (*prefix, i)))
            else:
                out.append((*prefix, i))
    return out


SPEC_PATHS = _paths(BASE_SPEC)
# Time spans are left to the parse campaign and tests/reliability/test_run_options.py: a valid
# settle of 800 s takes ~10 s to build (the vehicle's quasi-static path is sampled over the
# whole run), which the suite's time budget cannot afford (docs/reliability.md).
_TIME_SPANS = (("motion", "duration"), ("motion", "settle"))
BUILD_PATHS = [
    p
    for p in SPEC_PATHS
    if (p[0] in ("vehicle", "control", "motion") or p[:2] == ("model", "gravity"))
    and p[:2] not in _TIME_SPANS
]
URDF_NAMES = [
    "vehicle",
    "link1",
    "link2",
    "link3",
    "payload",
    "actuator_1",
    "joint1",
    "joint2",
    "joint3",
    "payload_joint",
    "actuator_2_joint",
    "ghost",
    "",
    "Link1",
]

SPECIAL_VALUES = [
    math.nan,
    math.inf,
    -math.inf,
    0,
    0.0,
    -0.0,
    -1,
    -1.0,
    1e300,
    -1e300,
    1e-300,
    5e-324,
    2**63,
    10**400,
    True,
    False,
    "",
    "x",
    "A",
    "B",
    "targets",
    "matrices",
    "none",
    [],
    {},
    [0.0, 0.0],
    [1.0, 2.0, 3.0],
    [[1.0] * 6] * 6,
    ["a", "b"],
    {"x": 1},
    None,
    date(2024, 1, 1),
    datetime(2024, 1, 1, 12, 0),
    "\x00",
    "../../../../etc/passwd",
]

values = st.one_of(
    st.sampled_from(SPECIAL_VALUES),
    st.sampled_from(URDF_NAMES),
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-(2**70), max_value=2**70),
    st.text(max_size=6),
    st.booleans(),
    st.lists(st.floats(allow_nan=True, allow_infinity=True, width=64), max_size=7),
    st.lists(st.sampled_from(URDF_NAMES), max_size=4),
)
SCALES = [-1.0, 0.0, 1e-12, 1e-3, 1e3, 1e6, 1e12, 1e300]


def _get(data: Any, path: tuple) -> Any:
    for key in path:
        data = data[key]
    return data


def _parent(data: Any, path: tuple) -> tuple[Any, Any]:
    return _get(data, path[:-1]), path[-1]


def apply(data: dict, mutation: tuple) -> None:
    """Apply one mutation (kind, path, argument) in place."""
    kind, path, argument = mutation
    try:
        parent, key = _parent(data, path)
        if isinstance(parent, (dict, list)) and not isinstance(parent, str):
            parent[key]  # the path must still exist after earlier mutations
        else:
            return
    except (KeyError, IndexError, TypeError):
        return
    if kind == "remove":
        del parent[key]
    elif kind == "rename" and isinstance(parent, dict):
        parent[f"{key}{argument}"] = parent.pop(key)
    elif kind == "replace":
        parent[key] = copy.deepcopy(argument)
    elif kind == "scale":
        value = parent[key]
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            try:
                parent[key] = value * argument
            except OverflowError:
                parent[key] = math.inf
    elif kind == "name":
        parent[key] = argument


def mutations(paths: list[tuple]) -> st.SearchStrategy:
    path = st.sampled_from(paths)
    return st.one_of(
        st.tuples(st.just("remove"), path, st.none()),
        st.tuples(st.just("rename"), path, st.sampled_from(["_", "s", "X", " ", "2"])),
        st.tuples(st.just("replace"), path, values),
        st.tuples(st.just("scale"), path, st.sampled_from(SCALES)),
        st.tuples(st.just("name"), path, st.sampled_from(URDF_NAMES)),
    )


def mutated_specs(paths: list[tuple] = SPEC_PATHS, most: int = 3) -> st.SearchStrategy:
    """(mutations, data): the paper's sidecar with 1 to ``most`` mutations applied."""

    def build(items):
        data = copy.deepcopy(BASE_SPEC)
        for item in items:
            apply(data, item)
        return items, data

    return st.lists(mutations(paths), min_size=1, max_size=most).map(build)


NUMERIC_BUILD_PATHS = [
    p
    for p in BUILD_PATHS
    if isinstance(_get(BASE_SPEC, p), (int, float)) and not isinstance(_get(BASE_SPEC, p), bool)
]
magnitudes = st.builds(
    lambda sign, exponent, mantissa: sign * mantissa * 10.0**exponent,
    st.sampled_from([1.0, 1.0, 1.0, -1.0]),
    st.integers(-12, 15),
    st.floats(1.0, 9.99),
)
numbers = st.one_of(magnitudes, st.floats(-1e3, 1e3), st.sampled_from([0.0, 0, 1, 2, 1e-300]))


def numeric_specs(most: int = 2) -> st.SearchStrategy:
    """(mutations, data): 1 to ``most`` numbers of the build-relevant tables (suspension,
    control, motion, gravity, corners, poses) replaced by any magnitude from 1e-12 to 1e16,
    of either sign, or zero: type-correct, often out of range."""
    change = st.tuples(st.just("replace"), st.sampled_from(NUMERIC_BUILD_PATHS), numbers)

    def build(items):
        data = copy.deepcopy(BASE_SPEC)
        for item in items:
            apply(data, item)
        return items, data

    return st.lists(change, min_size=1, max_size=most).map(build)


def _sym(a: np.ndarray) -> np.ndarray:
    return 0.5 * (a + a.T)


@st.composite
def suspension_matrices(draw) -> dict:
    """A ``vehicle.suspension`` table of the matrices model, well or badly formed."""
    kind = draw(
        st.sampled_from(
            [
                "spd",
                "spd",
                "diagonal",
                "indefinite",
                "asymmetric",
                "zero",
                "nan",
                "huge",
                "shape",
                "ragged",
                "scalar",
            ]
        )
    )
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    scale = draw(st.sampled_from([1e-6, 1.0, 1e3, 1e5, 1e7]))
    a = rng.standard_normal((6, 6))
    spd = a @ a.T + 0.1 * np.eye(6)
    if kind == "spd":
        k = spd * scale
    elif kind == "diagonal":
        k = np.diag(rng.uniform(0.1, 10.0, 6)) * scale
    elif kind == "indefinite":
        k = _sym(a) * scale
    elif kind == "asymmetric":
        k = spd * scale + np.triu(np.ones((6, 6)), 1) * scale
    elif kind == "zero":
        k = np.zeros((6, 6))
    elif kind == "nan":
        k = spd.copy()
        k[rng.integers(6), rng.integers(6)] = math.nan
    elif kind == "huge":
        k = spd * 1e300
    else:
        k = spd
    damping = draw(st.sampled_from(["spd", "zero", "indefinite", "same"]))
    c = {
        "spd": spd * scale * 0.01,
        "zero": np.zeros((6, 6)),
        "indefinite": -np.eye(6),
        "same": k,
    }[damping]
    stiffness: Any = k.tolist()
    if kind == "shape":
        stiffness = k[:5].tolist()
    elif kind == "ragged":
        stiffness = [row[: 6 - (i % 2)] for i, row in enumerate(k.tolist())]
    elif kind == "scalar":
        stiffness = float(scale)
    table = {"model": "matrices", "stiffness": stiffness, "damping": c.tolist()}
    if draw(st.booleans()):
        table["damping_ratio"] = draw(st.sampled_from([0.65, True, -1.0, "0.65"]))
    return table


# -- outcomes --------------------------------------------------------------------------------


def _origin_is(exc: BaseException, fragment: str) -> bool:
    """Whether the innermost flexmm frame of ``exc``'s traceback is in file ``fragment``."""
    files = [f.filename.replace("\\", "/") for f in traceback.extract_tb(exc.__traceback__)]
    own = [name for name in files if "/flexmm/" in name and "/tests/" not in name]
    return bool(own) and own[-1].endswith(fragment)


def check_named(exc: FlexmmError, file: str | Path) -> str:
    """The outcome name of a flexmm error, after checking its message names what it must."""
    text = str(exc)
    name = Path(file).name
    if isinstance(exc, SpecError):
        if exc.file != str(file) or name not in text:
            raise Unexplained(f"SpecError does not name the file {file}: {text}")
        if not exc.key or not exc.expected or exc.key not in text or exc.expected not in text:
            raise Unexplained(f"SpecError without key or expectation: {text}")
        return "SpecError"
    if isinstance(exc, ModelError):
        if name not in text:
            raise Unexplained(f"ModelError does not name the file {name}: {text}")
        return "ModelError"
    if isinstance(exc, DivergenceError):
        if " diverged at t = " not in text or exc.step is None:
            raise Unexplained(f"DivergenceError without time/step/coordinate: {text}")
        return "DivergenceError"
    if not text:
        raise Unexplained(f"{type(exc).__name__} without a message")
    return "FlexmmError"


def _finite(label: str, value: Any) -> None:
    array = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(array)):
        raise NonFinite(f"{label} is not finite: {array}")


def check_system(system) -> None:
    """What build_system made is finite: gains, suspension, equilibrium, frequencies."""
    controller = system.controller
    if controller is not None and hasattr(controller, "kp"):
        _finite("PD kp", controller.kp)
        _finite("PD kd", controller.kd)
        if np.any(np.asarray(controller.kp) <= 0) or np.any(np.asarray(controller.kd) < 0):
            raise Unexplained(f"PD gains not positive: {controller.kp}, {controller.kd}")
    design = system.suspension_design
    if design is not None:
        suspension = design.suspension
        _finite("suspension damping", suspension.damping)
        _finite("suspension stiffness", suspension.linear_stiffness())
        _finite("design equilibrium", design.equilibrium)
        _finite("design frequencies", design.frequencies)
        if np.any(np.asarray(design.frequencies) <= 0):
            raise Unexplained(f"non-positive suspension frequencies {design.frequencies}")


def spec_outcome(data: dict, *, build: bool, file: Path = SPEC_PATH) -> str:
    """Parse ``data`` (and, if ``build``, build the suspended system); the named outcome."""
    from flexmm.control.system import build_system
    from flexmm.dynamics.system import SystemOptions
    from flexmm.model.spec import parse_spec

    try:
        spec = parse_spec(data, file)
    except FlexmmError as exc:
        return check_named(exc, file)
    except Exception as exc:
        raise Unexplained(f"parse_spec raised {type(exc).__name__}: {exc}") from exc
    if not build:
        return "valid"
    try:
        check_system(build_system(spec, SystemOptions(locked=True)))
        check_system(build_system(spec, SystemOptions(locked=False)))
    except Unexplained:
        raise
    except FlexmmError as exc:
        return check_named(exc, file)
    except np.linalg.LinAlgError as exc:
        if _origin_is(exc, "flexmm/dynamics/equilibrium.py"):
            return KNOWN_EQUILIBRIUM_DEFECT
        raise Unexplained(f"build_system raised LinAlgError: {exc}") from exc
    except Exception as exc:
        raise Unexplained(f"build_system raised {type(exc).__name__}: {exc}") from exc
    return "valid"


# -- the URDF: mutations of the paper's file ---------------------------------------------------

URDF_ATTRIBUTES = [
    ("mass", "value"),
    ("inertia", "ixx"),
    ("inertia", "iyy"),
    ("inertia", "ixy"),
    ("origin", "xyz"),
    ("origin", "rpy"),
    ("axis", "xyz"),
    ("limit", "lower"),
    ("limit", "upper"),
    ("limit", "velocity"),
    ("joint", "type"),
    ("joint", "name"),
    ("link", "name"),
    ("parent", "link"),
    ("child", "link"),
    ("robot", "name"),
]
URDF_VALUES = [
    "nan",
    "inf",
    "-1",
    "0",
    "1e308",
    "abc",
    "",
    "0 0",
    "0 0 0",
    "1 2 3 4",
    "planar",
    "floating",
    "prismatic",
    "continuous",
    "fixed",
    "link1",
    "vehicle",
    "ghost",
    "joint1",
    "-1e-3",
    "1e-300",
]


@st.composite
def mutated_urdfs(draw) -> tuple[list, str]:
    """(mutations, text): the paper's URDF with 1 to 3 attribute or element mutations."""
    from lxml import etree

    root = etree.fromstring(BASE_URDF.encode())
    done = []
    for _ in range(draw(st.integers(1, 3))):
        kind = draw(st.sampled_from(["set", "set", "set", "delete", "duplicate"]))
        tag, attribute = draw(st.sampled_from(URDF_ATTRIBUTES))
        elements = [root] if tag == "robot" else list(root.iter(tag))
        if not elements:
            continue
        element = elements[draw(st.integers(0, len(elements) - 1))]
        if kind == "set":
            value = draw(st.one_of(st.sampled_from(URDF_VALUES), st.text(max_size=5)))
            value = "".join(c for c in value if c.isprintable())
            element.set(attribute, value)
        elif kind == "delete" and element is not root:
            element.getparent().remove(element)
        elif kind == "duplicate" and element is not root:
            element.getparent().append(copy.deepcopy(element))
        done.append((kind, tag, attribute))
    return done, etree.tostring(root, encoding="unicode")


def urdf_outcome(text: str, folder: Path) -> str:
    """Write ``text`` as a URDF in ``folder``, load the paper's sidecar pointing at it and
    build the Pinocchio models; the named outcome."""
    from flexmm.model.robot import build_models
    from flexmm.model.spec import parse_spec

    path = folder / "mutated.urdf"
    path.write_text(text)
    data = copy.deepcopy(BASE_SPEC)
    data["model"]["urdf"] = str(path)
    try:
        models = build_models(parse_spec(data, SPEC_PATH))
    except SpecError as exc:
        return check_named(exc, SPEC_PATH)
    except FlexmmError as exc:
        return check_named(exc, path)
    except Exception as exc:
        raise Unexplained(f"{type(exc).__name__}: {exc}") from exc
    for model in (models.floating, models.fixed):
        for j in range(1, model.njoints):
            inertia = model.inertias[j]
            if not (np.isfinite(inertia.mass) and np.all(np.isfinite(inertia.inertia))):
                raise NonFinite(f"non-finite inertia in joint {model.names[j]}")
    return "valid"
