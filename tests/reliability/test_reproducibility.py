"""Reproducibility: every case run twice — in this process and in a fresh one — gives
bit-identical arrays; metadata records the package versions and the input files' hashes, and
loading a result made from different inputs warns."""

from __future__ import annotations

import hashlib
import json
import shutil
import subprocess
import sys
import textwrap
import warnings
from importlib import metadata as importlib_metadata
from pathlib import Path

import numpy as np
import pytest

import flexmm
from flexmm.dynamics.system import SystemOptions
from flexmm.errors import FlexmmWarning
from flexmm.results import check_inputs, load_result

CASES = ("S1", "S2", "S3", "S4", "S5", "S5R")


def _bits(array: np.ndarray) -> bytes:
    return np.ascontiguousarray(array).tobytes()


def _assert_identical(a, b, label: str) -> None:
    assert a.arrays().keys() == b.arrays().keys(), label
    for name, array in a.arrays().items():
        other = b.arrays()[name]
        assert array.dtype == other.dtype and array.shape == other.shape, (label, name)
        assert _bits(array) == _bits(other), f"{label}: {name} differs"


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Each case twice here, once more in a fresh interpreter started first (two cores)."""
    out = tmp_path_factory.mktemp("fresh")
    script = textwrap.dedent(
        f"""
        import flexmm
        for case in {CASES!r}:
            flexmm.studies.run_case(case).save({str(out)!r} + "/" + case)
        """
    )
    fresh = subprocess.Popen(
        [sys.executable, "-c", script], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    first = {case: flexmm.studies.run_case(case) for case in CASES}
    second = {case: flexmm.studies.run_case(case) for case in CASES}
    _, stderr = fresh.communicate(timeout=300)
    assert fresh.returncode == 0, stderr
    return first, second, {case: load_result(out / case) for case in CASES}


@pytest.mark.parametrize("case", CASES)
def test_two_runs_in_one_process_are_bit_identical(runs, case):
    first, second, _ = runs
    _assert_identical(first[case], second[case], case)
    assert first[case].metadata_dict() == second[case].metadata_dict()


@pytest.mark.parametrize("case", CASES)
def test_a_run_in_a_fresh_process_is_bit_identical_after_save_and_load(runs, case):
    first, _, fresh = runs
    _assert_identical(first[case], fresh[case], case)
    assert json.dumps(first[case].metadata_dict(), sort_keys=True) == json.dumps(
        fresh[case].metadata_dict(), sort_keys=True
    )


def test_results_are_finite_and_non_trivial(runs):
    first, _, _ = runs
    for case, result in first.items():
        for name, array in result.arrays().items():
            assert np.all(np.isfinite(array)), (case, name)
        assert result.max_tip_error > 0, case


def _sha256(path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def test_metadata_records_versions_and_input_hashes(runs):
    first, _, _ = runs
    expected = {
        name: importlib_metadata.version(name) for name in ("flexmm", "pin", "numpy", "scipy")
    }
    assert expected["numpy"] == np.__version__
    for case, result in first.items():
        meta = result.metadata
        assert dict(meta["versions"]) == expected, case
        assert meta["spec_sha256"] == _sha256(flexmm.paper_spec_path()), case
        assert meta["urdf_sha256"] == _sha256(flexmm.model.paper_arm.paper_urdf_path()), case
        assert meta["spec"]["file"] == str(flexmm.paper_spec_path())
        assert meta["spec"]["model"]["urdf"] == str(flexmm.model.paper_arm.paper_urdf_path())
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            assert check_inputs(result) == ()


# -- results made from inputs that changed since ----------------------------------------------


@pytest.fixture()
def copied(tmp_path):
    """The paper's sidecar and URDF copied to tmp_path, an S1 result of them saved."""
    spec_path = tmp_path / "robot.toml"
    urdf_path = tmp_path / "paper_arm.urdf"
    shutil.copy(flexmm.paper_spec_path(), spec_path)
    shutil.copy(flexmm.model.paper_arm.paper_urdf_path(), urdf_path)
    spec = flexmm.load_spec(spec_path)
    system = flexmm.build_system(spec, SystemOptions(locked=True))
    folder = flexmm.simulate(system, step=0.05).save(tmp_path / "S1")
    return spec_path, urdf_path, folder


def test_unchanged_inputs_load_silently(copied):
    _, _, folder = copied
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        result = load_result(folder, warn_if_inputs_changed=True)
    assert check_inputs(result) == ()


def test_a_changed_urdf_warns_on_load(copied):
    _, urdf_path, folder = copied
    urdf_path.write_text(urdf_path.read_text() + "<!-- edited -->\n")
    with pytest.warns(FlexmmWarning, match="URDF .*paper_arm.urdf has changed") as record:
        load_result(folder, warn_if_inputs_changed=True)
    assert "sha256" in str(record[0].message)
    assert load_result(folder).max_tip_error > 0  # without the option: silent, as before


def test_a_changed_sidecar_warns(copied):
    spec_path, _, folder = copied
    spec_path.write_text(spec_path.read_text().replace("bandwidth = 10.0", "bandwidth = 12.0"))
    with pytest.warns(FlexmmWarning, match="sidecar .*robot.toml has changed"):
        problems = check_inputs(load_result(folder))
    assert len(problems) == 1


def test_a_deleted_input_warns(copied):
    spec_path, urdf_path, folder = copied
    urdf_path.unlink()
    spec_path.unlink()
    with pytest.warns(FlexmmWarning, match="no longer exists"):
        problems = check_inputs(load_result(folder))
    assert len(problems) == 2


def test_explicit_paths_are_compared_instead(copied, tmp_path):
    spec_path, urdf_path, folder = copied
    other = tmp_path / "other.urdf"
    other.write_text(urdf_path.read_text().replace("250.0", "260.0"))
    result = load_result(folder)
    with pytest.warns(FlexmmWarning, match="other.urdf has changed"):
        assert len(check_inputs(result, urdf_path=other)) == 1
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert check_inputs(result, spec_path=spec_path, urdf_path=urdf_path) == ()


def test_a_result_without_hashes_warns_only_when_asked_to_compare(copied):
    _, urdf_path, folder = copied
    meta_path = folder / "metadata.json"
    document = json.loads(meta_path.read_text())
    document["urdf_sha256"] = None
    meta_path.write_text(json.dumps(document))
    result = load_result(folder)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert check_inputs(result) == ()
    with pytest.warns(FlexmmWarning, match="records no urdf_sha256"):
        check_inputs(result, urdf_path=urdf_path)
