"""Outputs of one simulation: a validated, immutable container and its on-disk format.

A results folder holds two files:

- ``results-<hash>.npz``: every array under its own name (``np.savez``, uncompressed), named
  by the first 16 hex digits of its sha256;
- ``metadata.json``: the run's inputs (case, spec, step size, versions...), plus
  ``format``, ``format_version``, ``joint_names``, ``extra_arrays``, ``npz_file`` and
  ``npz_sha256``.

A save has one commit point, the rename of ``metadata.json``: the new npz goes in under its
own content-addressed name first (it never replaces the npz the old metadata names), then
``metadata.json`` is renamed onto its name, then the old npz is deleted. A kill at any moment
leaves the old result or the new one loadable, never neither; a killed save's leftovers go at
the next save. Folders of format version 1 (``results.npz``) still load.

A run's metadata records the sha256 of its sidecar and URDF (``spec_sha256``, ``urdf_sha256``);
:func:`check_inputs` compares them with the files as they are now and warns
(:class:`~flexmm.errors.FlexmmWarning`) when a result was made from different inputs.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
import os
import re
import shutil
import struct
import warnings
import zipfile
from collections.abc import Iterator, Mapping, Sequence
from contextvars import ContextVar
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import IO, Any

import numpy as np

from flexmm.errors import FlexmmError, FlexmmWarning
from flexmm.io import (
    fsync_directory,
    open_temporary,
    remove_stale_temporaries,
    write_temporary,
)

__all__ = [
    "ARRAY_FIELDS",
    "DATA_FILE_PATTERN",
    "FORMAT",
    "FORMAT_VERSION",
    "METADATA_FILE",
    "RESERVED_METADATA_KEYS",
    "RESULTS_FILE",
    "ResultWriter",
    "ResultsError",
    "SimulationResult",
    "check_inputs",
    "data_file",
    "load_result",
]

FORMAT = "flexmm-results"
FORMAT_VERSION = 2
#: The data file of a format-version-1 folder (read, never written).
RESULTS_FILE = "results.npz"
METADATA_FILE = "metadata.json"
#: Names of data files: ``results-<16 hex digits of the npz's sha256>.npz``.
DATA_FILE_PATTERN = re.compile(r"results-[0-9a-f]{16}\.npz")

#: Names of the fixed arrays, in the order they are stored; also their names in results.npz.
ARRAY_FIELDS = (
    "t",
    "q_cmd",
    "q",
    "tip_position",
    "tip_position_cmd",
    "tip_error",
    "joint_torque",
    "vehicle_pose",
)

#: Keys that :meth:`SimulationResult.save` writes into metadata.json itself.
RESERVED_METADATA_KEYS = frozenset(
    {"format", "format_version", "joint_names", "extra_arrays", "npz_file", "npz_sha256"}
)

# Extra names become npz member names and np.savez keyword arguments, hence identifiers only,
# and never one of np.savez's own parameter names.
_EXTRA_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
_SAVEZ_PARAMETERS = frozenset({"file", "args", "kwds", "allow_pickle"})
_HASH_CHUNK = 1 << 20
# rows checked at a time by the validation, so that it needs no temporaries of the whole history
_CHECK_ROWS = 1 << 16
# set by `SimulationResult._adopt`: the arrays are taken over, not copied
_ADOPTING: ContextVar[bool] = ContextVar("flexmm_results_adopting", default=False)
# set by `ResultWriter`: memory-mapped arrays it checked as they were written (not read again)
_STREAMED: ContextVar[bool] = ContextVar("flexmm_results_streamed", default=False)
# zip member dates of a streamed npz: fixed, so that its bytes depend on the arrays only
_MEMBER_DATE = (1980, 1, 1, 0, 0, 0)


class ResultsError(FlexmmError, ValueError):
    """A simulation result, or a results folder, is malformed; the message says where and why."""


@dataclass(frozen=True, eq=False, repr=False, kw_only=True)
class SimulationResult:
    """Outputs of one simulation, sampled at times ``t``; all arrays are read-only copies
    (or, for a run streamed to a folder by `ResultWriter`, read-only maps of its npz).

    ``n`` is the number of samples, ``nj = len(joint_names)`` the number of actuated joints.

    Attributes:
        t: (n,) time, s, strictly increasing.
        q_cmd: (n, nj) commanded joint values, rad (m for a prismatic joint).
        q: (n, nj) actual joint values, rad (m for a prismatic joint); a continuous joint's
            angle is unwrapped along the command (it may leave (−π, π]).
        tip_position: (n, 3) actual payload point, world frame, metres.
        tip_position_cmd: (n, 3) commanded payload point (rigid forward kinematics of ``q_cmd``,
            vehicle at its initial static equilibrium), world frame, metres.
        tip_error: (n,) ``|tip_position - tip_position_cmd|``, metres.
        joint_torque: (n, nj) actuator torques, N·m (forces, N, for a prismatic joint;
            ``metadata["prismatic_joints"]`` names them).
        vehicle_pose: (n, 6) x, y, z in metres, then small rotations about X, Y, Z in rad,
            relative to the vehicle's unloaded reference pose.
        joint_names: names of the nj joints, in column order.
        extra: further named arrays (e.g. ``tip_error_vehicle_frame``, ``coordinates``), each
            saved under its own name; names are identifiers and must not clash with
            :data:`ARRAY_FIELDS`.
        metadata: JSON-serialisable description of every input (case, spec, step size, model
            file, versions...). Stored deep-frozen (mappings read-only, lists as tuples);
            :meth:`metadata_dict` gives a plain copy.
    """

    t: np.ndarray
    q_cmd: np.ndarray
    q: np.ndarray
    tip_position: np.ndarray
    tip_position_cmd: np.ndarray
    tip_error: np.ndarray
    joint_torque: np.ndarray
    vehicle_pose: np.ndarray
    joint_names: tuple[str, ...]
    extra: Mapping[str, np.ndarray] = field(default_factory=dict)
    metadata: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        joint_names = _validated_joint_names(self.joint_names)
        t = _float_array("t", self.t)
        if t.ndim != 1 or t.shape[0] < 1:
            raise ResultsError(
                f"SimulationResult.t: expected shape (n,) with n >= 1, got {t.shape}"
            )
        n, nj = t.shape[0], len(joint_names)
        expected = {
            "t": ((n,), "(n,)"),
            "q_cmd": ((n, nj), "(n, nj)"),
            "q": ((n, nj), "(n, nj)"),
            "tip_position": ((n, 3), "(n, 3)"),
            "tip_position_cmd": ((n, 3), "(n, 3)"),
            "tip_error": ((n,), "(n,)"),
            "joint_torque": ((n, nj), "(n, nj)"),
            "vehicle_pose": ((n, 6), "(n, 6)"),
        }
        arrays = {}
        for name in ARRAY_FIELDS:
            array = t if name == "t" else _float_array(name, getattr(self, name))
            shape, symbolic = expected[name]
            if array.shape != shape:
                raise ResultsError(
                    f"SimulationResult.{name}: expected shape {symbolic} = {shape} "
                    f"(n = {n} samples, nj = {nj} joints), got {array.shape}"
                )
            if not _STREAMED.get():
                _check_finite(f"SimulationResult.{name}", array)
            arrays[name] = array
        if not _STREAMED.get():
            _check_increasing(arrays["t"])
            _check_tip_error(
                arrays["tip_position"], arrays["tip_position_cmd"], arrays["tip_error"]
            )

        for name, array in arrays.items():
            object.__setattr__(self, name, _read_only(array))
        object.__setattr__(self, "joint_names", joint_names)
        object.__setattr__(self, "extra", _validated_extra(self.extra))
        object.__setattr__(self, "metadata", _frozen_metadata(self.metadata))

    @classmethod
    def _adopt(cls, **fields: Any) -> SimulationResult:
        """A result that takes over the arrays it is given instead of copying them (for the
        engine's freshly allocated outputs: a long run's history is not held twice).

        Validated as by the constructor; each array, and every array it is a view of, is
        marked read-only and the result holds views of them. The caller must hold no other
        writeable view of these arrays (the result's immutability rests on it), hence
        private: the public constructor copies.
        """
        token = _ADOPTING.set(True)
        try:
            return cls(**fields)
        finally:
            _ADOPTING.reset(token)

    # -- sizes and summaries -------------------------------------------------------------------

    @property
    def n_samples(self) -> int:
        """Number of time samples n."""
        return int(self.t.shape[0])

    @property
    def n_joints(self) -> int:
        """Number of actuated joints nj."""
        return len(self.joint_names)

    @property
    def duration(self) -> float:
        """Simulated time span ``t[-1] - t[0]``, s."""
        return float(self.t[-1] - self.t[0])

    @property
    def max_tip_error(self) -> float:
        """Largest tip error over the run, metres."""
        return float(np.max(self.tip_error))

    @property
    def time_of_max_tip_error(self) -> float:
        """Time at which the tip error is largest (first occurrence), s."""
        return float(self.t[int(np.argmax(self.tip_error))])

    @property
    def final_tip_error(self) -> float:
        """Tip error at the last sample, metres."""
        return float(self.tip_error[-1])

    @property
    def rms_tip_error(self) -> float:
        """Time-weighted (trapezoidal) RMS tip error, metres; the single value if n == 1."""
        error = self.tip_error.astype(np.float64)
        if self.n_samples == 1:
            return float(error[0])
        # Weighting by time keeps the value independent of a variable step size; the
        # trapezoid rule is spelled out because np.trapz/np.trapezoid differ across numpy 1/2.
        square = error**2
        steps = np.diff(self.t.astype(np.float64))
        mean_square = np.sum(0.5 * (square[1:] + square[:-1]) * steps) / np.sum(steps)
        return float(math.sqrt(mean_square))

    @property
    def peak_joint_torque(self) -> np.ndarray:
        """(nj,) largest |actuator torque| per joint, N·m."""
        return np.max(np.abs(self.joint_torque), axis=0)

    @property
    def vehicle_translation_peak(self) -> np.ndarray:
        """(3,) largest |x|, |y|, |z| of the vehicle from its unloaded reference pose, metres."""
        return np.max(np.abs(self.vehicle_pose[:, :3]), axis=0)

    @property
    def vehicle_translation_range(self) -> np.ndarray:
        """(3,) max - min of the vehicle's x, y, z over the run, metres."""
        translation = self.vehicle_pose[:, :3]
        return np.max(translation, axis=0) - np.min(translation, axis=0)

    @property
    def vehicle_rotation_peak(self) -> np.ndarray:
        """(3,) largest |rotation| of the vehicle about X, Y, Z, rad."""
        return np.max(np.abs(self.vehicle_pose[:, 3:]), axis=0)

    def summary(self) -> dict[str, float | int]:
        """Scalar summary for tables and JSON; each key ends with its unit."""
        summary: dict[str, float | int] = {
            "n_samples": self.n_samples,
            "duration_s": self.duration,
            "max_tip_error_m": self.max_tip_error,
            "time_of_max_tip_error_s": self.time_of_max_tip_error,
            "final_tip_error_m": self.final_tip_error,
            "rms_tip_error_m": self.rms_tip_error,
        }
        for name, torque in zip(self.joint_names, self.peak_joint_torque, strict=True):
            summary[f"peak_joint_torque_{name}_Nm"] = float(torque)
        for axis, peak, span in zip(
            "xyz", self.vehicle_translation_peak, self.vehicle_translation_range, strict=True
        ):
            summary[f"vehicle_translation_peak_{axis}_m"] = float(peak)
            summary[f"vehicle_translation_range_{axis}_m"] = float(span)
        for axis, peak in zip("xyz", self.vehicle_rotation_peak, strict=True):
            summary[f"vehicle_rotation_peak_{axis}_rad"] = float(peak)
        return summary

    def metadata_dict(self) -> dict[str, Any]:
        """A fresh, mutable, JSON-ready copy of :attr:`metadata` (dicts and lists)."""
        return _thawed(self.metadata)

    def arrays(self) -> dict[str, np.ndarray]:
        """Every array by its results.npz name: the fixed fields, then the extras."""
        named = {name: getattr(self, name) for name in ARRAY_FIELDS}
        named.update(self.extra)
        return named

    def __repr__(self) -> str:
        return (
            f"SimulationResult(n_samples={self.n_samples}, joint_names={self.joint_names!r}, "
            f"t=[{self.t[0]:.6g}, {self.t[-1]:.6g}] s, max_tip_error={self.max_tip_error:.6g} m, "
            f"extra={list(self.extra)!r})"
        )

    # -- storage -------------------------------------------------------------------------------

    def save(self, folder: str | os.PathLike[str]) -> Path:
        """Write the arrays and metadata.json into ``folder`` (created if needed) with one
        commit point (module docstring); returns the folder as a Path.

        Order: the npz to a temporary file, renamed to ``results-<hash>.npz``; the metadata
        to a temporary file, renamed onto ``metadata.json`` (the commit); then the data files
        the new metadata does not name are deleted. Temporary files are fsync'ed before each
        rename, and the folder after it.
        """
        folder = _results_folder(Path(folder))
        arrays: dict[str, Any] = self.arrays()  # (Any: savez's own keywords are not arrays)
        npz_temp = write_temporary(folder / RESULTS_FILE, lambda stream: np.savez(stream, **arrays))
        _commit(folder, npz_temp, self._document())
        return folder

    def _document(self) -> dict[str, Any]:
        """metadata.json's content but for the data file's name and hash."""
        document = self.metadata_dict()
        document.update(
            format=FORMAT,
            format_version=FORMAT_VERSION,
            joint_names=list(self.joint_names),
            extra_arrays=list(self.extra),
        )
        return document

    @classmethod
    def load(
        cls, folder: str | os.PathLike[str], *, warn_if_inputs_changed: bool = False
    ) -> SimulationResult:
        """Read a folder written by :meth:`save`; raise ResultsError naming the problem.

        With ``warn_if_inputs_changed``, :func:`check_inputs` then warns if the sidecar or
        URDF the result was made from has changed (or gone) since.
        """
        result = cls._load(Path(folder))
        if warn_if_inputs_changed:
            check_inputs(result)
        return result

    @classmethod
    def _load(cls, folder: Path) -> SimulationResult:
        if not folder.is_dir():
            raise ResultsError(f"{folder}: results folder does not exist (or is not a folder)")
        document = _read_metadata(folder)
        joint_names, extra_names = _stored_names(folder, document)

        npz_path = folder / _data_file_name(folder, document)
        data = npz_path.name
        if not npz_path.is_file():
            raise ResultsError(f"{folder}: {data} is missing although {METADATA_FILE} is present")
        try:
            npz_hash = _sha256_of_file(npz_path)
        except OSError as exc:
            raise ResultsError(f"{folder}: cannot read {data}: {exc}") from exc
        if npz_hash != document["npz_sha256"]:
            if not zipfile.is_zipfile(npz_path):
                raise ResultsError(
                    f"{folder}: {data} is corrupt or truncated "
                    f"(not a valid npz, and its sha256 differs from {METADATA_FILE})"
                )
            raise ResultsError(
                f"{folder}: {data} does not belong to {METADATA_FILE} (sha256 mismatch); "
                "it was replaced or modified after the save"
            )
        arrays = _read_npz(folder, npz_path, (*ARRAY_FIELDS, *extra_names))

        metadata = {k: v for k, v in document.items() if k not in RESERVED_METADATA_KEYS}
        try:
            return cls(
                **{name: arrays[name] for name in ARRAY_FIELDS},
                joint_names=tuple(joint_names),
                extra={name: arrays[name] for name in extra_names},
                metadata=metadata,
            )
        except ResultsError as exc:
            raise ResultsError(f"{folder}: stored result is invalid: {exc}") from exc


class ResultWriter:
    """A results folder written as a run goes: memory that does not grow with its length.

    `declare` names each array and the shape of its rows; `write` appends a block of
    samples' rows to several arrays, checked as `SimulationResult` checks them (finite
    values, increasing times, ``tip_error`` = |tip_position − tip_position_cmd| within the
    block); `commit` writes the npz and ``metadata.json`` with the one commit point of
    `SimulationResult.save` and returns the result, its arrays memory-mapped from the
    committed npz (read-only; the pages a reader touches are the file's). Until the commit
    the rows go to one temporary .npy file per array in the folder; a writer closed without
    a commit (an error, an interrupt: use it as a context manager) deletes them and leaves
    the folder as it was, a result already in it loadable.

    The npz is the one `SimulationResult.save` writes (np.savez's layout: uncompressed
    members ``<name>.npy``), its members' dates fixed so that the same arrays give the same
    bytes and hence the same data-file name.
    """

    def __init__(self, folder: str | os.PathLike[str], samples: int):
        if int(samples) < 1:
            raise ResultsError(f"ResultWriter: expected at least one sample, got {samples}")
        folder = Path(folder)
        self._created = not folder.exists()
        self.folder = _results_folder(folder)
        self.samples = int(samples)
        self._files: dict[str, _RowFile] = {}
        self._last_time: float | None = None
        self._closed = False
        self._committed = False

    def __enter__(self) -> ResultWriter:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    def declare(self, name: str, row_shape: tuple[int, ...] = ()) -> None:
        """An array of ``samples`` rows of shape ``row_shape`` (float64): a field of
        `SimulationResult` (`ARRAY_FIELDS`) or an extra array (an identifier)."""
        self._check_open()
        if name not in ARRAY_FIELDS and not _EXTRA_NAME.fullmatch(name):
            raise ResultsError(f"ResultWriter: name {name!r} is not an identifier")
        if name in _SAVEZ_PARAMETERS:
            raise ResultsError(f"ResultWriter: name {name!r} is reserved")
        if name in self._files:
            raise ResultsError(f"ResultWriter: array {name!r} is declared twice")
        shape = (self.samples, *(int(size) for size in row_shape))
        self._files[name] = _RowFile.create(self.folder, name, shape)

    def write(self, start: int, **rows: np.ndarray) -> None:
        """Rows start .. start + k − 1 of each named array (k the same for all), each array's
        rows written in order; all of them checked before any is written."""
        self._check_open()
        checked = []
        for name, value in rows.items():
            file = self._files.get(name)
            if file is None:
                raise ResultsError(f"ResultWriter.write: array {name!r} was not declared")
            checked.append((file, file.checked(name, start, value)))
        counts = {name: len(values) for name, (_, values) in zip(rows, checked, strict=True)}
        if len(set(counts.values())) > 1:
            raise ResultsError(f"ResultWriter.write: a block's arrays differ in rows: {counts}")
        if "tip_error" in rows:
            missing = {"tip_position", "tip_position_cmd"}.difference(rows)
            if missing:
                raise ResultsError(
                    f"ResultWriter.write: tip_error needs {sorted(missing)} in the same block"
                )
            _check_tip_error(rows["tip_position"], rows["tip_position_cmd"], rows["tip_error"])
        times = np.asarray(rows.get("t", ()), dtype=np.float64)
        if self._last_time is None:
            _check_increasing(times, "ResultWriter.write: t", start)
        else:  # from the last time written on
            _check_increasing(np.r_[self._last_time, times], "ResultWriter.write: t", start - 1)
        for file, values in checked:
            file.append(values)
        if len(times):
            self._last_time = float(times[-1])

    def hold(self, name: str, values: np.ndarray) -> None:
        """An array known whole: declared and written at once."""
        values = np.asarray(values)
        self.declare(name, values.shape[1:])
        self.write(0, **{name: values})

    def read(self, name: str) -> np.ndarray:
        """The rows of ``name`` written so far, memory-mapped read-only."""
        self._check_open()
        if name not in self._files:
            raise ResultsError(f"ResultWriter.read: array {name!r} was not declared")
        return self._files[name].mapped()

    def commit(
        self, joint_names: Sequence[str], metadata: Mapping[str, Any] | None = None
    ) -> SimulationResult:
        """Write the npz and metadata.json (`SimulationResult.save`'s commit) and return the
        result read from them, memory-mapped; the writer is closed."""
        self._check_open()
        missing = [name for name in ARRAY_FIELDS if name not in self._files]
        if missing:
            raise ResultsError(f"ResultWriter.commit: the arrays {missing} were not declared")
        short = {n: f.rows for n, f in self._files.items() if f.rows != self.samples}
        if short:
            raise ResultsError(
                f"ResultWriter.commit: expected {self.samples} rows of every array, got {short}"
            )
        names = [*ARRAY_FIELDS, *(name for name in self._files if name not in ARRAY_FIELDS)]
        extra_names = names[len(ARRAY_FIELDS) :]
        # the result's own checks of names, shapes and metadata, before anything is committed
        with _streamed():
            arrays = {name: self._files[name].mapped() for name in names}
            draft = SimulationResult(
                **{name: arrays[name] for name in ARRAY_FIELDS},
                joint_names=tuple(joint_names),
                extra={name: arrays[name] for name in extra_names},
                metadata=dict(metadata or {}),
            )
        del arrays
        for file in self._files.values():
            file.finish()

        def copy_members(stream: IO[bytes]) -> None:
            with zipfile.ZipFile(stream, "w", zipfile.ZIP_STORED, allowZip64=True) as archive:
                for name in names:
                    member = zipfile.ZipInfo(f"{name}.npy", date_time=_MEMBER_DATE)
                    with (
                        archive.open(member, "w", force_zip64=True) as target,
                        self._files[name].path.open("rb") as source,
                    ):
                        shutil.copyfileobj(source, target, _HASH_CHUNK)

        npz_temp = write_temporary(self.folder / RESULTS_FILE, copy_members)
        data = _commit(self.folder, npz_temp, draft._document())
        self._committed = True
        self.close()
        mapped = _mapped_npz(data)
        with _streamed():
            return SimulationResult(
                **{name: mapped[name] for name in ARRAY_FIELDS},
                joint_names=draft.joint_names,
                extra={name: mapped[name] for name in extra_names},
                metadata=draft.metadata_dict(),
            )

    def close(self) -> None:
        """Delete the temporary files (a committed writer has none left)."""
        if self._closed:
            return
        self._closed = True
        for file in self._files.values():
            file.discard()
        if self._created and not self._committed:
            with contextlib.suppress(OSError):  # only if empty: nothing of anyone else's
                self.folder.rmdir()

    def _check_open(self) -> None:
        if self._closed:
            raise ResultsError(f"ResultWriter for {self.folder}: already committed or closed")


@dataclass
class _RowFile:
    """One array's rows in a temporary .npy file: the header for its final shape, then the
    rows appended in order."""

    path: Path
    stream: IO[bytes] | None
    shape: tuple[int, ...]
    header: int
    rows: int = 0

    @classmethod
    def create(cls, folder: Path, name: str, shape: tuple[int, ...]) -> _RowFile:
        temp, stream = open_temporary(folder / f"{name}.npy")
        try:
            header = {"descr": "<f8", "fortran_order": False, "shape": shape}
            np.lib.format.write_array_header_1_0(stream, header)
        except BaseException:
            stream.close()
            temp.unlink(missing_ok=True)
            raise
        return cls(temp, stream, shape, stream.tell())

    def checked(self, name: str, start: int, value: np.ndarray) -> np.ndarray:
        """``value`` as the rows from ``start``, float64, C order; checked to follow the
        rows written, to fit the shape and to be finite."""
        rows = np.ascontiguousarray(value, dtype="<f8")
        if start != self.rows:
            raise ResultsError(
                f"ResultWriter.write: {name}: rows from {start}, expected from {self.rows}"
            )
        if rows.shape[1:] != self.shape[1:] or self.rows + len(rows) > self.shape[0]:
            raise ResultsError(
                f"ResultWriter.write: {name}: rows of shape {rows.shape} at {start} do not "
                f"fit {self.shape}"
            )
        _check_finite(f"ResultWriter.write: {name} (rows from {start})", rows)
        return rows

    def append(self, rows: np.ndarray) -> None:
        assert self.stream is not None
        self.stream.write(rows.data)
        self.rows += len(rows)

    def mapped(self) -> np.ndarray:
        shape = (self.rows, *self.shape[1:])
        if self.stream is not None:
            self.stream.flush()
        if self.rows == 0 or 0 in shape:
            return np.zeros(shape)
        return np.memmap(self.path, dtype="<f8", mode="r", offset=self.header, shape=shape)

    def finish(self) -> None:
        if self.stream is not None:
            self.stream.close()
            self.stream = None

    def discard(self) -> None:
        self.finish()
        self.path.unlink(missing_ok=True)


def _mapped_npz(path: Path) -> dict[str, np.ndarray]:
    """The members of an uncompressed npz as read-only memory maps (np.load reads an npz's
    members into memory): each member's data starts after its zip local header (30 bytes,
    the name and the extra field) and its .npy header."""
    arrays = {}
    with zipfile.ZipFile(path) as archive, path.open("rb") as stream:
        for member in archive.infolist():
            if member.compress_type != zipfile.ZIP_STORED:
                raise ResultsError(f"{path}: member {member.filename} is compressed")
            stream.seek(member.header_offset + 26)
            name_size, extra_size = struct.unpack("<HH", stream.read(4))
            stream.seek(member.header_offset + 30 + name_size + extra_size)
            version = np.lib.format.read_magic(stream)
            read_header = (
                np.lib.format.read_array_header_1_0
                if version == (1, 0)
                else np.lib.format.read_array_header_2_0
            )
            shape, fortran, dtype = read_header(stream)
            name = member.filename.removesuffix(".npy")
            if 0 in shape:
                arrays[name] = np.zeros(shape, dtype)
            else:
                arrays[name] = np.memmap(
                    path,
                    dtype=dtype,
                    mode="r",
                    offset=stream.tell(),
                    shape=shape,
                    order="F" if fortran else "C",
                )
    return arrays


def _results_folder(folder: Path) -> Path:
    """``folder`` created if needed, a killed save's leftovers removed."""
    if folder.exists() and not folder.is_dir():
        raise ResultsError(f"{folder}: cannot save results, path exists and is not a folder")
    folder.mkdir(parents=True, exist_ok=True)
    remove_stale_temporaries(folder)
    return folder


def _commit(folder: Path, npz_temp: Path, document: dict[str, Any]) -> Path:
    """Commit the complete temporary npz with ``document`` (module docstring: the npz under
    its content-addressed name, then metadata.json renamed onto its name, then the data
    files it does not name deleted); returns the npz's path."""
    try:
        digest = _sha256_of_file(npz_temp)
        name = f"results-{digest[:16]}.npz"
        document = dict(document, npz_file=name, npz_sha256=digest)
        text = json.dumps(document, indent=2, sort_keys=True, allow_nan=False) + "\n"
        metadata_temp = write_temporary(
            folder / METADATA_FILE, lambda stream: stream.write(text.encode())
        )
        try:
            # a new name, or the same bytes under the same name: the committed npz stays
            os.replace(npz_temp, folder / name)
            fsync_directory(folder)
            os.replace(metadata_temp, folder / METADATA_FILE)  # the commit
        except BaseException:
            metadata_temp.unlink(missing_ok=True)
            raise
    except BaseException:
        # BaseException too: a Ctrl-C mid-save must not leave a stray temp file.
        npz_temp.unlink(missing_ok=True)
        raise
    fsync_directory(folder)
    for old in folder.iterdir():
        if old.name != name and (old.name == RESULTS_FILE or DATA_FILE_PATTERN.fullmatch(old.name)):
            old.unlink(missing_ok=True)
    return folder / name


def data_file(folder: str | os.PathLike[str]) -> Path:
    """The npz file that the results folder's ``metadata.json`` commits (it may be missing
    or damaged; `load_result` says so)."""
    folder = Path(folder)
    return folder / _data_file_name(folder, _read_metadata(folder))


def _data_file_name(folder: Path, document: dict[str, Any]) -> str:
    if document["format_version"] == 1:
        return RESULTS_FILE
    name = document.get("npz_file")
    if not isinstance(name, str) or not DATA_FILE_PATTERN.fullmatch(name):
        raise ResultsError(
            f"{folder}: {METADATA_FILE} key 'npz_file': expected 'results-<16 hex digits>.npz', "
            f"got {name!r}"
        )
    if not document["npz_sha256"].startswith(name[len("results-") : -len(".npz")]):
        raise ResultsError(f"{folder}: {METADATA_FILE}: 'npz_file' does not match 'npz_sha256'")
    return name


def load_result(
    folder: str | os.PathLike[str], *, warn_if_inputs_changed: bool = False
) -> SimulationResult:
    """Read a results folder; same as :meth:`SimulationResult.load`."""
    return SimulationResult.load(folder, warn_if_inputs_changed=warn_if_inputs_changed)


def check_inputs(
    result: SimulationResult,
    spec_path: str | os.PathLike[str] | None = None,
    urdf_path: str | os.PathLike[str] | None = None,
) -> tuple[str, ...]:
    """Compare the input-file hashes a result records with the files as they are now.

    ``spec_path`` and ``urdf_path`` default to the files named in the result's metadata
    (``spec.file``, ``spec.model.urdf``). Each file whose sha256 differs from the recorded
    ``spec_sha256`` / ``urdf_sha256``, that no longer exists, or whose hash the result does not
    record although a path was given, gives one message; all of them are issued as one
    :class:`~flexmm.errors.FlexmmWarning`.

    Returns:
        The messages (empty when every checked input is unchanged).
    """
    metadata = result.metadata
    spec = metadata.get("spec")
    spec = spec if isinstance(spec, Mapping) else {}
    model = spec.get("model")
    model = model if isinstance(model, Mapping) else {}
    problems = []
    for label, key, given, recorded in (
        ("sidecar", "spec_sha256", spec_path, spec.get("file")),
        ("URDF", "urdf_sha256", urdf_path, model.get("urdf")),
    ):
        stored = metadata.get(key)
        path = given if given is not None else recorded
        if not isinstance(stored, str):
            if given is not None:
                problems.append(f"the result records no {key}: cannot check the {label} {path}")
            continue
        if not isinstance(path, (str, os.PathLike)) or os.fspath(path) in ("", "<spec>"):
            problems.append(f"the result records {key} but no {label} path to compare with")
            continue
        path = Path(path)
        if not path.is_file():
            problems.append(f"the {label} {path} the result was made from no longer exists")
            continue
        current = _sha256_of_file(path)
        if current != stored:
            problems.append(
                f"the {label} {path} has changed since the result was made "
                f"(sha256 {stored[:12]}… then, {current[:12]}… now)"
            )
    if problems:
        case = metadata.get("case")
        which = f"result '{case}'" if isinstance(case, str) else "result"
        warnings.warn(
            f"{which} may not match its inputs: " + "; ".join(problems),
            FlexmmWarning,
            stacklevel=2,
        )
    return tuple(problems)


# -- validation ---------------------------------------------------------------------------------


def _validated_joint_names(names: object) -> tuple[str, ...]:
    if isinstance(names, str) or not isinstance(names, Sequence):
        raise ResultsError(
            f"SimulationResult.joint_names: expected a sequence of strings, got {names!r}"
        )
    names = tuple(names)
    if not names:
        raise ResultsError("SimulationResult.joint_names: expected at least one joint, got none")
    for name in names:
        if not isinstance(name, str) or not name:
            raise ResultsError(
                f"SimulationResult.joint_names: expected non-empty strings, got {name!r}"
            )
    duplicates = sorted({name for name in names if names.count(name) > 1})
    if duplicates:
        raise ResultsError(f"SimulationResult.joint_names: duplicate names {duplicates}")
    return names


def _owned_array(value: object) -> np.ndarray:
    if _ADOPTING.get() or _STREAMED.get():  # taken over, or mapped read-only
        return np.asarray(value)
    return np.array(value)  # a copy: the caller's buffer must not alias the frozen result


def _row_chunks(n: int) -> Iterator[slice]:
    return (slice(i, i + _CHECK_ROWS) for i in range(0, max(n, 1), _CHECK_ROWS))


def _float_array(name: str, value: object) -> np.ndarray:
    array = _owned_array(value)
    if array.dtype.kind in "biu":
        return array.astype(np.float64)
    if array.dtype.kind != "f":
        raise ResultsError(
            f"SimulationResult.{name}: expected real floating-point numbers, "
            f"got dtype {array.dtype}"
        )
    return array


def _check_finite(label: str, array: np.ndarray) -> None:
    if array.dtype.kind not in "fc":
        return
    # row by row first: no boolean temporary of the whole array when all is well
    if array.ndim and all(np.isfinite(array[rows]).all() for rows in _row_chunks(len(array))):
        return
    bad = ~np.isfinite(array)
    if np.any(bad):
        first = tuple(int(i) for i in np.argwhere(bad)[0])
        raise ResultsError(
            f"{label}: contains {int(np.count_nonzero(bad))} non-finite value(s); "
            f"first is {array[first]} at index {first}"
        )


def _check_increasing(t: np.ndarray, label: str = "SimulationResult.t", first: int = 0) -> None:
    """``t`` strictly increasing; its first element is sample ``first`` (for the message)."""
    # a boolean of the history, not a float temporary (a 10-minute run: 0.3 MB, not 2.4)
    rising = t[1:] > t[:-1]
    if not rising.all():
        i = int(np.argmin(rising))
        raise ResultsError(
            f"{label}: expected strictly increasing times, got t[{first + i + 1}] = "
            f"{float(t[i + 1])!r} s after t[{first + i}] = {float(t[i])!r} s"
        )


def _check_tip_error(position: np.ndarray, position_cmd: np.ndarray, error: np.ndarray) -> None:
    # Catches the classic slips: an error stored in mm, or measured in the vehicle frame.
    eps = max(np.finfo(a.dtype).eps for a in (position, position_cmd, error))
    scale = 1.0 + max(  # chunk by chunk: no |position| of the whole history (7 MB at 10 min)
        float(np.max(np.abs(a[rows]), initial=0.0))
        for a in (position, position_cmd)
        for rows in _row_chunks(len(a))
    )
    worst: tuple[float, int, Any] | None = None  # (deviation, sample, expected)
    for rows in _row_chunks(len(error)):  # no temporaries of the whole history
        expected = np.linalg.norm(
            np.asarray(position[rows], dtype=np.float64)
            - np.asarray(position_cmd[rows], dtype=np.float64),
            axis=1,
        )
        deviation = np.abs(np.asarray(error[rows], dtype=np.float64) - expected)
        if np.any(deviation > 1e3 * eps * scale):
            i = int(np.argmax(deviation))
            if worst is None or deviation[i] > worst[0]:
                worst = (float(deviation[i]), rows.start + i, expected[i])
    if worst is not None:
        _, k, value = worst
        raise ResultsError(
            "SimulationResult.tip_error: expected |tip_position - tip_position_cmd| "
            f"(world frame, metres); at sample {k} got {error[k]!r}, expected {value!r}. "
            "Other measures (e.g. in the vehicle frame) belong in extra"
        )


@contextlib.contextmanager
def _streamed() -> Iterator[None]:
    token = _STREAMED.set(True)
    try:
        yield
    finally:
        _STREAMED.reset(token)


def _read_only(array: np.ndarray) -> np.ndarray:
    # Return a view of a read-only base: unlike the base itself, a view can never be made
    # writeable again, so the frozen result stays immutable.
    array.setflags(write=False)
    if _ADOPTING.get():  # taken over: what it is a view of is frozen too
        base = array.base
        while isinstance(base, np.ndarray):
            base.setflags(write=False)
            base = base.base
    return array.view()


def _validated_extra(extra: object) -> Mapping[str, np.ndarray]:
    if not isinstance(extra, Mapping):
        raise ResultsError(f"SimulationResult.extra: expected a mapping, got {type(extra)}")
    validated = {}
    for name, value in extra.items():
        if not isinstance(name, str) or not _EXTRA_NAME.fullmatch(name):
            raise ResultsError(
                f"SimulationResult.extra: name {name!r} is not an identifier "
                "(letters, digits, underscores)"
            )
        if name in ARRAY_FIELDS or name in _SAVEZ_PARAMETERS:
            raise ResultsError(f"SimulationResult.extra: name {name!r} is reserved")
        array = _owned_array(value)
        if array.dtype.kind not in "biufc":
            raise ResultsError(
                f"SimulationResult.extra[{name!r}]: expected a numeric array, "
                f"got dtype {array.dtype}"
            )
        if not _STREAMED.get():
            _check_finite(f"SimulationResult.extra[{name!r}]", array)
        validated[name] = _read_only(array)
    return MappingProxyType(validated)


def _frozen_metadata(metadata: object) -> Mapping[str, Any]:
    if not isinstance(metadata, Mapping):
        raise ResultsError(f"SimulationResult.metadata: expected a mapping, got {type(metadata)}")
    clashes = sorted(RESERVED_METADATA_KEYS.intersection(metadata))
    if clashes:
        raise ResultsError(
            f"SimulationResult.metadata: keys {clashes} are reserved (written by save())"
        )
    return _frozen_json(metadata, "metadata")


def _frozen_json(value: object, where: str) -> Any:
    """Deep-frozen JSON value: mappings -> read-only mappings, sequences -> tuples.

    Only values that survive a JSON round trip unchanged are accepted, so a loaded result
    compares equal to the saved one.
    """
    if value is None or isinstance(value, (bool, str)):
        return value
    if isinstance(value, np.generic | np.ndarray):
        return _frozen_json(value.tolist(), where)
    if isinstance(value, int):
        return int(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            raise ResultsError(f"SimulationResult.{where}: non-finite value {value!r}")
        return float(value)
    if isinstance(value, os.PathLike):
        return os.fspath(value)
    if isinstance(value, Mapping):
        frozen = {}
        for key, item in value.items():
            if not isinstance(key, str):
                raise ResultsError(
                    f"SimulationResult.{where}: key {key!r} is not a string (JSON needs strings)"
                )
            frozen[key] = _frozen_json(item, f"{where}[{key!r}]")
        return MappingProxyType(frozen)
    if isinstance(value, list | tuple):
        return tuple(_frozen_json(item, f"{where}[{i}]") for i, item in enumerate(value))
    raise ResultsError(
        f"SimulationResult.{where}: value of type {type(value).__name__} is not JSON-serialisable"
    )


def _thawed(value: Any) -> Any:
    if isinstance(value, Mapping):
        return {key: _thawed(item) for key, item in value.items()}
    if isinstance(value, tuple):
        return [_thawed(item) for item in value]
    return value


# -- storage helpers ----------------------------------------------------------------------------


def _sha256_of_file(path: Path) -> str:
    digest = hashlib.sha256()
    with path.open("rb") as stream:
        while chunk := stream.read(_HASH_CHUNK):
            digest.update(chunk)
    return digest.hexdigest()


def _read_metadata(folder: Path) -> dict[str, Any]:
    path = folder / METADATA_FILE
    if not path.is_file():
        raise ResultsError(
            f"{folder}: {METADATA_FILE} is missing; not a results folder, or the save was "
            "interrupted before it completed"
        )
    try:
        document = json.loads(path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ResultsError(f"{folder}: {METADATA_FILE} is not valid JSON: {exc}") from exc
    except RecursionError as exc:  # json recurses once per nested array or object
        raise ResultsError(f"{folder}: {METADATA_FILE} is nested too deeply") from exc
    except OSError as exc:
        raise ResultsError(f"{folder}: cannot read {METADATA_FILE}: {exc}") from exc
    if not isinstance(document, dict) or document.get("format") != FORMAT:
        found = document.get("format") if isinstance(document, dict) else type(document).__name__
        raise ResultsError(
            f"{folder}: {METADATA_FILE} is not flexmm results metadata "
            f"(expected format {FORMAT!r}, found {found!r})"
        )
    version = document.get("format_version")
    if version not in (1, FORMAT_VERSION) or isinstance(version, bool):
        raise ResultsError(
            f"{folder}: {METADATA_FILE} has format_version {version!r}; "
            f"this flexmm reads format_version 1 and {FORMAT_VERSION}"
        )
    if not isinstance(document.get("npz_sha256"), str):
        raise ResultsError(f"{folder}: {METADATA_FILE} lacks the string key 'npz_sha256'")
    return document


def _stored_names(folder: Path, document: dict[str, Any]) -> tuple[list[str], list[str]]:
    names = []
    for key in ("joint_names", "extra_arrays"):
        value = document.get(key)
        if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
            raise ResultsError(
                f"{folder}: {METADATA_FILE} key {key!r}: expected a list of strings, got {value!r}"
            )
        names.append(value)
    return names[0], names[1]


def _read_npz(folder: Path, path: Path, names: Sequence[str]) -> dict[str, np.ndarray]:
    try:
        with np.load(path, allow_pickle=False) as archive:
            stored = set(archive.files)
            missing = [name for name in names if name not in stored]
            if missing:
                raise ResultsError(f"{folder}: {RESULTS_FILE} lacks the arrays {missing}")
            unlisted = sorted(stored.difference(names))
            if unlisted:
                raise ResultsError(
                    f"{folder}: {RESULTS_FILE} holds arrays {unlisted} not listed in "
                    f"{METADATA_FILE}"
                )
            return {name: archive[name] for name in names}
    except ResultsError:
        raise
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        raise ResultsError(f"{folder}: {RESULTS_FILE} is corrupt or unreadable: {exc}") from exc
