"""Nothing lost: a writer SIGKILLed mid-save leaves either a complete result or one that
load() refuses with a ResultsError — never a truncated or mixed result that loads; corrupted
and foreign results folders give a clear ResultsError.

(Complements tests/test_results.py, which interrupts saves from inside the process.)
"""

from __future__ import annotations

import json
import multiprocessing
import os
import random
import signal
import time
from pathlib import Path

import numpy as np
import pytest

from flexmm.results import (
    METADATA_FILE,
    RESULTS_FILE,
    ResultsError,
    SimulationResult,
    load_result,
)

N_SAMPLES = 150_000  # ≈ 30 MB of arrays: a save takes long enough to be killed inside it
JOINTS = ("joint1", "joint2", "joint3")


def big_result(iteration: int, n: int = N_SAMPLES) -> SimulationResult:
    """A large result whose every value follows from ``iteration`` (so a loaded result can be
    checked to be exactly one complete save)."""
    t = np.arange(n) * 1e-3 + iteration
    q_cmd = np.outer(np.sin(t), [1.0, 2.0, 3.0])
    tip_cmd = np.column_stack([np.cos(t), np.sin(t), np.full(n, 0.5)])
    tip = tip_cmd + 1e-3 * iteration
    coordinates = np.tile(t[:, None] * (iteration + 1), (1, 23))
    return SimulationResult(
        t=t,
        q_cmd=q_cmd,
        q=q_cmd + 1e-6,
        tip_position=tip,
        tip_position_cmd=tip_cmd,
        tip_error=np.linalg.norm(tip - tip_cmd, axis=1),
        joint_torque=q_cmd * 10.0,
        vehicle_pose=np.zeros((n, 6)) + iteration,
        joint_names=JOINTS,
        extra={"coordinates": coordinates},
        metadata={"case": "kill-test", "iteration": iteration},
    )


def _writer(folder: str, first: int, saves) -> None:  # runs in the forked child
    iteration = first
    while True:
        big_result(iteration).save(folder)
        with saves.get_lock():
            saves.value += 1
        iteration += 1


def _assert_complete(result: SimulationResult) -> int:
    iteration = result.metadata["iteration"]
    expected = big_result(iteration)
    for name, array in expected.arrays().items():
        assert np.array_equal(result.arrays()[name], array), (name, iteration)
    return iteration


@pytest.mark.skipif(os.name != "posix", reason="SIGKILL and fork are POSIX")
def test_a_writer_killed_mid_save_never_leaves_a_result_that_loads_wrong(tmp_path):
    """Eight rounds: a forked writer saves a 30 MB result over and over into one folder and is
    SIGKILLed at a random moment — during its first save (rounds 0-1: nothing complete yet)
    or during a later one (rounds 2-7: a previous complete result exists)."""
    context = multiprocessing.get_context("fork")
    rng = random.Random(7)  # reproducible delays
    loaded, refused = [], []
    for round_ in range(8):
        folder = tmp_path / f"round{round_ % 2}"  # odd/even rounds share folders with leftovers
        saves = context.Value("i", 0)
        process = context.Process(target=_writer, args=(str(folder), 100 * round_, saves))
        process.start()
        if round_ >= 2:
            deadline = time.monotonic() + 30
            while saves.value < 1 and time.monotonic() < deadline:
                time.sleep(0.005)
        time.sleep(rng.uniform(0.0, 0.3))  # a save takes ≈ 0.3 s
        os.kill(process.pid, signal.SIGKILL)
        process.join(10)
        assert process.exitcode == -signal.SIGKILL
        try:
            result = load_result(folder)
        except ResultsError as exc:
            refused.append(round_)
            assert str(folder) in str(exc)
        else:
            iteration = _assert_complete(result)
            loaded.append(iteration)
            if round_ >= 2:
                assert iteration >= 100 * round_  # the writer's own, not a stale one
        # stray temp files of the killed save are hidden and never taken for results
        for path in folder.iterdir() if folder.exists() else ():
            assert path.name in (RESULTS_FILE, METADATA_FILE) or (
                path.name.startswith(".") and path.name.endswith(".tmp")
            ), path.name
    assert len(loaded) >= 5, (loaded, refused)  # rounds 2-7 hold a complete result
    # a later save in the same folder works, loads, and clears the killed writers' temp files
    for folder in (tmp_path / "round0", tmp_path / "round1"):
        big_result(999, n=100).save(folder)
        assert load_result(folder).metadata["iteration"] == 999
        assert {p.name for p in folder.iterdir()} == {RESULTS_FILE, METADATA_FILE}


@pytest.mark.skipif(os.name != "posix", reason="process ids")
def test_a_live_writers_temp_file_is_not_removed(tmp_path):
    from flexmm.io import _temp_prefix

    big_result(1, n=100).save(tmp_path)
    mine = tmp_path / f"{_temp_prefix(RESULTS_FILE)}abc{'.tmp'}"
    parent = tmp_path / mine.name.replace(f".{os.getpid()}.", f".{os.getppid()}.")
    other_host = tmp_path / f".{RESULTS_FILE}.elsewhere.1.abc.tmp"
    for path in (mine, parent, other_host):
        path.write_bytes(b"partial")
    big_result(2, n=100).save(tmp_path)
    assert mine.exists() and parent.exists() and other_host.exists()


# -- corrupted and foreign folders ------------------------------------------------------------


@pytest.fixture()
def saved(tmp_path):
    big_result(3, n=2000).save(tmp_path)
    return tmp_path


@pytest.mark.parametrize("fraction", [0.0, 0.1, 0.5, 0.9, 0.999])
def test_a_truncated_npz_is_refused(saved, fraction):
    path = saved / RESULTS_FILE
    data = path.read_bytes()
    path.write_bytes(data[: int(len(data) * fraction)])
    with pytest.raises(ResultsError, match=str(saved)):
        load_result(saved)


@pytest.mark.parametrize("fraction", [0.0, 0.3, 0.6, 0.99])
def test_a_truncated_metadata_file_is_refused(saved, fraction):
    path = saved / METADATA_FILE
    text = path.read_bytes()
    path.write_bytes(text[: int(len(text) * fraction)])
    with pytest.raises(ResultsError, match=r"not valid JSON|not flexmm results"):
        load_result(saved)


@pytest.mark.parametrize("offset", [100, 5_000, -100])
def test_a_flipped_bit_in_the_npz_is_refused(saved, offset):
    path = saved / RESULTS_FILE
    data = bytearray(path.read_bytes())
    data[offset] ^= 0x01
    path.write_bytes(bytes(data))
    with pytest.raises(ResultsError, match="sha256"):
        load_result(saved)


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("[" * 100_000 + "]" * 100_000, "nested too deeply"),  # was RecursionError
        ('{"format": "flexmm-results", "format_version": 1, "npz_sha256": 5}', "npz_sha256"),
        ("\xff\xfe", "not valid JSON"),
        ("null", "not flexmm results metadata"),
        ('{"format": "flexmm-results", "format_version": "1"}', "format_version"),
    ],
    ids=["deep", "hash-type", "bytes", "null", "version-type"],
)
def test_malformed_metadata_is_refused(saved, text, expected):
    (saved / METADATA_FILE).write_text(text, encoding="latin-1")
    with pytest.raises(ResultsError, match=expected):
        load_result(saved)


def _recommit(folder: Path, **changes) -> None:
    """Rewrite metadata.json with ``changes`` and the npz's true hash: a foreign but
    self-consistent folder."""
    import hashlib

    path = folder / METADATA_FILE
    document = json.loads(path.read_text())
    document.update(changes)
    document["npz_sha256"] = hashlib.sha256((folder / RESULTS_FILE).read_bytes()).hexdigest()
    path.write_text(json.dumps(document))


def test_a_foreign_npz_with_a_matching_hash_is_refused(saved):
    np.savez(saved / RESULTS_FILE, weights=np.ones(3))
    _recommit(saved)
    with pytest.raises(ResultsError, match="lacks the arrays"):
        load_result(saved)


def test_a_pickled_array_is_never_unpickled(saved):
    with np.load(saved / RESULTS_FILE) as archive:
        arrays = {name: archive[name] for name in archive.files}
    evil = np.empty(1, dtype=object)
    evil[0] = {"payload": 1}  # unpickling runs code; load must refuse, not unpickle
    np.savez(saved / RESULTS_FILE, evil=evil, **arrays)
    _recommit(saved, extra_arrays=["coordinates", "evil"])
    with pytest.raises(ResultsError, match="corrupt or unreadable"):
        load_result(saved)


def test_metadata_with_nan_is_refused(saved):
    path = saved / METADATA_FILE
    path.write_text(path.read_text().replace('"iteration": 3', '"iteration": NaN'))
    with pytest.raises(ResultsError, match="non-finite"):
        load_result(saved)


def test_inconsistent_stored_arrays_are_refused(saved):
    with np.load(saved / RESULTS_FILE) as archive:
        arrays = {name: archive[name] for name in archive.files}
    arrays["tip_error"] = arrays["tip_error"] * 1e3  # an error stored in mm
    np.savez(saved / RESULTS_FILE, **arrays)
    _recommit(saved)
    with pytest.raises(ResultsError, match="stored result is invalid"):
        load_result(saved)


def test_a_results_path_that_is_a_file_is_refused(tmp_path):
    path = tmp_path / "file"
    path.write_text("x")
    with pytest.raises(ResultsError, match="does not exist"):
        load_result(path)
