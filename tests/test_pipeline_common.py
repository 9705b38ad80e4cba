"""pipeline.common: seeds spread over worker processes give the serial loop's results, in seed order."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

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


def test_workers_die_with_a_killed_stage(tmp_path):
    """A SIGKILLed parent leaves no worker running on (it would write files beside the rerun)."""
    pids = tmp_path / "pids"
    script = (
        "import os, time, functools\n"
        "from pipeline.common import map_seeds\n"
        "from tests.test_pipeline_common import record_and_sleep\n"
        f"map_seeds(functools.partial(record_and_sleep, {str(pids)!r}), [0, 1])\n"
    )
    env = {**os.environ, "EVIL_WORKERS": "2", "PYTHONPATH": str(Path(__file__).resolve().parents[1])}
    proc = subprocess.Popen([sys.executable, "-c", script], env=env)
    deadline = time.time() + 120
    while time.time() < deadline and len(list(pids.glob("*"))) < 2:
        assert proc.poll() is None, "the stage ended before its workers started"
        time.sleep(0.05)
    workers_ = [int(p.name) for p in pids.glob("*")]
    assert len(workers_) == 2
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    deadline = time.time() + 30
    while time.time() < deadline and any(_alive(pid) for pid in workers_):
        time.sleep(0.05)
    assert not any(_alive(pid) for pid in workers_), "a worker outlived its killed stage"


def record_and_sleep(folder: str, seed: int) -> None:
    Path(folder).mkdir(exist_ok=True)
    (Path(folder) / str(os.getpid())).write_text(str(seed))
    time.sleep(600)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # A zombie is dead but not yet reaped by its (new) parent.
    stat = Path(f"/proc/{pid}/stat")
    return stat.exists() and stat.read_text().split(") ")[-1][0] != "Z"
