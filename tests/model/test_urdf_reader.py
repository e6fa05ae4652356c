"""Reading URDFs: yourdfpy's first import (`flexmm.model.urdf_reader.load_yourdfpy`)."""

from __future__ import annotations

import subprocess
import sys

# A Ctrl-C that trimesh's optional imports caught (they catch BaseException and keep it in
# a placeholder, trimesh.exceptions.ExceptionWrapper): made here by planting such a
# placeholder in a trimesh module before yourdfpy's first import.
_SWALLOWED = """
import sys
import trimesh
from trimesh.exceptions import ExceptionWrapper
from flexmm.model.urdf_reader import load_yourdfpy
assert "yourdfpy" not in sys.modules
trimesh.graph._planted = ExceptionWrapper(KeyboardInterrupt())
try:
    load_yourdfpy()
except KeyboardInterrupt:
    print("interrupted")
print(sorted(n for n in ("trimesh", "trimesh.graph", "yourdfpy") if n in sys.modules))
load_yourdfpy()  # afresh: the planted placeholder went with the forgotten modules
import trimesh.graph
print("yourdfpy" in sys.modules, hasattr(trimesh.graph, "_planted"))
"""

_OTHER = """
import trimesh
from trimesh.exceptions import ExceptionWrapper
from flexmm.model.urdf_reader import load_yourdfpy
trimesh.graph._planted = ExceptionWrapper(ImportError("no such optional package"))
load_yourdfpy()
import sys
print("yourdfpy" in sys.modules)
"""


def _run(code: str) -> list[str]:
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    return out.stdout.splitlines()


def test_a_ctrl_c_trimesh_swallowed_in_yourdfpys_first_import_is_raised_and_forgotten():
    assert _run(_SWALLOWED) == ["interrupted", "[]", "True False"]


def test_an_optional_import_trimesh_could_not_make_is_not_an_interrupt():
    assert _run(_OTHER) == ["True"]
