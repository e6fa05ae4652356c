"""Design sweeps: variants, executors (process pool and Dask), failures kept, resume."""

from __future__ import annotations

import concurrent.futures

import numpy as np
import pytest

from flexmm.errors import SpecError
from flexmm.studies.sweep import Variant, apply_variant, run_sweep

VARIANTS = [Variant(f"fz{f:.2f}", {"suspension.frequency_z": f}) for f in (1.4, 1.5, 1.6)]


def test_variants_change_nested_spec_fields(paper_spec):
    changed = apply_variant(
        paper_spec,
        Variant(
            "v",
            {
                "suspension.frequency_z": 1.2,
                "control.bandwidth": 8.0,
                "flexible.link2.youngs_modulus": 1e11,
            },
        ),
    )
    assert changed.suspension.frequency_z == 1.2 and changed.control.bandwidth == 8.0
    assert [f.youngs_modulus for f in changed.flexible if f.link == "link2"] == [1e11]
    assert paper_spec.suspension.frequency_z == 1.5  # the original is untouched
    with pytest.raises(SpecError, match=r"suspension\.stiffnes"):
        apply_variant(paper_spec, Variant("bad", {"suspension.stiffnes": 1.0}))


@pytest.fixture(scope="module")
def local(paper_spec):
    with concurrent.futures.ThreadPoolExecutor(max_workers=1) as pool:
        return run_sweep(paper_spec, VARIANTS, case="S5R", executor=pool, progress=False)


def test_a_sweep_runs_every_variant_in_order(local):
    assert [o.variant.name for o in local] == [v.name for v in VARIANTS]
    errors = [o.result.max_tip_error for o in local]
    assert all(o.error is None for o in local)
    assert errors[0] != errors[1] != errors[2]


def test_default_process_pool_gives_the_same_numbers(paper_spec, local):
    pooled = run_sweep(paper_spec, VARIANTS, case="S5R", progress=False)
    for a, b in zip(pooled, local, strict=True):
        assert np.array_equal(a.result.tip_error, b.result.tip_error)


def test_dask_local_cluster_gives_the_same_numbers(paper_spec, local):
    distributed = pytest.importorskip("distributed", reason="extra 'distributed' not installed")
    import dask

    # the nanny starts workers with one BLAS thread, which changes the last bits of a
    # product (flexmm.studies.sweep): the workers here keep this process's environment
    with (
        dask.config.set({"distributed.nanny.pre-spawn-environ": {}}),
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        remote = run_sweep(
            paper_spec, VARIANTS, case="S5R", executor=client.get_executor(), progress=False
        )
    for a, b in zip(remote, local, strict=True):
        assert np.array_equal(a.result.tip_error, b.result.tip_error)


def test_failed_variants_are_reported_and_finished_runs_resumed(paper_spec, tmp_path):
    variants = [*VARIANTS[:2], Variant("unstable", {"suspension.frequency_z": 0.05})]
    with concurrent.futures.ThreadPoolExecutor(max_workers=1) as pool:
        first = run_sweep(
            paper_spec, variants, case="S5R", executor=pool, folder=tmp_path, progress=False
        )
    assert first[2].result is None and "Error" in first[2].error
    assert (tmp_path / "fz1.40" / "metadata.json").is_file()
    with concurrent.futures.ThreadPoolExecutor(max_workers=1) as pool:
        again = run_sweep(
            paper_spec, variants, case="S5R", executor=pool, folder=tmp_path, progress=False
        )
    assert again[0].resumed and again[1].resumed and not again[2].resumed
    assert np.array_equal(again[0].result.tip_error, first[0].result.tip_error)
