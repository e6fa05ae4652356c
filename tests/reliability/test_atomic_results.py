"""Nothing lost: a writer SIGKILLed at any moment of a save into a folder that holds a
result leaves the old result or the new one loadable, never neither and never a mixed one;
corrupted and foreign results folders give a clear ResultsError.

(Complements tests/test_results.py, which interrupts saves from inside the process.)
"""

from __future__ import annotations

import multiprocessing
import os
import random
import signal
import time
from pathlib import Path

import numpy as np
import pytest

from flexmm.results import (
    DATA_FILE_PATTERN,
    METADATA_FILE,
    RESULTS_FILE,
    ResultsError,
    ResultWriter,
    SimulationResult,
    data_file,
    load_result,
)

N_SAMPLES = 40_000  # ≈ 9 MB of arrays: a save spans many scheduler slices, so kills land inside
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


def _streamed_save(result: SimulationResult, folder: str) -> None:
    """``result`` written into ``folder`` as a run writes it (`ResultWriter`), a block of
    rows at a time."""
    arrays = result.arrays()
    with ResultWriter(folder, result.n_samples) as writer:
        for name, array in arrays.items():
            writer.declare(name, array.shape[1:])
        for lo in range(0, result.n_samples, 4096):
            writer.write(lo, **{name: array[lo : lo + 4096] for name, array in arrays.items()})
        writer.commit(result.joint_names, result.metadata_dict())


def _writer(folder: str, first: int, saves, streamed: bool = False) -> None:  # forked child
    iteration = first
    while True:
        if streamed:
            _streamed_save(big_result(iteration), folder)
        else:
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


def _burn(stop) -> None:  # runs in a forked child: one CPU-bound process
    x = 0
    while not stop.is_set():
        x = (x * 31 + 7) % 1_000_003


@pytest.mark.skipif(os.name != "posix", reason="SIGKILL and fork are POSIX")
@pytest.mark.parametrize("streamed", [False, True], ids=["save", "streamed"])
def test_a_writer_killed_at_any_moment_after_its_first_save_leaves_a_result(tmp_path, streamed):
    """Twenty rounds, with two CPU-bound processes loading the machine: a forked writer saves
    a 9 MB result over and over into one folder (whole, or streamed block by block as a run
    writes it) and is SIGKILLed at a random moment after its first complete save. Every
    round must load, and what loads is exactly one complete save of this writer's. Whether
    a kill lands inside a rename window does not depend on the machine's speed: there is
    one commit point."""
    context = multiprocessing.get_context("fork")
    stop = context.Event()
    burners = [context.Process(target=_burn, args=(stop,)) for _ in range(2)]
    for burner in burners:
        burner.start()
    rng = random.Random(7)  # reproducible delays
    try:
        for round_ in range(20):
            folder = tmp_path / f"round{round_ % 2}"  # folders shared with killed leftovers
            saves = context.Value("i", 0)
            process = context.Process(
                target=_writer, args=(str(folder), 100 * round_, saves, streamed)
            )
            process.start()
            deadline = time.monotonic() + 60
            while saves.value < 1 and time.monotonic() < deadline:
                time.sleep(0.002)
            assert saves.value >= 1, "the writer never finished a save"
            time.sleep(rng.uniform(0.0, 0.2))
            os.kill(process.pid, signal.SIGKILL)
            process.join(10)
            assert process.exitcode == -signal.SIGKILL
            iteration = _assert_complete(load_result(folder))
            assert iteration >= 100 * round_  # the writer's own, not a stale one
            # leftovers of the killed save are hidden temporaries or uncommitted data files
            for path in folder.iterdir():
                assert (
                    path.name == METADATA_FILE
                    or DATA_FILE_PATTERN.fullmatch(path.name)
                    or (path.name.startswith(".") and path.name.endswith(".tmp"))
                ), path.name
    finally:
        stop.set()
        for burner in burners:
            burner.join(10)
    # a later save in the same folder works, loads, and clears the killed writers' leftovers
    for folder in (tmp_path / "round0", tmp_path / "round1"):
        big_result(999, n=100).save(folder)
        assert load_result(folder).metadata["iteration"] == 999
        assert {p.name for p in folder.iterdir()} == {data_file(folder).name, METADATA_FILE}


@pytest.mark.skipif(os.name != "posix", reason="SIGKILL and fork are POSIX")
def test_a_writer_killed_during_its_first_save_leaves_nothing_that_loads_wrong(tmp_path):
    """Before any save completed there is nothing to load: load() refuses, naming the folder;
    it never returns a partial result."""
    context = multiprocessing.get_context("fork")
    rng = random.Random(11)
    for round_ in range(4):
        folder = tmp_path / f"first{round_}"
        saves = context.Value("i", 0)
        process = context.Process(target=_writer, args=(str(folder), round_, saves))
        process.start()
        time.sleep(rng.uniform(0.0, 0.05))
        os.kill(process.pid, signal.SIGKILL)
        process.join(10)
        try:
            result = load_result(folder)
        except ResultsError as exc:
            assert str(folder) in str(exc)
        else:
            _assert_complete(result)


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


def _npz(folder: Path) -> Path:
    return data_file(folder)


@pytest.mark.parametrize("fraction", [0.0, 0.1, 0.5, 0.9, 0.999])
def test_a_truncated_npz_is_refused(saved, fraction):
    path = _npz(saved)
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
    path = _npz(saved)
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


def test_a_foreign_npz_with_a_matching_hash_is_refused(saved, commit_by_hand):
    commit_by_hand(saved, {"weights": np.ones(3)})
    with pytest.raises(ResultsError, match="lacks the arrays"):
        load_result(saved)


def test_a_pickled_array_is_never_unpickled(saved, commit_by_hand):
    with np.load(_npz(saved)) as archive:
        arrays = {name: archive[name] for name in archive.files}
    evil = np.empty(1, dtype=object)
    evil[0] = {"payload": 1}  # unpickling runs code; load must refuse, not unpickle
    commit_by_hand(saved, {"evil": evil, **arrays}, extra_arrays=["coordinates", "evil"])
    with pytest.raises(ResultsError, match="corrupt or unreadable"):
        load_result(saved)


def test_metadata_with_nan_is_refused(saved):
    path = saved / METADATA_FILE
    path.write_text(path.read_text().replace('"iteration": 3', '"iteration": NaN'))
    with pytest.raises(ResultsError, match="non-finite"):
        load_result(saved)


def test_inconsistent_stored_arrays_are_refused(saved, commit_by_hand):
    with np.load(_npz(saved)) as archive:
        arrays = {name: archive[name] for name in archive.files}
    arrays["tip_error"] = arrays["tip_error"] * 1e3  # an error stored in mm
    commit_by_hand(saved, arrays)
    with pytest.raises(ResultsError, match="stored result is invalid"):
        load_result(saved)


def test_a_results_path_that_is_a_file_is_refused(tmp_path):
    path = tmp_path / "file"
    path.write_text("x")
    with pytest.raises(ResultsError, match="does not exist"):
        load_result(path)
