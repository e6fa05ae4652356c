"""The command line checks its values before any work, answers Ctrl-C at any moment with
exit code 130, and never leaves a case folder that looks finished but is not."""

from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from flexmm.cli import main


def _flexmm(*args: str) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "flexmm.cli", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (["run", "S1", "--step", "2.6"], "--step 2.6 s: expected at most 0.15 s"),
        (["run", "S1", "--step", "nan"], "argument --step"),
        (["run", "S1", "--step", "-1e-3"], "argument --step"),
        (["run", "S1", "--magnification", "0"], "argument --magnification"),
        (["run", "S1", "--magnification", "1e300"], "argument --magnification"),
        (["run", "S5", "--step", "0.1"], "Hz mode (the highest it retains below 100 Hz)"),
        (["paper", "--step", "0.5"], "--step 0.5 s: expected at most"),
    ],
)
def test_bad_values_are_refused_naming_the_option_and_nothing_is_written(
    tmp_path, capsys, argv, expected
):
    out = tmp_path / "out"
    with pytest.raises(SystemExit) if "argument" in expected else _no_exit():
        code = main([*argv, "--quiet", "--out", str(out)])
        assert code == 2
    err = capsys.readouterr().err
    assert expected in err, err
    assert "simulation.step" not in err  # the option is named, not the sidecar's key
    assert not out.exists() or not any(out.iterdir())


class _no_exit:
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False


@pytest.mark.parametrize("kind", ["file", "read-only"])
def test_an_unwritable_out_is_refused_before_the_computation(tmp_path, capsys, kind):
    if kind == "file":
        out = tmp_path / "a_file"
        out.write_text("x")
    elif os.geteuid() == 0:  # root writes into read-only folders: a folder no one can make
        if not Path("/proc/self").exists():
            pytest.skip("needs /proc (Linux) to make an unwritable --out as root")
        out = Path("/proc/flexmm-no-such-folder")
    else:
        out = tmp_path / "ro"
        out.mkdir()
        out.chmod(0o500)
    start = time.perf_counter()
    assert main(["report", "--out", str(out), "--quiet"]) == 2
    assert time.perf_counter() - start < 5  # refused before the 20 s report computation
    err = capsys.readouterr().err
    assert err.startswith(f"flexmm: error: --out {out}"), err


# Python's own SIGINT handler in the child, as at a terminal: a test run started in the
# background by a non-interactive shell (`.ci/run &`) passes SIGINT on ignored, and Python
# then installs no handler (a fresh-clone CI run so started met it: exit 0, never 130).
_AS_AT_A_TERMINAL = "import signal; signal.signal(signal.SIGINT, signal.default_int_handler)\n"

# The program under test, with one line on stderr from inside `main`'s handler once it is
# running (before that come only the interpreter's start and the standard library's imports,
# which no handler can cover): any SIGINT after "ready" must be answered with 130.
_PROGRAM = (
    _AS_AT_A_TERMINAL + "import sys, flexmm.cli as cli\n"
    "inner = cli._main\n"
    "def ready(argv):\n"
    "    sys.stderr.write('ready\\n'); sys.stderr.flush()\n"
    "    return inner(argv)\n"
    "cli._main = ready\n"
    "sys.argv[0] = 'flexmm'\n"
    "cli.run()\n"
)


@pytest.mark.skipif(os.name != "posix", reason="SIGINT")
def test_ctrl_c_at_any_moment_exits_130_and_leaves_no_partial_case_folder(tmp_path):
    """SIGINT at random moments after start-up, from the heavy imports to the HTML export:
    either the run had finished (exit 0, every file there) or it ends with "flexmm:
    interrupted", exit 130, and no S5 folder; never a traceback. Independent of the
    machine's speed: the delay counts from the child's own "ready", and both outcomes are
    checked."""
    rng = random.Random(3)
    outcomes = []
    for k, delay in enumerate([0.0, *(rng.uniform(0.0, 3.0) for _ in range(5))]):
        out = tmp_path / f"out{k}"
        proc = subprocess.Popen(
            [sys.executable, "-c", _PROGRAM, "run", "S5", "--quiet", "--html", "--out", str(out)],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        assert proc.stderr.readline() == "ready\n"
        time.sleep(delay)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=120)
        assert "Traceback" not in err, err
        if proc.returncode == 0:
            names = {p.name for p in out.iterdir()}
            assert {"S5", "S5.html", "tip_error.png"} <= names, names
        else:
            assert proc.returncode == 130, (proc.returncode, err)
            assert err.strip().endswith("flexmm: interrupted"), err
            assert not out.exists() or not list(out.iterdir())  # no case, no staging folder
        outcomes.append(proc.returncode)
    assert outcomes[0] == 130  # interrupted during the heavy imports, right after start-up


def test_a_folder_replaced_by_a_new_run_is_complete(tmp_path):
    out = tmp_path / "out"
    assert main(["run", "S1", "--quiet", "--out", str(out)]) == 0
    first = {p.name for p in (out / "S1").iterdir()}
    assert main(["run", "S1", "--quiet", "--out", str(out)]) == 0
    assert {p.name for p in (out / "S1").iterdir()} == first
    assert not [p for p in out.iterdir() if p.name.startswith(".")]  # no staging leftovers


def test_the_step_rule_accepts_the_paper_step_and_warns_near_its_limit(paper_spec):
    from flexmm.dynamics.step_rule import check_step, step_limits
    from flexmm.errors import FlexmmWarning
    from flexmm.studies.cases import case_system

    system = case_system("S5", paper_spec)
    limits = step_limits(system)
    assert limits.cutoff_hz == 100.0
    assert 30.0 < limits.resolved_frequency_hz < 100.0
    check_step(system, paper_spec.simulation.step)  # the sidecar's 2 ms: no warning
    with pytest.warns(FlexmmWarning, match="steps a period"):
        check_step(system, 0.9 * limits.max_step)
    with pytest.raises(ValueError, match="steps a period"):
        check_step(system, 1.1 * limits.max_step)


def test_no_staging_folder_is_left_when_a_command_fails(tmp_path):
    out = tmp_path / "out"
    code = main(["run", "S9", "--quiet", "--out", str(out)])
    assert code == 2
    assert Path(out).is_dir() and not list(Path(out).iterdir())


_FINALISER_PROGRAM = (
    _AS_AT_A_TERMINAL + "import sys, time, flexmm.cli as cli\n"
    "class Finaliser:\n"
    "    def __del__(self):\n"
    "        raise KeyboardInterrupt  # a Ctrl-C landing in a finaliser or weakref callback\n"
    "def run(argv):\n"
    "    Finaliser()\n"
    "    for _ in range(500):\n"
    "        time.sleep(0.01)\n"
    "    print('not interrupted', file=sys.stderr)\n"
    "    return 0\n"
    "cli._main = run\n"
    "sys.argv[0] = 'flexmm'\n"
    "cli.run()\n"
)


@pytest.mark.skipif(os.name != "posix", reason="SIGINT")
def test_a_ctrl_c_swallowed_by_a_finaliser_still_ends_the_run_with_130():
    """Python cannot raise out of a finaliser: it prints "Exception ignored ... Traceback"
    and goes on. The interrupt is delivered again once the finaliser returns."""
    done = subprocess.run(
        [sys.executable, "-c", _FINALISER_PROGRAM], capture_output=True, text=True, timeout=60
    )
    assert done.returncode == 130, done.stderr
    assert "Traceback" not in done.stderr and "not interrupted" not in done.stderr
    assert done.stderr.strip().endswith("flexmm: interrupted")


def test_an_error_a_ctrl_c_caused_ends_the_run_with_130(monkeypatch, capsys):
    """A Ctrl-C inside an extension module's initialisation reaches the program as
    ``ImportError: initialization failed`` raised from the KeyboardInterrupt (pybind11's
    modules, e.g. scipy.optimize's HiGHS, during the heavy imports): interrupted, not an
    internal error."""
    import flexmm.cli as cli

    def cut_short(args):
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt as interrupt:
            raise ImportError("initialization failed") from interrupt

    monkeypatch.setattr(cli, "_cmd_run", cut_short)
    assert main(["run", "S5", "--quiet"]) == 130
    assert capsys.readouterr().err.strip() == "flexmm: interrupted"


def test_an_error_with_no_ctrl_c_among_its_causes_is_still_an_internal_error(monkeypatch, capsys):
    import flexmm.cli as cli

    def broken(args):
        try:
            raise KeyError("x")
        except KeyError as error:
            raise ImportError("initialization failed") from error

    monkeypatch.setattr(cli, "_cmd_run", broken)
    assert main(["run", "S5", "--quiet"]) == 1
    assert "internal error: ImportError" in capsys.readouterr().err
