"""Progress output fits where it goes: a live bar on a terminal, a few timestamped lines in
a log, nothing with --quiet."""

from __future__ import annotations

import io
import re

from flexmm.cli import main
from flexmm.dynamics.simulate import Progress


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_a_log_gets_one_timestamped_line_a_run():
    log = io.StringIO()
    progress = Progress("S5 perturbation", log)
    for k in range(101):
        progress(k / 100)
    lines = log.getvalue().splitlines()
    assert len(lines) == 1
    assert re.fullmatch(r"\d\d:\d\d:\d\d S5 perturbation: done in \d+\.\d s", lines[0])


def test_a_long_run_adds_a_line_every_interval_in_a_log(monkeypatch):
    clock = iter([0.0, 31.0, 62.0, 63.0])
    monkeypatch.setattr("flexmm.dynamics.simulate.time.monotonic", lambda: next(clock))
    log = io.StringIO()
    progress = Progress("S5", log)  # starts at t = 0
    progress(0.4)  # 31 s: a line
    progress(0.8)  # 62 s: a line
    progress(1.0)  # 63 s: done
    assert [line.split(" ", 1)[1] for line in log.getvalue().splitlines()] == [
        "S5: 40%",
        "S5: 80%",
        "S5: done in 63.0 s",
    ]


def test_a_terminal_gets_a_live_bar_redrawn_in_place():
    terminal = _Terminal()
    progress = Progress("S1", terminal)
    for k in range(101):
        progress(k / 100)
    text = terminal.getvalue()
    assert text.count("\r") >= 95 and text.endswith("100%\n") and text.count("\n") == 1


def test_quiet_prints_nothing_on_stderr(tmp_path, capsys):
    assert main(["run", "S1", "--quiet", "--out", str(tmp_path)]) == 0
    assert capsys.readouterr().err == ""


def test_paper_in_a_log_writes_a_line_a_case(tmp_path, capsys):
    assert main(["run", "S1", "--out", str(tmp_path)]) == 0
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and "S1 perturbation: done in" in err[0]
