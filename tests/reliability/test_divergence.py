"""Numerical failure on purpose: absurd controller gains make the paper's robot diverge, and
the run stops with a DivergenceError naming the time, the step, the coordinate and a hint;
the command line maps it to exit code 3."""

from __future__ import annotations

import dataclasses
import subprocess
import sys
import textwrap

import numpy as np
import pytest

import flexmm
from flexmm.cli import main
from flexmm.control.system import build_system
from flexmm.dynamics.system import SystemOptions
from flexmm.dynamics.validity import RUNAWAY_FACTOR, THRESHOLDS
from flexmm.errors import DivergenceError


def _absurd(controller, kp_factor: float, kd_factor: float = 1.0):
    return dataclasses.replace(
        controller, kp=controller.kp * kp_factor, kd=controller.kd * kd_factor
    )


@pytest.mark.parametrize(
    ("locked", "kp_factor", "kd_factor"),
    [(True, -1.0, 1.0), (True, 1.0, -1.0), (False, -1.0, 1.0), (True, -1e6, 1.0)],
    ids=["negative-kp", "negative-kd", "negative-kp-on-suspension", "huge-negative-kp"],
)
def test_absurd_gains_stop_with_a_divergence_error(s1_system, locked, kp_factor, kd_factor):
    spec = s1_system.spec
    controller = _absurd(s1_system.controller, kp_factor, kd_factor)
    system = build_system(spec, SystemOptions(locked=locked), controller=lambda plant: controller)
    with pytest.raises(DivergenceError) as info:
        flexmm.simulate(system)
    err = info.value
    names = system.perturbation.layout.names
    assert 0.0 <= err.time <= system.t_end
    assert isinstance(err.step, int) and err.step >= 0
    assert err.coordinate in names or err.coordinate in (
        "static equilibrium",
        "system matrix",
    ), err.coordinate
    assert not np.isfinite(err.norm) or err.norm > 0
    text = str(err)
    assert f"t = {err.time:.6g} s" in text and f"step {err.step}" in text
    assert "Hint:" in text and err.hint and err.hint in text
    assert text.startswith(f"{err.what} diverged at t = ")


def test_negative_stiffness_diverges_early_in_the_joint_it_destabilises(s1_system):
    """A joint with Kp < 0 is unstable with rate ≈ √(|Kp|/J) ≈ 2π·10 /s: from the static
    offset (~1e-3 rad) past 10 × the joint-deviation error threshold (7.75 rad, where the
    run is stopped as run away, long before the absolute 1e6 bound) takes well under a
    second, not the run's 3 s."""
    controller = _absurd(s1_system.controller, -1.0)
    system = build_system(
        s1_system.spec, SystemOptions(locked=True), controller=lambda plant: controller
    )
    with pytest.raises(DivergenceError) as info:
        flexmm.simulate(system)
    assert 0.0 < info.value.time < 1.0
    assert info.value.step == round(info.value.time / system.spec.simulation.step)
    assert str(info.value.coordinate).startswith("joint")
    limit = RUNAWAY_FACTOR * THRESHOLDS["joint_deviation_rad"][1]
    assert limit < info.value.norm < 2 * limit  # stopped at the first step beyond
    assert "joint_deviation_rad" in info.value.hint


def test_the_command_line_maps_divergence_to_exit_code_3(tmp_path, monkeypatch, capsys):
    from flexmm.control import pd as system_module

    design = system_module.design_pd
    monkeypatch.setattr(system_module, "design_pd", lambda *args: _absurd(design(*args), -1.0))
    code = main(["run", "S1", "--quiet", "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 3
    assert err.startswith("flexmm: numerical failure: simulation diverged at t = ")
    assert "Hint:" in err and "Traceback" not in err
    assert not (tmp_path / "out" / "S1" / "metadata.json").exists()  # nothing half-written


def test_exit_code_3_from_a_real_process_and_debug_shows_the_traceback(tmp_path):
    script = textwrap.dedent(
        f"""
        import dataclasses, sys
        from flexmm.control import pd as system_module
        from flexmm.cli import main
        design = system_module.design_pd
        system_module.design_pd = lambda *a: dataclasses.replace(
            design(*a), kp=-design(*a).kp)
        sys.exit(main(sys.argv[1:] + ["run", "S1", "--quiet", "--out", {str(tmp_path)!r}]))
        """
    )
    plain = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert plain.returncode == 3, plain.stderr
    assert "numerical failure" in plain.stderr and "Traceback" not in plain.stderr
    debug = subprocess.run(
        [sys.executable, "-c", script, "--debug"], capture_output=True, text=True
    )
    assert debug.returncode == 1
    assert "Traceback" in debug.stderr and "DivergenceError" in debug.stderr
