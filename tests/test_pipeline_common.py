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
    cores = os.cpu_count() or 1
    assert workers(1) == 1 and workers(cores + 1) == cores + 1  # no core idles in a last round
    assert workers(64) == min(64, 2 * cores)  # two per core at most: memory
    monkeypatch.setenv("EVIL_WORKERS", "two")
    with pytest.raises(SystemExit, match="EVIL_WORKERS='two'"):
        workers(3)


def start_stage_with_two_workers(pids: Path, worker: str, **popen):
    """A stand-in stage (a subprocess) mapping `worker` of this module over seeds 0 and 1 in two worker
    processes, each of which records its pid as a file in `pids`; returns (the stage, its workers' pids) once
    both have started."""
    script = (
        # SIGINT as a stage started from a shell has it: a disposition or mask the test worker passed on (seen in
        # the full suite: the stand-in ignored SIGINT and exited 0) is the harness's, not the stage's.
        "import signal\n"
        "signal.signal(signal.SIGINT, signal.default_int_handler)\n"
        "signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})\n"
        "import functools\n"
        "from pipeline.common import map_seeds\n"
        f"from tests.test_pipeline_common import {worker}\n"
        f"map_seeds(functools.partial({worker}, {str(pids)!r}), [0, 1])\n"
    )
    env = {**os.environ, "EVIL_WORKERS": "2", "PYTHONPATH": str(Path(__file__).resolve().parents[1])}
    proc = subprocess.Popen([sys.executable, "-c", script], env=env, **popen)
    deadline = time.time() + 120
    while time.time() < deadline and len([p for p in pids.glob("*") if p.name.isdigit()]) < 2:
        assert proc.poll() is None, "the stage ended before its workers started"
        time.sleep(0.05)
    return proc, [int(p.name) for p in pids.glob("*") if p.name.isdigit()]


def test_workers_die_with_a_killed_stage(tmp_path):
    """A SIGKILLed parent leaves no worker running on (it would write files beside the rerun)."""
    pids = tmp_path / "pids"
    proc, workers_ = start_stage_with_two_workers(pids, "record_and_sleep")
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


def record_sleep_and_write(folder: str, seed: int) -> None:
    """A worker that would write its output after the stage was interrupted, were it left running."""
    Path(folder).mkdir(exist_ok=True)
    (Path(folder) / str(os.getpid())).write_text(str(seed))
    time.sleep(3)
    (Path(folder) / f"wrote{seed}").write_text("late")


def test_an_interrupted_stage_stops_its_workers_at_once(tmp_path):
    """SIGINT to the stage alone (not its process group): its workers are killed, none writes after it."""
    pids = tmp_path / "pids"
    proc, workers_ = start_stage_with_two_workers(pids, "record_sleep_and_write", stderr=subprocess.DEVNULL)
    proc.send_signal(signal.SIGINT)
    assert proc.wait(timeout=30) != 0
    time.sleep(4)  # past the workers' sleep: a surviving worker would have written by now
    assert not any(_alive(pid) for pid in workers_), "a worker outlived its interrupted stage"
    assert not list(pids.glob("wrote*")), "a worker wrote after its stage was interrupted"


def test_run_main_turns_a_dead_fitness_and_a_bad_file_into_one_line(capsys):
    """A stage whose ES fitness carries no signal exits 1 with the error's message, a bad file exits 2; neither
    shows a traceback (run_main is every stage's entry point)."""
    from evil.fitness_health import FitnessHealthError
    from evil.io import FileFormatError
    from pipeline.common import run_main

    def dead(target, cfg):
        raise FitnessHealthError("generation 0: every member non-finite; the likely knobs are ppo.lr")

    def bad_file(target, cfg):
        raise FileFormatError("data/x.npz: truncated")

    for fn, code, text in ((dead, 1, "ppo.lr"), (bad_file, 2, "data/x.npz")):
        with pytest.raises(SystemExit) as exc:
            run_main(fn, "online", ["gridworld-evil"], ["gridworld-evil"])
        assert exc.value.code == code
        err = capsys.readouterr().err
        assert err.startswith("error: ") and text in err and "Traceback" not in err
