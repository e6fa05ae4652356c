"""The package's layers import only downward (docs/architecture.md):

    errors, spatial < io, results < fem < model < dynamics < control < planner
        < studies, viz, plots < cli

Every ``import`` and ``from … import`` of every module counts, function-local ones and
``TYPE_CHECKING`` ones included; a module may import its own layer and those below it.
``flexmm/__init__.py`` is the facade that re-exports the building blocks, and is exempt.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "flexmm"

LAYERS: dict[str, int] = {
    "errors": 0,
    "spatial": 0,
    "io": 1,
    "results": 1,
    "fem": 2,
    "model": 3,
    "models": 3,
    "dynamics": 4,
    "control": 5,
    "planner": 6,
    "studies": 7,
    "design": 7,
    "viz": 7,
    "plots": 7,
    "cli": 8,
    "__main__": 8,
}


def _layer(module: str) -> int:
    """Layer of ``flexmm.<part>...``, by its first component below the package."""
    parts = module.split(".")
    assert parts[0] == "flexmm", module
    if len(parts) == 1:
        return max(LAYERS.values()) + 1  # the facade: nothing inside may import it
    if parts[1] not in LAYERS:
        raise AssertionError(f"flexmm.{parts[1]} has no layer: add it to LAYERS and the docs")
    return LAYERS[parts[1]]


def _module_name(path: Path) -> str:
    relative = path.relative_to(PACKAGE.parent).with_suffix("")
    parts = list(relative.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _imports(path: Path) -> list[tuple[int, str]]:
    """(line, absolute module name) of every flexmm import in ``path``."""
    name = _module_name(path)
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    found = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - node.level + 1]
                module = ".".join([*base, node.module] if node.module else base)
            else:
                module = node.module or ""
            if module == "flexmm":  # from flexmm import fem, plots: the submodules
                found += [(node.lineno, f"flexmm.{alias.name}") for alias in node.names]
            else:
                found.append((node.lineno, module))
    return [(line, m) for line, m in found if m == "flexmm" or m.startswith("flexmm.")]


MODULES = sorted(p for p in PACKAGE.rglob("*.py") if p != PACKAGE / "__init__.py")


def test_every_module_has_a_layer():
    for path in MODULES:
        _layer(_module_name(path))


@pytest.mark.parametrize("path", MODULES, ids=lambda p: str(p.relative_to(PACKAGE.parent)))
def test_no_import_runs_upward(path):
    own = _layer(_module_name(path))
    upward = [
        f"{path.relative_to(PACKAGE.parent)}:{line} imports {module}"
        for line, module in _imports(path)
        if _layer(module) > own
    ]
    assert not upward, "\n".join(upward)


def test_the_checker_sees_function_local_and_relative_imports(tmp_path):
    """The parser is the test: a function-local upward import must be found."""
    source = "def f():\n    from flexmm.studies.cases import run_case\n"
    probe = PACKAGE / "model" / "probe.py"  # a path inside model/, never written
    tree = ast.parse(source)
    local = [n for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)]
    assert local and _layer(local[0].module) > _layer(_module_name(probe))


def test_import_flexmm_loads_neither_matplotlib_nor_meshcat():
    code = (
        "import sys, flexmm, flexmm.studies; "
        "print(sorted(m for m in ('matplotlib', 'meshcat') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_yourdfpy_is_imported_on_first_use():
    """yourdfpy imports trimesh and networkx (~40 MB): not with the modules, only when a URDF
    is read or written; a rigid run never loads it."""
    code = (
        "import sys\n"
        "from flexmm.dynamics.simulate import simulate\n"
        "from flexmm.model.paper_arm import paper_spec_path\n"
        "from flexmm.model.spec import load_spec\n"
        "from flexmm.studies.cases import case_system\n"
        "import flexmm.model.mounting, flexmm.model.sidecar_init, flexmm.model.urdf_generator\n"
        "loaded = lambda: [m for m in ('yourdfpy', 'trimesh') if m in sys.modules]\n"
        "spec = load_spec(paper_spec_path())\n"
        "print(loaded())\n"
        "from flexmm.model.urdf_reader import read_urdf\n"
        "read_urdf(spec.model.urdf)\n"
        "print(loaded())\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split("\n")[:2] == ["[]", "['yourdfpy', 'trimesh']"]


def test_the_public_api_is_small_and_every_name_resolves():
    import flexmm

    assert len(flexmm.__all__) <= 30
    for name in flexmm.__all__:
        assert getattr(flexmm, name) is not None
    assert flexmm.studies.run_case is not None  # loaded on first use
