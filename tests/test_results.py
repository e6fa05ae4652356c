"""Tests of flexmm.results: validation, immutability, summaries and the results-folder format."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from flexmm.errors import FlexmmError
from flexmm.results import (
    ARRAY_FIELDS,
    FORMAT,
    FORMAT_VERSION,
    METADATA_FILE,
    RESERVED_METADATA_KEYS,
    RESULTS_FILE,
    ResultsError,
    ResultWriter,
    SimulationResult,
    data_file,
    load_result,
)

JOINTS = ("shoulder", "elbow", "wrist")


def make_fields(n: int = 40, joint_names: tuple[str, ...] = JOINTS, seed: int = 0) -> dict:
    """Keyword arguments of a consistent synthetic SimulationResult."""
    rng = np.random.default_rng(seed)
    nj = len(joint_names)
    t = np.linspace(0.0, 2.0, n)
    q_cmd = np.sin(np.outer(t, np.arange(1, nj + 1)))
    tip_position_cmd = np.column_stack([np.cos(t), np.sin(t), 0.5 + 0.1 * t])
    tip_position = tip_position_cmd + 1e-3 * rng.standard_normal((n, 3))
    return {
        "t": t,
        "q_cmd": q_cmd,
        "q": q_cmd + 1e-3 * rng.standard_normal((n, nj)),
        "tip_position": tip_position,
        "tip_position_cmd": tip_position_cmd,
        "tip_error": np.linalg.norm(tip_position - tip_position_cmd, axis=1),
        "joint_torque": 10.0 * rng.standard_normal((n, nj)),
        "vehicle_pose": 1e-2 * rng.standard_normal((n, 6)),
        "joint_names": joint_names,
    }


def make_result(**overrides) -> SimulationResult:
    fields = make_fields()
    fields.update(overrides)
    return SimulationResult(**fields)


RICH_METADATA = {
    "case": "flexible_with_suspension",
    "step_size": 1e-3,
    "tiny": 5e-324,
    "third": 1 / 3,
    "negative_zero": -0.0,
    "big_int": 2**70,
    "flag": True,
    "nothing": None,
    "unicode": "ζ = 0.05, θ̈",
    "spec": {
        "vehicle": {"suspension": {"stiffness": [1.5e5, 1.5e5, 2.0e5], "damping_ratio": 0.05}},
        "links": [{"name": "upper_arm", "modes": 3}, {"name": "forearm", "modes": [1, 2]}],
    },
    "versions": {"numpy": np.__version__, "flexmm": "0.1.0"},
}


def rich_extra(n: int = 40) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(1)
    return {
        "tip_error_vehicle_frame": rng.random(n),
        "coordinates": np.asfortranarray(rng.standard_normal((n, 7)).astype(np.float32)),
        "newton_iterations": rng.integers(0, 5, n, dtype=np.int64),
        "converged": np.ones(n, dtype=bool),
        "mode_shapes": (rng.standard_normal((3, 2)) + 1j).astype(np.complex128),
        "scalar": np.array(7.5),
        "big_endian": np.arange(4, dtype=">f8"),
    }


def assert_bitwise_equal(a: np.ndarray, b: np.ndarray) -> None:
    assert a.dtype == b.dtype
    assert a.shape == b.shape
    assert np.array_equal(a, b)
    assert np.ascontiguousarray(a).tobytes() == np.ascontiguousarray(b).tobytes()  # -0.0, NaN bits


def assert_same_result(a: SimulationResult, b: SimulationResult) -> None:
    assert a.joint_names == b.joint_names
    assert list(a.arrays()) == list(b.arrays())
    for name, array in a.arrays().items():
        assert_bitwise_equal(array, b.arrays()[name])
    assert a.metadata == b.metadata
    assert a.metadata_dict() == b.metadata_dict()


def folder_files(folder: Path) -> set[str]:
    return {p.name for p in folder.iterdir()}


# -- round trip ---------------------------------------------------------------------------------


def test_round_trip_is_bit_for_bit(tmp_path):
    result = make_result(extra=rich_extra(), metadata=RICH_METADATA)
    folder = result.save(tmp_path / "run")
    assert folder == tmp_path / "run"
    loaded = SimulationResult.load(folder)
    assert_same_result(result, loaded)
    assert loaded.metadata_dict() == RICH_METADATA
    assert list(loaded.extra) == list(rich_extra())


def test_load_result_function_matches_classmethod(tmp_path):
    result = make_result()
    result.save(tmp_path)
    assert_same_result(load_result(tmp_path), SimulationResult.load(tmp_path))


def test_saved_files_are_plain_numpy_and_json(tmp_path):
    result = make_result(extra=rich_extra(), metadata=RICH_METADATA)
    result.save(tmp_path)
    with np.load(data_file(tmp_path), allow_pickle=False) as archive:
        assert sorted(archive.files) == sorted([*ARRAY_FIELDS, *rich_extra()])
        assert_bitwise_equal(archive["tip_error"], result.tip_error)
    text = (tmp_path / METADATA_FILE).read_text()
    document = json.loads(text)
    assert text == json.dumps(document, indent=2, sort_keys=True) + "\n"
    assert document["format"] == FORMAT
    assert document["format_version"] == FORMAT_VERSION
    assert document["joint_names"] == list(JOINTS)
    assert document["extra_arrays"] == list(rich_extra())
    npz_bytes = (data_file(tmp_path)).read_bytes()
    assert document["npz_sha256"] == hashlib.sha256(npz_bytes).hexdigest()
    assert document["case"] == "flexible_with_suspension"


def test_save_overwrites_a_previous_result(tmp_path):
    make_result(metadata={"case": "old"}).save(tmp_path)
    new = make_result(metadata={"case": "new"}, **{"t": np.linspace(0.0, 4.0, 40)})
    new.save(tmp_path)
    assert_same_result(new, SimulationResult.load(tmp_path))


def test_save_creates_nested_folders(tmp_path):
    folder = make_result().save(tmp_path / "a" / "b" / "c")
    assert folder_files(folder) == {data_file(folder).name, METADATA_FILE}


def test_save_into_a_file_path_is_an_error(tmp_path):
    target = tmp_path / "not_a_folder"
    target.write_text("x")
    with pytest.raises(ResultsError, match="not a folder"):
        make_result().save(target)


# -- atomic writing -----------------------------------------------------------------------------


def test_save_leaves_no_temporary_files(tmp_path):
    result = make_result(extra=rich_extra())
    result.save(tmp_path)
    result.save(tmp_path)
    assert folder_files(tmp_path) == {data_file(tmp_path).name, METADATA_FILE}


@pytest.mark.skipif(os.name != "posix", reason="POSIX permission bits")
def test_saved_files_are_world_readable(tmp_path):
    make_result().save(tmp_path)
    for path in (data_file(tmp_path), tmp_path / METADATA_FILE):
        assert path.stat().st_mode & 0o444 == 0o444


def test_failed_save_keeps_previous_result_and_no_temp_files(tmp_path, monkeypatch):
    old = make_result(metadata={"case": "old"})
    old.save(tmp_path)

    def broken_savez(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(np, "savez", broken_savez)
    with pytest.raises(OSError, match="disk full"):
        make_result(metadata={"case": "new"}).save(tmp_path)
    assert folder_files(tmp_path) == {data_file(tmp_path).name, METADATA_FILE}
    assert_same_result(old, SimulationResult.load(tmp_path))


def test_a_save_killed_between_its_two_renames_leaves_the_old_result(tmp_path, monkeypatch):
    """The new npz goes in under its own name; until metadata.json is renamed (the one
    commit point) the old metadata names the old npz, which is still there."""
    old = make_result(metadata={"case": "old"})
    old.save(tmp_path)
    real_replace = os.replace

    def replace_but_crash_on_metadata(src, dst):
        if Path(dst).name == METADATA_FILE:
            raise KeyboardInterrupt  # the process dies between the two renames
        real_replace(src, dst)

    monkeypatch.setattr(os, "replace", replace_but_crash_on_metadata)
    new = SimulationResult(**make_fields(seed=5))
    with pytest.raises(KeyboardInterrupt):
        new.save(tmp_path)
    monkeypatch.undo()
    assert len(folder_files(tmp_path)) == 3  # old npz, new npz (uncommitted), metadata
    assert_same_result(old, SimulationResult.load(tmp_path))
    new.save(tmp_path)  # the next save commits and removes what no metadata names
    assert folder_files(tmp_path) == {data_file(tmp_path).name, METADATA_FILE}
    assert_same_result(new, SimulationResult.load(tmp_path))


def test_a_format_version_1_folder_still_loads(tmp_path):
    """Folders written before the content-addressed npz: results.npz + metadata.json."""
    result = make_result(metadata={"case": "v1"})
    result.save(tmp_path)
    os.replace(data_file(tmp_path), tmp_path / RESULTS_FILE)
    path = tmp_path / METADATA_FILE
    document = json.loads(path.read_text())
    document["format_version"] = 1
    del document["npz_file"]
    path.write_text(json.dumps(document))
    assert_same_result(result, SimulationResult.load(tmp_path))


# -- load errors --------------------------------------------------------------------------------


def test_load_missing_folder(tmp_path):
    missing = tmp_path / "nowhere"
    with pytest.raises(ResultsError, match="does not exist") as info:
        SimulationResult.load(missing)
    assert str(missing) in str(info.value)


def test_load_missing_metadata(tmp_path):
    make_result().save(tmp_path)
    (tmp_path / METADATA_FILE).unlink()
    with pytest.raises(ResultsError, match=f"{METADATA_FILE} is missing") as info:
        SimulationResult.load(tmp_path)
    assert str(tmp_path) in str(info.value)


def test_load_missing_npz(tmp_path):
    make_result().save(tmp_path)
    name = data_file(tmp_path).name
    data_file(tmp_path).unlink()
    with pytest.raises(ResultsError, match=f"{name} is missing"):
        SimulationResult.load(tmp_path)


def test_load_truncated_npz(tmp_path):
    make_result(extra=rich_extra()).save(tmp_path)
    npz = data_file(tmp_path)
    data = npz.read_bytes()
    npz.write_bytes(data[: len(data) // 2])
    with pytest.raises(ResultsError, match="corrupt or truncated") as info:
        SimulationResult.load(tmp_path)
    assert str(tmp_path) in str(info.value)


def test_load_npz_from_another_save(tmp_path):
    make_result().save(tmp_path / "a")
    SimulationResult(**make_fields(seed=3)).save(tmp_path / "b")
    os.replace(data_file(tmp_path / "b"), data_file(tmp_path / "a"))
    with pytest.raises(ResultsError, match="sha256 mismatch"):
        SimulationResult.load(tmp_path / "a")


@pytest.mark.parametrize(
    "document",
    [
        {"name": "some other tool", "version": 3},
        ["not", "a", "mapping"],
        {"format": "other-format", "format_version": 1},
    ],
)
def test_load_foreign_metadata(tmp_path, document):
    make_result().save(tmp_path)
    (tmp_path / METADATA_FILE).write_text(json.dumps(document))
    with pytest.raises(ResultsError, match="not flexmm results metadata"):
        SimulationResult.load(tmp_path)


def test_load_invalid_json(tmp_path):
    make_result().save(tmp_path)
    (tmp_path / METADATA_FILE).write_text('{"format": "flexmm-res')
    with pytest.raises(ResultsError, match="not valid JSON"):
        SimulationResult.load(tmp_path)


def test_load_newer_format_version(tmp_path):
    make_result().save(tmp_path)
    path = tmp_path / METADATA_FILE
    document = json.loads(path.read_text())
    document["format_version"] = FORMAT_VERSION + 1
    path.write_text(json.dumps(document))
    with pytest.raises(ResultsError, match="format_version"):
        SimulationResult.load(tmp_path)


def test_load_npz_lacking_an_array(tmp_path, commit_by_hand):
    # A consistent hash but an incomplete archive: written by hand, not by save().
    result = make_result()
    result.save(tmp_path)
    arrays = {k: v for k, v in result.arrays().items() if k != "q"}
    commit_by_hand(tmp_path, arrays)
    with pytest.raises(ResultsError, match=r"lacks the arrays \['q'\]"):
        SimulationResult.load(tmp_path)


def test_load_errors_are_flexmm_and_value_errors(tmp_path):
    with pytest.raises(FlexmmError):
        SimulationResult.load(tmp_path / "nowhere")
    with pytest.raises(ValueError):
        SimulationResult.load(tmp_path / "nowhere")


# -- validation ---------------------------------------------------------------------------------

SHAPES = {
    "t": "(n,)",
    "q_cmd": "(n, nj)",
    "q": "(n, nj)",
    "tip_position": "(n, 3)",
    "tip_position_cmd": "(n, 3)",
    "tip_error": "(n,)",
    "joint_torque": "(n, nj)",
    "vehicle_pose": "(n, 6)",
}


@pytest.mark.parametrize("name", ARRAY_FIELDS)
def test_wrong_shape_names_field_and_expected_shape(name):
    fields = make_fields()
    fields[name] = fields[name][:-1]  # one sample short
    if name == "t":
        fields[name] = np.linspace(0.0, 1.0, 40).reshape(4, 10)
    with pytest.raises(ResultsError) as info:
        SimulationResult(**fields)
    message = str(info.value)
    assert f"SimulationResult.{name}" in message
    assert SHAPES[name] in message


def test_missing_column_names_field():
    fields = make_fields()
    fields["q"] = fields["q"][:, :2]
    with pytest.raises(ResultsError, match=r"SimulationResult\.q: expected shape \(n, nj\)"):
        SimulationResult(**fields)


@pytest.mark.parametrize("name", ARRAY_FIELDS)
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_values_name_the_array(name, bad):
    fields = make_fields()
    array = np.array(fields[name], dtype=float)
    array.flat[array.size // 2] = bad
    fields[name] = array
    with pytest.raises(ResultsError, match=rf"SimulationResult\.{name}: contains 1 non-finite"):
        SimulationResult(**fields)


def test_non_finite_extra_names_the_array():
    extra = {"coordinates": np.array([[0.0, np.nan], [1.0, 2.0]])}
    with pytest.raises(ResultsError, match=r"extra\['coordinates'\].*non-finite.*\(0, 1\)"):
        make_result(extra=extra)


def test_time_must_increase():
    fields = make_fields()
    t = fields["t"].copy()
    t[10] = t[9]
    fields["t"] = t
    with pytest.raises(ResultsError, match=r"SimulationResult\.t: expected strictly increasing"):
        SimulationResult(**fields)


def test_tip_error_must_match_positions():
    fields = make_fields()
    fields["tip_error"] = fields["tip_error"] * 1e3  # in mm by mistake
    with pytest.raises(ResultsError, match=r"SimulationResult\.tip_error"):
        SimulationResult(**fields)


def test_complex_joint_angles_are_rejected():
    fields = make_fields()
    fields["q"] = fields["q"] + 0j
    with pytest.raises(ResultsError, match=r"SimulationResult\.q: expected real"):
        SimulationResult(**fields)


def test_integer_arrays_become_float64():
    fields = make_fields(n=3, joint_names=("j1",))
    fields["joint_torque"] = np.array([[1], [2], [3]])
    result = SimulationResult(**fields)
    assert result.joint_torque.dtype == np.float64


@pytest.mark.parametrize(
    ("joint_names", "message"),
    [
        ((), "at least one joint"),
        (("a", "a", "b"), "duplicate"),
        (("a", "", "b"), "non-empty"),
        ("abc", "sequence of strings"),
    ],
)
def test_bad_joint_names(joint_names, message):
    fields = make_fields()
    fields["joint_names"] = joint_names
    with pytest.raises(ResultsError, match=message):
        SimulationResult(**fields)


@pytest.mark.parametrize("name", ["q", "tip_error", "file", "allow_pickle", "bad name", "a/b", ""])
def test_bad_extra_names(name):
    with pytest.raises(ResultsError, match=r"SimulationResult\.extra"):
        make_result(extra={name: np.zeros(3)})


def test_object_extra_is_rejected():
    with pytest.raises(ResultsError, match="numeric"):
        make_result(extra={"labels": np.array(["a", None], dtype=object)})


@pytest.mark.parametrize("key", sorted(RESERVED_METADATA_KEYS))
def test_reserved_metadata_keys(key):
    with pytest.raises(ResultsError, match="reserved"):
        make_result(metadata={key: 1})


@pytest.mark.parametrize(
    ("metadata", "where"),
    [
        ({"spec": {"damping": float("nan")}}, r"metadata\['spec'\]\['damping'\]"),
        ({"values": [1.0, float("inf")]}, r"metadata\['values'\]\[1\]"),
        ({"modes": {1, 2}}, r"metadata\['modes'\].*set"),
        ({"table": {3: "x"}}, r"key 3 is not a string"),
    ],
)
def test_metadata_must_be_finite_json(metadata, where):
    with pytest.raises(ResultsError, match=where):
        make_result(metadata=metadata)


def test_metadata_accepts_numpy_scalars_and_paths(tmp_path):
    metadata = {"dt": np.float32(0.5), "steps": np.int64(3), "model": Path("models/ur5.urdf")}
    result = make_result(metadata=metadata)
    assert result.metadata_dict() == {"dt": 0.5, "steps": 3, "model": "models/ur5.urdf"}
    result.save(tmp_path)
    assert SimulationResult.load(tmp_path).metadata == result.metadata


# -- immutability -------------------------------------------------------------------------------


def test_arrays_are_read_only_copies():
    fields = make_fields()
    result = SimulationResult(**fields)
    fields["q"][0, 0] = 123.0  # the caller's array stays theirs
    assert result.q[0, 0] != 123.0
    for array in result.arrays().values():
        with pytest.raises(ValueError):
            array[...] = 0
        with pytest.raises(ValueError):
            array.setflags(write=True)  # frozen for good, not just by default


def test_adopt_takes_the_arrays_over_without_copies():
    fields = make_fields()
    history = np.zeros((40, 6))  # e.g. coordinates and sensor states in one run array
    result = SimulationResult._adopt(**fields, extra={"coordinates": history[:, :4]})
    assert np.shares_memory(result.q, fields["q"])
    assert np.shares_memory(result.extra["coordinates"], history)
    # taken over: what the engine held is frozen too, and the result's views for good
    assert not fields["q"].flags.writeable and not history.flags.writeable
    for array in result.arrays().values():
        with pytest.raises(ValueError):
            array.setflags(write=True)
    # validated as by the constructor
    with pytest.raises(ResultsError, match=r"SimulationResult\.tip_error"):
        SimulationResult._adopt(**{**make_fields(), "tip_error": np.zeros(40)})
    # the public constructor copies again
    fresh = make_fields()
    assert not np.shares_memory(SimulationResult(**fresh).q, fresh["q"])
    assert fresh["q"].flags.writeable


def test_validation_of_long_histories_reaches_every_row():
    n = 70_000  # beyond one chunk of the row-by-row checks
    fields = make_fields(n=n)
    SimulationResult(**fields)
    error = fields["tip_error"].copy()
    error[66_000] += 1.0
    with pytest.raises(ResultsError, match="at sample 66000 got"):
        SimulationResult(**{**fields, "tip_error": error})
    coordinates = np.zeros((n, 2))
    coordinates[69_999, 1] = np.nan
    with pytest.raises(
        ResultsError, match=r"1 non-finite value\(s\); first is nan at index \(69999, 1\)"
    ):
        SimulationResult(**fields, extra={"coordinates": coordinates})


def test_result_is_frozen():
    result = make_result(extra={"a": np.zeros(2)}, metadata={"spec": {"k": [1, 2]}})
    with pytest.raises(dataclasses.FrozenInstanceError):
        result.q = np.zeros((40, 3))
    with pytest.raises(TypeError):
        result.extra["b"] = np.zeros(2)
    with pytest.raises(TypeError):
        result.metadata["spec"]["k"] = 3
    assert result.metadata["spec"]["k"] == (1, 2)
    plain = result.metadata_dict()
    plain["spec"]["k"].append(3)  # a copy: mutating it does not reach the result
    assert result.metadata["spec"]["k"] == (1, 2)


def test_repr_is_short():
    text = repr(make_result(extra={"coordinates": np.zeros((40, 100))}))
    assert text.startswith("SimulationResult(")
    assert len(text) < 300


# -- summaries ----------------------------------------------------------------------------------


def test_summaries():
    fields = make_fields()
    result = SimulationResult(**fields)
    assert result.n_samples == 40
    assert result.n_joints == 3
    assert result.duration == pytest.approx(2.0)
    assert result.max_tip_error == np.max(fields["tip_error"])
    assert result.time_of_max_tip_error == fields["t"][np.argmax(fields["tip_error"])]
    assert result.final_tip_error == fields["tip_error"][-1]
    np.testing.assert_array_equal(
        result.peak_joint_torque, np.abs(fields["joint_torque"]).max(axis=0)
    )
    pose = fields["vehicle_pose"]
    np.testing.assert_array_equal(result.vehicle_translation_peak, np.abs(pose[:, :3]).max(0))
    np.testing.assert_array_equal(
        result.vehicle_translation_range, pose[:, :3].max(0) - pose[:, :3].min(0)
    )
    np.testing.assert_array_equal(result.vehicle_rotation_peak, np.abs(pose[:, 3:]).max(0))


def test_rms_tip_error_is_time_weighted():
    # Error 0 on [0, 1] sampled densely, 1 on the last step: a sample RMS would be misleading.
    t = np.array([0.0, 0.25, 0.5, 0.75, 1.0, 1.000001, 3.0])
    n = t.size
    cmd = np.zeros((n, 3))
    position = np.zeros((n, 3))
    position[:, 0] = [0, 0, 0, 0, 0, 1, 1]
    fields = make_fields(n=n)
    fields.update(t=t, tip_position=position, tip_position_cmd=cmd, tip_error=position[:, 0])
    result = SimulationResult(**fields)
    assert result.rms_tip_error == pytest.approx(np.sqrt(2.0 / 3.0), rel=1e-5)


def test_single_sample_result():
    result = SimulationResult(**make_fields(n=1))
    assert result.duration == 0.0
    assert result.rms_tip_error == result.tip_error[0]


def test_summary_is_json_scalars():
    result = make_result()
    summary = result.summary()
    assert all(type(value) in (int, float) for value in summary.values())
    json.dumps(summary, allow_nan=False)
    assert summary["max_tip_error_m"] == result.max_tip_error
    assert summary["peak_joint_torque_elbow_Nm"] == result.peak_joint_torque[1]
    assert summary["vehicle_rotation_peak_z_rad"] == result.vehicle_rotation_peak[2]
    assert summary["n_samples"] == 40


# -- property-based round trip ------------------------------------------------------------------

JSON_SCALARS = (
    st.none()
    | st.booleans()
    | st.integers()
    | st.floats(allow_nan=False, allow_infinity=False)
    | st.text(max_size=8)
)
JSON_VALUES = st.recursive(
    JSON_SCALARS,
    lambda children: (
        st.lists(children, max_size=4) | st.dictionaries(st.text(max_size=6), children, max_size=4)
    ),
    max_leaves=12,
)
EXTRA_DTYPES = [np.int8, np.uint16, np.int64, np.bool_, np.float16, np.float32, np.complex64]


@st.composite
def simulation_results(draw) -> SimulationResult:
    n = draw(st.integers(1, 12))
    nj = draw(st.integers(1, 4))
    dtype = draw(st.sampled_from([np.float32, np.float64]))
    elements = st.floats(-1e3, 1e3, width=32)  # width 32: exactly representable in float32

    def array(shape):
        return draw(hnp.arrays(dtype, shape, elements=elements))

    steps = draw(hnp.arrays(np.float64, n, elements=st.floats(1e-6, 1.0)))
    position, position_cmd = array((n, 3)), array((n, 3))
    extra_names = draw(
        st.lists(st.from_regex(r"[a-z_][a-z0-9_]{0,8}", fullmatch=True), unique=True, max_size=3)
    )
    extra = {}
    for name in extra_names:
        if name in ARRAY_FIELDS or name in {"file", "args", "kwds", "allow_pickle"}:
            continue
        extra_dtype = np.dtype(draw(st.sampled_from(EXTRA_DTYPES)))
        finite = {"allow_nan": False, "allow_infinity": False} if extra_dtype.kind in "fc" else None
        shape = draw(hnp.array_shapes(min_dims=0, max_dims=3, min_side=0, max_side=4))
        extra[name] = draw(hnp.arrays(extra_dtype, shape, elements=finite))
    metadata = draw(
        st.dictionaries(
            st.text(max_size=8).filter(lambda key: key not in RESERVED_METADATA_KEYS),
            JSON_VALUES,
            max_size=5,
        )
    )
    return SimulationResult(
        t=np.cumsum(steps),
        q_cmd=array((n, nj)),
        q=array((n, nj)),
        tip_position=position,
        tip_position_cmd=position_cmd,
        tip_error=np.linalg.norm(position - position_cmd, axis=1),
        joint_torque=array((n, nj)),
        vehicle_pose=array((n, 6)),
        joint_names=tuple(f"joint_{i}" for i in range(nj)),
        extra=extra,
        metadata=metadata,
    )


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(simulation_results())
def test_random_results_round_trip(result):
    with tempfile.TemporaryDirectory() as folder:
        result.save(folder)
        loaded = SimulationResult.load(folder)
        assert folder_files(Path(folder)) == {data_file(Path(folder)).name, METADATA_FILE}
    assert_same_result(result, loaded)


# -- streamed writing ---------------------------------------------------------------------------


def _stream(folder: Path, fields: dict, extra: dict, blocks=(0, 7, 8, 25), metadata=None):
    """Write ``fields`` and ``extra`` into ``folder`` with a ResultWriter, in the blocks of
    rows starting at ``blocks``, and commit."""
    n = len(fields["t"])
    arrays = {name: fields[name] for name in ARRAY_FIELDS} | extra
    with ResultWriter(folder, n) as writer:
        for name, array in arrays.items():
            writer.declare(name, array.shape[1:])
        for lo, hi in zip(blocks, (*blocks[1:], n), strict=True):
            writer.write(lo, **{name: array[lo:hi] for name, array in arrays.items()})
        return writer.commit(fields["joint_names"], metadata or {})


def test_a_streamed_result_is_the_saved_one_byte_for_byte(tmp_path):
    """Rows written block by block give the result, and the very npz, that saving the
    whole result gives; the result's arrays are read-only maps of the committed file."""
    fields = make_fields()
    extra = {"coordinates": np.random.default_rng(2).standard_normal((40, 7))}
    held = SimulationResult(**fields, extra=extra, metadata=RICH_METADATA)
    streamed = _stream(tmp_path / "streamed", fields, extra, metadata=RICH_METADATA)
    assert_same_result(held, streamed)
    held.save(tmp_path / "saved")
    assert data_file(tmp_path / "streamed").name == data_file(tmp_path / "saved").name
    assert (
        data_file(tmp_path / "streamed").read_bytes() == data_file(tmp_path / "saved").read_bytes()
    )
    assert folder_files(tmp_path / "streamed") == {
        data_file(tmp_path / "streamed").name,
        METADATA_FILE,
    }
    assert_same_result(held, SimulationResult.load(tmp_path / "streamed"))
    for array in streamed.arrays().values():
        assert not array.flags.writeable
        base = array
        while not isinstance(base, np.memmap):
            base = base.base
        assert Path(base.filename) == data_file(tmp_path / "streamed").resolve()


def test_a_streamed_write_checks_its_rows_as_the_result_does(tmp_path):
    fields = make_fields(n=10)
    with ResultWriter(tmp_path / "r", 10) as writer:
        for name in ARRAY_FIELDS:
            writer.declare(name, fields[name].shape[1:])
        with pytest.raises(ResultsError, match="'t' is declared twice"):
            writer.declare("t")
        with pytest.raises(ResultsError, match="not an identifier"):
            writer.declare("not valid")
        with pytest.raises(ResultsError, match="reserved"):
            writer.declare("allow_pickle")
        with pytest.raises(ResultsError, match="'speed' was not declared"):
            writer.write(0, speed=np.zeros(3))
        with pytest.raises(ResultsError, match=r"tip_position_cmd.*in the same block"):
            writer.write(
                0, tip_error=fields["tip_error"][:3], tip_position=fields["tip_position"][:3]
            )
        with pytest.raises(ResultsError, match="expected \\|tip_position - tip_position_cmd\\|"):
            writer.write(
                0,
                tip_error=1e3 * fields["tip_error"][:3],
                tip_position=fields["tip_position"][:3],
                tip_position_cmd=fields["tip_position_cmd"][:3],
            )
        bad = fields["q"][:3].copy()
        bad[1, 2] = np.nan
        with pytest.raises(ResultsError, match=r"q \(rows from 0.*non-finite.*\(1, 2\)"):
            writer.write(0, q=bad)
        with pytest.raises(ResultsError, match="do not fit"):
            writer.write(0, q=fields["q"][:3, :2])
        with pytest.raises(ResultsError, match=r"differ in rows: \{'q': 3, 'q_cmd': 2\}"):
            writer.write(0, q=fields["q"][:3], q_cmd=fields["q_cmd"][:2])
        writer.write(0, t=fields["t"][:4])
        with pytest.raises(ResultsError, match="rows from 6, expected from 4"):
            writer.write(6, t=fields["t"][6:])
        with pytest.raises(ResultsError, match=r"got t\[5\] = .* after t\[4\]"):
            writer.write(4, t=np.array([fields["t"][4], fields["t"][4]]))
        with pytest.raises(ResultsError, match=r"got t\[4\] = 0.0 s after t\[3\]"):
            writer.write(4, t=np.zeros(6))
        with pytest.raises(ResultsError, match="do not fit"):
            writer.write(4, t=np.linspace(1.0, 2.0, 7))
        with pytest.raises(ResultsError, match="expected 10 rows of every array"):
            writer.commit(fields["joint_names"])
    with ResultWriter(tmp_path / "s", 10) as writer:
        writer.declare("t")
        with pytest.raises(ResultsError, match=r"the arrays .*'q_cmd'.* were not declared"):
            writer.commit(fields["joint_names"])
    with pytest.raises(ResultsError, match="at least one sample"):
        ResultWriter(tmp_path / "u", 0)


def test_an_uncommitted_writer_leaves_the_folder_as_it_was(tmp_path):
    """An error (or an interrupt) mid-run: no temporary file stays, the result already in
    the folder is still the one that loads, and a folder the writer made is gone."""
    old = make_result(metadata={"case": "old"})
    old.save(tmp_path / "r")
    before = folder_files(tmp_path / "r")
    fields = make_fields()
    for folder in (tmp_path / "r", tmp_path / "new" / "r"):
        with pytest.raises(KeyboardInterrupt), ResultWriter(folder, 40) as writer:
            writer.declare("t")
            writer.write(0, t=fields["t"][:10])
            raise KeyboardInterrupt
        with pytest.raises(ResultsError, match="already committed or closed"):
            writer.write(10, t=fields["t"][10:])
    assert folder_files(tmp_path / "r") == before
    assert_same_result(old, SimulationResult.load(tmp_path / "r"))
    assert not (tmp_path / "new" / "r").exists() and (tmp_path / "new").is_dir()
    streamed = _stream(tmp_path / "r", fields, {})  # a committed stream replaces it
    assert_same_result(streamed, SimulationResult.load(tmp_path / "r"))
    assert len(folder_files(tmp_path / "r")) == 2
