"""Design sweeps: one case run for many variants of a spec, on any executor, resumable.

A `Variant` names dotted spec fields and their values, e.g.
``Variant("soft", {"suspension.frequency_z": 1.0})``; `run_sweep` runs a case for each
variant on a `concurrent.futures.Executor` — a local process pool by default (both cores),
or e.g. a Dask cluster's ``distributed.Client(...).get_executor()`` — with a progress bar.
With a ``folder`` every finished run is saved at once (results-<hash>.npz + metadata.json,
atomically) and a later call with the same folder skips what is already there, so a sweep
that fails or is interrupted keeps its finished runs and can be resumed.

Bit for bit, a run's numbers depend on its inputs and on how many threads BLAS uses (the
order of a product's sums): a Dask nanny starts its workers with one BLAS thread
(``distributed.nanny.pre-spawn-environ``: ``OPENBLAS_NUM_THREADS=1``), which changes the
last bits (1.8e-16 m of S5R's tip error) against a process that uses both cores; with that
setting emptied the workers' numbers are this process's, bit for bit (tests/test_sweep.py).
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import json
import os
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from flexmm.dynamics.simulate import Progress
from flexmm.errors import FlexmmError, SpecError
from flexmm.model.spec import RobotSpec
from flexmm.results import ResultsError, SimulationResult, load_result

__all__ = ["SweepOutcome", "Variant", "apply_variant", "run_sweep"]


@dataclass(frozen=True)
class Variant:
    """A named set of spec changes: ``{"suspension.frequency_z": 1.2, ...}`` (dotted paths
    of `RobotSpec` fields; ``flexible.<link>.<field>`` for a flexible link)."""

    name: str
    changes: Mapping[str, Any] = field(default_factory=dict)


def apply_variant(spec: RobotSpec, variant: Variant) -> RobotSpec:
    """``spec`` with the variant's changes (a new spec; the original is unchanged)."""
    for path, value in variant.changes.items():
        spec = _replace(spec, path.split("."), value, path)
    return spec


def _replace(obj: Any, keys: list[str], value: object, path: str) -> Any:
    head, rest = keys[0], keys[1:]
    if head == "flexible" and isinstance(obj, RobotSpec):
        if len(rest) < 2:
            raise SpecError("<variant>", path, "flexible.<link>.<field>", value)
        links = []
        found = False
        for link in obj.flexible:
            if link.link == rest[0]:
                link = _replace(link, rest[1:], value, path)
                found = True
            links.append(link)
        if not found:
            raise SpecError("<variant>", path, "a flexible link of the spec", rest[0])
        return dataclasses.replace(obj, flexible=tuple(links))
    if (
        not dataclasses.is_dataclass(obj)
        or isinstance(obj, type)
        or head not in {f.name for f in dataclasses.fields(obj)}
    ):
        raise SpecError("<variant>", path, f"a field of {type(obj).__name__}", head)
    if not rest:
        return dataclasses.replace(obj, **{head: value})
    return dataclasses.replace(obj, **{head: _replace(getattr(obj, head), rest, value, path)})


@dataclass(frozen=True)
class SweepOutcome:
    """One variant's run: its result, or the error it stopped with (the sweep goes on)."""

    variant: Variant
    result: SimulationResult | None
    error: str | None = None
    resumed: bool = False


def _run_one(spec: RobotSpec, variant: Variant, case: str, calibration: str, folder: str | None):
    """One variant, in a worker. Returns plain data (arrays, metadata) that pickles, or
    the error message."""
    from flexmm.studies.cases import run_case

    try:
        result = run_case(case, apply_variant(spec, variant), calibration=calibration)
    except FlexmmError as exc:  # a failed variant is reported, the others go on
        return f"{type(exc).__name__}: {exc}"
    result = _with_variant(result, variant)
    if folder is not None:
        result.save(Path(folder) / variant.name)
    arrays = result.arrays()
    extra = {k: arrays[k] for k in result.extra}
    return {
        "arrays": {k: v for k, v in arrays.items() if k not in extra},
        "extra": extra,
        "joint_names": result.joint_names,
        "metadata": result.metadata_dict(),
    }


def _outcome(variant: Variant, payload) -> SweepOutcome:
    if isinstance(payload, str):
        return SweepOutcome(variant, None, payload)
    result = SimulationResult(
        **payload["arrays"],
        joint_names=tuple(payload["joint_names"]),
        extra=payload["extra"],
        metadata=payload["metadata"],
    )
    return SweepOutcome(variant, result)


def _with_variant(result: SimulationResult, variant: Variant) -> SimulationResult:
    meta = result.metadata_dict()
    meta["variant"] = {
        "name": variant.name,
        "changes": json.loads(json.dumps(dict(variant.changes), default=str)),
    }
    return dataclasses.replace(result, metadata=meta)


def _finished(folder: Path, variant: Variant) -> SimulationResult | None:
    try:
        result = load_result(folder / variant.name)
    except ResultsError:
        return None
    stored = result.metadata.get("variant", {})
    if stored.get("name") != variant.name:
        return None
    return result


def run_sweep(
    spec: RobotSpec,
    variants: Iterable[Variant],
    *,
    case: str = "S5",
    calibration: str = "reported_errors",
    executor: concurrent.futures.Executor | None = None,
    folder: str | os.PathLike | None = None,
    progress: bool = True,
) -> list[SweepOutcome]:
    """Run ``case`` for every variant; outcomes in the variants' order.

    Args:
        executor: where to run (default: a process pool with one worker per core).
        folder: save each finished run to ``folder/<variant name>`` and skip variants
            already saved there (resume).
        progress: a progress bar on stderr.
    """
    variants = list(variants)
    names = [v.name for v in variants]
    if len(set(names)) != len(names):
        raise SpecError("<sweep>", "variants", "unique variant names", names)
    outcomes: dict[str, SweepOutcome] = {}
    todo = []
    for variant in variants:
        done = None if folder is None else _finished(Path(folder), variant)
        if done is not None:
            outcomes[variant.name] = SweepOutcome(variant, done, resumed=True)
        else:
            todo.append(variant)
    own = executor is None
    if executor is None:
        executor = concurrent.futures.ProcessPoolExecutor(max_workers=os.cpu_count() or 1)
    bar = _Bar(len(variants), len(outcomes)) if progress else None
    try:
        futures = {
            executor.submit(
                _run_one, spec, variant, case, calibration, None if folder is None else str(folder)
            ): variant
            for variant in todo
        }
        for future in concurrent.futures.as_completed(futures):
            variant = futures[future]
            try:
                outcomes[variant.name] = _outcome(variant, future.result())
            except Exception as exc:  # a crashed worker must not lose the other runs
                outcomes[variant.name] = SweepOutcome(variant, None, f"{type(exc).__name__}: {exc}")
            if bar is not None:
                bar.step()
    finally:
        if own:
            executor.shutdown(cancel_futures=True)
    return [outcomes[name] for name in names]


class _Bar:
    """The sweep's progress (`flexmm.dynamics.simulate.Progress`: a live bar on a terminal,
    timestamped lines in a log), counted in variants."""

    def __init__(self, total: int, done: int):
        self.total, self.done = total, done
        self._progress = Progress(f"sweep of {total} variants")
        self._show()

    def step(self) -> None:
        self.done += 1
        self._show()

    def _show(self) -> None:
        self._progress(self.done / max(self.total, 1))
