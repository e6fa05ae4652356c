"""The command line on bad input: exit codes 0 success, 2 bad input, 3 numerical failure (1 a
bug, 130 interrupted); a one-line message on stderr, a traceback only with --debug."""

from __future__ import annotations

import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import pytest

from flexmm import cli
from flexmm.cli import main
from flexmm.errors import FlexmmWarning, ModelError

CORPUS = Path(__file__).parent / "corpus"


def _flexmm(*args: str, timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "flexmm.cli", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def _one_line_error(stderr: str, start: str = "flexmm: error: ") -> None:
    assert stderr.startswith(start), stderr
    assert "Traceback" not in stderr
    assert stderr.count("\n") == 1, stderr


# -- real processes ---------------------------------------------------------------------------


def test_success_exits_0():
    proc = _flexmm("cases")
    assert proc.returncode == 0 and "S5R" in proc.stdout and proc.stderr == ""


def test_a_malformed_urdf_via_model_exits_2_naming_file_and_link(tmp_path):
    model = str(CORPUS / "negative_mass.urdf")
    proc = _flexmm("run", "S1", "--quiet", "--out", str(tmp_path), "--model", model)
    assert proc.returncode == 2
    _one_line_error(proc.stderr)
    assert "negative_mass.urdf" in proc.stderr and "link 'link1'" in proc.stderr
    assert not any(tmp_path.iterdir())


def test_hostile_xml_via_model_exits_2_quickly(tmp_path):
    start = time.perf_counter()
    proc = _flexmm("modes", "--model", str(CORPUS / "billion_laughs.urdf"))
    assert time.perf_counter() - start < 20  # the interpreter's start is most of it
    assert proc.returncode == 2
    _one_line_error(proc.stderr)
    assert "DOCTYPE" in proc.stderr


def test_debug_anywhere_on_the_line_shows_the_traceback(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[model\n")
    proc = _flexmm("run", "S1", "--spec", str(bad), "--debug")
    assert proc.returncode == 1  # the exception propagates out of the interpreter
    assert "Traceback" in proc.stderr and "SpecError" in proc.stderr


def test_a_usage_error_exits_2_without_a_traceback():
    proc = _flexmm("run")
    assert proc.returncode == 2
    assert "usage:" in proc.stderr and "Traceback" not in proc.stderr


# -- in process: every class of failure --------------------------------------------------------


@pytest.mark.parametrize(
    "name",
    [
        "not_xml.urdf",
        "loop.urdf",
        "zero_inertia.urdf",
        "planar_joint.urdf",
        "mesh_outside.urdf",
        "xxe.urdf",
        "utf16_laughs.urdf",
    ],
)
@pytest.mark.parametrize("command", ["run", "modes"])
def test_every_malformed_urdf_exits_2_with_its_message(name, command, tmp_path, capsys):
    args = [command, "--model", str(CORPUS / name)]
    if command == "run":
        args = ["run", "S1", "--quiet", "--out", str(tmp_path), "--model", str(CORPUS / name)]
    assert main(args) == 2
    err = capsys.readouterr().err
    _one_line_error(err)
    assert name in err


def test_a_missing_model_file_exits_2(tmp_path, capsys):
    assert main(["modes", "--model", str(tmp_path / "nowhere.urdf")]) == 2
    assert "an existing URDF file" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("content", "fragment"),
    [
        ("[model\n", "valid TOML"),
        ("[control]\nbandwith = 10\n", "key 'model'"),
        ("a = " + "[" * 50_000 + "]" * 50_000, "deeply nested"),
    ],
)
def test_a_bad_spec_exits_2(tmp_path, capsys, content, fragment):
    bad = tmp_path / "bad.toml"
    bad.write_text(content)
    assert main(["run", "S1", "--quiet", "--spec", str(bad), "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    _one_line_error(err)
    assert fragment in err and str(bad) in err


def test_a_singular_matrix_outside_the_integrator_exits_3(monkeypatch, capsys):
    def singular(args):
        raise np.linalg.LinAlgError("Singular matrix")

    monkeypatch.setattr(cli, "_parser", _parser_with(singular))
    assert main(["cases"]) == 3
    _one_line_error(capsys.readouterr().err, "flexmm: numerical failure: ")


def test_a_bug_exits_1_with_a_pointer_to_debug(monkeypatch, capsys):
    def bug(args):
        return {}["missing"]

    monkeypatch.setattr(cli, "_parser", _parser_with(bug))
    assert main(["cases"]) == 1
    err = capsys.readouterr().err
    _one_line_error(err, "flexmm: internal error: KeyError")
    assert "--debug" in err
    with pytest.raises(KeyError):
        main(["cases", "--debug"])


def test_an_interrupt_exits_130(monkeypatch, capsys):
    def interrupted(args):
        raise KeyboardInterrupt

    monkeypatch.setattr(cli, "_parser", _parser_with(interrupted))
    assert main(["cases"]) == 130
    assert capsys.readouterr().err == "flexmm: interrupted\n"


def test_debug_re_raises_the_named_error_in_process(tmp_path):
    with pytest.raises(ModelError, match="negative mass"):
        main(["--debug", "modes", "--model", str(CORPUS / "negative_mass.urdf")])


def test_flexmm_warnings_are_one_line_on_stderr(monkeypatch, capsys):
    def warns(args):
        warnings.warn("the command leaves the URDF joint limits", FlexmmWarning, stacklevel=1)
        return 0

    monkeypatch.setattr(cli, "_parser", _parser_with(warns))
    assert main(["cases"]) == 0
    assert capsys.readouterr().err == (
        "flexmm: warning: the command leaves the URDF joint limits\n"
    )


def _parser_with(func):
    """The real parser, with the 'cases' command running ``func``."""
    real = cli._parser

    def parser():
        p = real()
        p._subparsers._group_actions[0].choices["cases"].set_defaults(func=func)
        return p

    return parser
