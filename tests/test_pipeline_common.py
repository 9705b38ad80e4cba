"""pipeline.common: seeds spread over worker processes give the serial loop's results, in seed order."""

import os

import pytest

from pipeline.common import map_seeds, workers


def noisy_sum(seed: int) -> tuple[float, int]:
    """Module level, so a spawned worker can unpickle it; returns its value and the process that computed it."""
    import jax
    import jax.numpy as jnp

    return float(jnp.sum(jax.random.normal(jax.random.PRNGKey(seed), (64,)) ** 2)), os.getpid()


def test_seeds_in_worker_processes_match_the_serial_loop(monkeypatch):
    monkeypatch.setenv("EVIL_WORKERS", "2")
    parallel = map_seeds(noisy_sum, [3, 1, 2])
    monkeypatch.setenv("EVIL_WORKERS", "1")
    serial = map_seeds(noisy_sum, [3, 1, 2])
    assert [v for v, _ in parallel] == [v for v, _ in serial]  # same numbers, same (seed) order
    assert os.getpid() not in {pid for _, pid in parallel}  # computed in workers
    assert {pid for _, pid in serial} == {os.getpid()}  # one worker: no processes at all


def test_workers_default_and_bad_value(monkeypatch):
    monkeypatch.delenv("EVIL_WORKERS", raising=False)
    assert workers(1) == 1 and workers(64) == (os.cpu_count() or 1)
    monkeypatch.setenv("EVIL_WORKERS", "two")
    with pytest.raises(SystemExit, match="EVIL_WORKERS='two'"):
        workers(3)
