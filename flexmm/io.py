"""Atomic files: what flexmm writes is either the old file or the complete new one.

`write_file_atomically(path, write)` is the one way the package writes a file: the bytes go
to a temporary file beside ``path`` (same file system, so ``os.replace`` is atomic), are
fsync'ed, then renamed onto ``path``. `write_temporary` and `fsync_directory` are its two
halves, for writers (results folders) that commit several files in one rename order.
Temporary names carry the host and process id (``.<file>.<host>.<pid>.<random>.tmp``) so
that `remove_stale_temporaries` can delete a killed writer's leftovers and nothing else.
`staged_folder(out)` is the same for a command's whole output: everything is written into a
hidden folder first and moved into ``out`` at the end, so that a case folder appears only
complete.
"""

from __future__ import annotations

import contextlib
import os
import platform
import re
import shutil
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import IO, Any

__all__ = [
    "TEMP_SUFFIX",
    "fsync_directory",
    "open_temporary",
    "remove_stale_temporaries",
    "staged_folder",
    "writable_folder",
    "write_file_atomically",
    "write_temporary",
]

TEMP_SUFFIX = ".tmp"
# .<file>.<host>.<pid>.<random>.tmp: a later save can tell a killed writer's leftovers
_TEMP_NAME = re.compile(r"\.(?P<file>[^/]+?)\.(?P<host>[A-Za-z0-9_-]+)\.(?P<pid>\d+)\.[^.]+\.tmp")
_FILE_MODE = 0o644  # temp files are created 0600; results are meant to be shared


def write_file_atomically(path: str | os.PathLike[str], write: Callable[[IO[bytes]], Any]) -> Path:
    """Write a file via ``write(stream)`` so that ``path`` is either old or complete, never partial.

    The bytes go to a temporary file in the same folder (same file system, so the rename is
    atomic), are flushed and fsync'ed, then ``os.replace``-d onto ``path``. The temporary file is
    removed if anything fails. Returns ``path``.
    """
    path = Path(path)
    temp = write_temporary(path, write)
    try:
        os.replace(temp, path)
    except BaseException:
        temp.unlink(missing_ok=True)
        raise
    fsync_directory(path.parent)
    return path


def write_temporary(path: Path, write: Callable[[IO[bytes]], Any]) -> Path:
    """A complete, fsync'ed temporary file beside ``path`` holding what ``write`` wrote."""
    temp_name, stream = open_temporary(path)
    try:
        with stream:
            write(stream)
            stream.flush()
            os.fsync(stream.fileno())
        os.chmod(temp_name, _FILE_MODE)
    except BaseException:
        # BaseException too: a Ctrl-C mid-write must not leave a stray temp file.
        Path(temp_name).unlink(missing_ok=True)
        raise
    return Path(temp_name)


def open_temporary(path: Path) -> tuple[Path, IO[bytes]]:
    """A new temporary file beside ``path``, open for writing, under the name that
    `remove_stale_temporaries` knows (the caller closes and renames or deletes it)."""
    descriptor, temp_name = tempfile.mkstemp(
        dir=path.parent, prefix=_temp_prefix(path.name), suffix=TEMP_SUFFIX
    )
    return Path(temp_name), os.fdopen(descriptor, "wb")


def remove_stale_temporaries(folder: Path, names: frozenset[str] | None = None) -> None:
    """Delete the temporary files in ``folder`` (of the files ``names``, or of any file) whose
    writer died (SIGKILL, power loss) on this host: they are never results, and a large one
    would otherwise stay for good. A writer still running, or on another host, is left alone."""
    if os.name != "posix":
        return
    host = _host()
    for path in folder.iterdir():
        match = _TEMP_NAME.fullmatch(path.name)
        if match is None or match["host"] != host:
            continue
        if names is not None and match["file"] not in names:
            continue
        pid = int(match["pid"])
        if pid == os.getpid():
            continue
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            path.unlink(missing_ok=True)
        except (PermissionError, OSError):
            continue  # alive (another user's), or unknown: keep


def fsync_directory(folder: Path) -> None:
    """Make a rename in ``folder`` durable (POSIX); Windows cannot open a folder, and needs not."""
    try:
        descriptor = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(descriptor)
    except OSError:
        pass
    finally:
        os.close(descriptor)


def writable_folder(path: str | os.PathLike[str]) -> Path:
    """``path`` as a folder flexmm can write into (created with its parents if missing).

    Raises:
        OSError: with a message that names ``path``: it is a file, or the folder cannot be
            created or written.
    """
    folder = Path(path)
    if folder.exists() and not folder.is_dir():
        raise NotADirectoryError(f"{folder} exists and is not a folder")
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OSError(f"cannot create the folder {folder} ({exc.strerror or exc})") from None
    probe = None
    try:
        descriptor, probe = tempfile.mkstemp(dir=folder, prefix=_temp_prefix("probe"))
        os.close(descriptor)
    except OSError as exc:
        raise PermissionError(f"{folder} is not writable ({exc.strerror or exc})") from None
    finally:
        if probe is not None:
            Path(probe).unlink(missing_ok=True)
    return folder


@contextlib.contextmanager
def staged_folder(out: str | os.PathLike[str]) -> Iterator[Path]:
    """A hidden folder inside ``out`` to write a command's whole output into; on a normal
    exit each of its entries replaces the entry of the same name in ``out`` (files first,
    then folders, each by a rename), and on an error or an interrupt it is removed, leaving
    ``out`` as it was. A folder (a case's results) therefore appears only complete."""
    out = writable_folder(out)
    stage = Path(tempfile.mkdtemp(dir=out, prefix=_temp_prefix("stage")))
    try:
        yield stage
        entries = sorted(stage.iterdir(), key=lambda p: (p.is_dir(), p.name))
        for entry in entries:
            target = out / entry.name
            old = None
            if target.is_dir() and not target.is_symlink():
                old = out / f".{entry.name}.{_host()}.{os.getpid()}.old"
                os.replace(target, old)
            os.replace(entry, target)
            if old is not None:
                shutil.rmtree(old, ignore_errors=True)
        fsync_directory(out)
    finally:
        shutil.rmtree(stage, ignore_errors=True)


def _host() -> str:
    return re.sub(r"[^A-Za-z0-9_-]", "_", platform.node()) or "host"


def _temp_prefix(name: str) -> str:
    return f".{name}.{_host()}.{os.getpid()}."
