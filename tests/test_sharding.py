"""The ES population over several devices (`evil.sharding`): four CPU devices in one process, and two processes
joined by `jax.distributed`, each give the one-device run's numbers for the same seed, with every device holding
its share of the members; so do the members trained in groups (EVIL_MEMBER_BATCH), on one device and on four.

Each run is a subprocess of this file (`python tests/test_sharding.py OUT [COORDINATOR PROCESSES ID]`): the device
count is an XLA flag, read once when JAX starts, and a process joins at most one distributed run. The run is the
bandit of tests/test_es.py with 18 members, no diagnostics (one PPO program: quick to compile), so 4 devices
need padding (to 20) and 2 do not (9 each).
"""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from evil._xla import SAFE_CPU_FLAG

HERE = Path(__file__).resolve()
REPO = HERE.parents[1]
GENERATIONS = 2
POPULATION = 18
# Sharded and one-device runs agree to float32 rounding, not bit for bit: XLA's CPU code for a vmapped op depends
# on the batch size (vector lanes and their remainder), so one member's fitness computed in a batch of 16 and in
# one of 5 can differ in the last bit (seen on one device alone: 2.4e-7), and the ES update carries that on. Over
# 2 generations the gap measured <= 2e-6 on fitnesses of ~1.5 (8 members per device, 32 in all, was not exact
# either); 2e-5 is far below the members' own spread (~0.3), which is what a broken sharding would show.
ATOL = 2e-5


def run(out: str, coordinator: str = "", processes: str = "1", process_id: str = "0") -> None:
    """The worker: GENERATIONS generations of the bandit EvIL through the host runner (`train_evil`: a chunk per
    generation, a checkpoint after each, the state handed from chunk to chunk); writes its numbers to `out`."""
    os.environ.update(EVIL_COORDINATOR=coordinator, EVIL_NUM_PROCESSES=processes, EVIL_PROCESS_ID=process_id)
    from evil import sharding

    sharding.initialize()  # before any JAX computation; a no-op for one process

    import jax
    from test_es import ACTIONS, CONTEXTS, ContextBandit, cfg, expert_action

    from evil.demos import rollout
    from evil.envs import EnvSpec
    from evil.es import make_evil
    from evil.runner import train_evil

    env = ContextBandit()
    params = env.default_params
    spec = EnvSpec("bandit", env, params, params, True, CONTEXTS + ACTIONS, ACTIONS)
    act = lambda key, obs, state: expert_action(state.context)
    demos = jax.jit(lambda k: rollout(env, params, act, k, 32, horizon=1))(jax.random.PRNGKey(0))
    c = cfg(population=POPULATION, chunk=1)
    evil = make_evil(c, spec, demos, diagnostics=False)
    # How the compiler laid out the members' trained agents (the heavy part) over the devices, seen while the
    # program compiles. Inside the vmap a weight is one member's, but its sharding is that of all members' stacked.
    layouts, train = [], evil.train

    def spy(*args):
        ts, metrics = train(*args)
        w = jax.tree.leaves(ts.agent.params)[0]
        jax.debug.inspect_array_sharding(w, callback=lambda layout: layouts.append((layout, w.shape)))
        return ts, metrics

    evil.train = spy  # before the first call: it is read while tracing
    state, rows = train_evil(c, spec, demos, jax.random.PRNGKey(1), GENERATIONS, checkpoint=f"{out}.ckpt", evil=evil)
    # Members per device: the padded batch's leading axis as that sharding splits it (all of it if unsplit).
    padded = POPULATION + -POPULATION % len(jax.devices())
    per_device = [layout.shard_shape((padded, *shape))[0] for layout, shape in layouts]
    # A replicated state: every process reads it whole (a sharded array spanning processes could not be read).
    replicated = all(x.sharding.is_fully_replicated for x in jax.tree.leaves(state))
    np.savez(
        out,
        fitness=np.asarray(rows["fitness"]),
        mean=np.asarray(state.es_state.mean),
        per_device=np.asarray(per_device, dtype=np.int64),
        devices=len(jax.devices()),
        local_devices=len(jax.local_devices()),
        processes=jax.process_count(),
        replicated=replicated,
        traces=evil.traces["run_chunk"],
    )


def spawn(out: Path, *args: str, devices: int = 1, member_batch: int = 0) -> subprocess.Popen:
    # The suite's own flags (tests/conftest.py: the safe ones and its -O0), so every process compiles alike.
    flags = os.environ.get("XLA_FLAGS", SAFE_CPU_FLAG)
    flags += f" --xla_force_host_platform_device_count={devices}" if devices > 1 else ""
    env = {**os.environ, "XLA_FLAGS": flags, "PYTHONPATH": str(REPO)}
    for name in ("EVIL_COORDINATOR", "EVIL_NUM_PROCESSES", "EVIL_PROCESS_ID", "EVIL_MEMBER_BATCH"):
        env.pop(name, None)
    if member_batch:
        env["EVIL_MEMBER_BATCH"] = str(member_batch)
    cmd = [sys.executable, str(HERE), str(out), *args]
    return subprocess.Popen(cmd, env=env, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def finish(*procs: subprocess.Popen, timeout: float = 120) -> None:
    deadline = time.time() + timeout
    try:
        for proc in procs:
            out, _ = proc.communicate(timeout=max(deadline - time.time(), 1))
            assert proc.returncode == 0, out[-4000:]
    finally:
        for proc in procs:  # one failed worker must not leave its partner waiting for it
            if proc.poll() is None:
                proc.kill()
                proc.wait()


def load(path: Path) -> dict:
    with np.load(path) as f:
        return {k: f[k] for k in f.files}


@pytest.fixture(scope="module")
def one_device(tmp_path_factory):
    """The one-device run, started now and read when a test first asks: it runs beside the test's own
    processes (two cores: half the wall time of one after the other)."""
    out = tmp_path_factory.mktemp("one") / "run.npz"
    proc, ref = spawn(out), {}

    def result() -> dict:
        if not ref:
            finish(proc)
            ref.update(load(out))
            assert int(ref["devices"]) == 1 and ref["per_device"].tolist() == [POPULATION]
        return ref

    yield result
    if proc.poll() is None:
        proc.kill()
        proc.wait()


def assert_same_run(got: dict, ref: dict) -> None:
    assert got["fitness"].shape == ref["fitness"].shape == (GENERATIONS, POPULATION)
    np.testing.assert_allclose(got["fitness"], ref["fitness"], rtol=0, atol=ATOL)
    np.testing.assert_allclose(got["mean"], ref["mean"], rtol=0, atol=ATOL)
    # The state is whole on every device, and one program serves every chunk (the second takes the state the first
    # returned without a retrace).
    assert bool(got["replicated"]) and int(got["traces"]) == 1


def test_four_devices_split_the_population_and_give_the_one_device_numbers(one_device, tmp_path):
    out = tmp_path / "run.npz"
    proc = spawn(out, devices=4)
    finish(proc)
    ref = one_device()
    got = load(out)
    assert int(got["devices"]) == 4
    # 18 members padded to 20: 5 per device (20 would mean nothing was split).
    assert got["per_device"].tolist() == [5]
    assert_same_run(got, ref)


def test_four_devices_in_member_batches_give_the_one_device_numbers(one_device, tmp_path):
    """EVIL_MEMBER_BATCH=2 on 4 devices: each device's 5 members (18 padded to 20) trained 2, 2 and 1 at a time in a
    `shard_map`; a member trained in the wrong group, twice or not at all would move the fitnesses by their spread."""
    out = tmp_path / "run.npz"
    finish(spawn(out, devices=4, member_batch=2))
    got = load(out)
    assert int(got["devices"]) == 4
    assert_same_run(got, one_device())


def test_member_batches_on_one_device_are_the_vmap(monkeypatch):
    """One device, EVIL_MEMBER_BATCH=4 over 18 members (groups of 4 and a remainder of 2): every member's own
    result, in order, as the plain vmap gives it."""
    import jax
    import jax.numpy as jnp

    from evil.sharding import map_population

    def fn(member, shared):  # each member's output depends on its own row and on the shared argument
        return {"y": jnp.tanh(member["x"] @ shared).sum() + member["i"], "i": member["i"]}

    batch = {"x": jax.random.normal(jax.random.PRNGKey(0), (POPULATION, 3, 5)), "i": jnp.arange(POPULATION)}
    shared = jax.random.normal(jax.random.PRNGKey(1), (5, 2))
    monkeypatch.delenv("EVIL_MEMBER_BATCH", raising=False)
    plain = jax.jit(lambda b, s: map_population(fn, b, s))(batch, shared)
    monkeypatch.setenv("EVIL_MEMBER_BATCH", "4")
    grouped_jit = jax.jit(lambda b, s: map_population(fn, b, s))
    assert "while" in grouped_jit.lower(batch, shared).as_text()  # it really is a loop over groups
    grouped = grouped_jit(batch, shared)
    np.testing.assert_array_equal(grouped["i"], np.arange(POPULATION))
    np.testing.assert_allclose(grouped["y"], plain["y"], rtol=0, atol=1e-5)


@pytest.mark.parametrize("value", ["two", "-1", "1.5"])
def test_a_bad_member_batch_is_refused_by_name(monkeypatch, value):
    from evil.sharding import member_batch

    monkeypatch.setenv("EVIL_MEMBER_BATCH", value)
    with pytest.raises(ValueError, match="EVIL_MEMBER_BATCH"):
        member_batch()
    monkeypatch.setenv("EVIL_MEMBER_BATCH", "3")
    assert member_batch() == 3


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_two_processes_share_the_population_and_give_the_one_process_numbers(one_device, tmp_path):
    coordinator = f"127.0.0.1:{free_port()}"
    outs = [tmp_path / f"run{i}.npz" for i in range(2)]
    procs = [spawn(out, coordinator, "2", str(i)) for i, out in enumerate(outs)]
    finish(*procs)
    ref = one_device()
    for out in outs:
        got = load(out)
        assert (int(got["processes"]), int(got["devices"]), int(got["local_devices"])) == (2, 2, 1)
        # 18 members: 9 on each process's one device.
        assert got["per_device"].tolist() == [9]
        assert_same_run(got, ref)
    a, b = (load(out) for out in outs)
    for name in ("fitness", "mean"):  # the processes agree exactly: they hold the same replicated results
        np.testing.assert_array_equal(a[name], b[name])


def test_distributed_settings_come_from_the_environment(monkeypatch):
    from evil.sharding import ENV_VARS, distributed_settings, initialize

    for name in ENV_VARS:
        monkeypatch.delenv(name, raising=False)
    assert distributed_settings() == ("", 1, 0) and initialize() is False  # one process: nothing to join
    monkeypatch.setenv("EVIL_COORDINATOR", "10.0.0.1:1234")
    monkeypatch.setenv("EVIL_NUM_PROCESSES", "2")
    monkeypatch.setenv("EVIL_PROCESS_ID", "1")
    assert distributed_settings() == ("10.0.0.1:1234", 2, 1)
    monkeypatch.setenv("EVIL_PROCESS_ID", "2")
    with pytest.raises(ValueError, match="EVIL_PROCESS_ID=2 of EVIL_NUM_PROCESSES=2"):
        distributed_settings()
    monkeypatch.setenv("EVIL_PROCESS_ID", "one")
    with pytest.raises(ValueError, match="whole numbers"):
        distributed_settings()
    monkeypatch.delenv("EVIL_COORDINATOR")
    monkeypatch.setenv("EVIL_PROCESS_ID", "0")
    with pytest.raises(ValueError, match="needs EVIL_COORDINATOR"):
        distributed_settings()


def test_a_stage_with_unusable_distributed_settings_stops_naming_the_variable():
    """`pipeline` joins a multi-process run on import (before evosax's import-time arrays start JAX's backend);
    settings it cannot use stop the stage with the variable's name."""
    env = {**os.environ, "PYTHONPATH": str(REPO), "EVIL_NUM_PROCESSES": "2"}
    env.pop("EVIL_COORDINATOR", None)
    out = subprocess.run([sys.executable, "-c", "import pipeline"], env=env, cwd=REPO, capture_output=True, text=True)
    assert out.returncode != 0 and "needs EVIL_COORDINATOR" in out.stderr, out.stderr[-2000:]


if __name__ == "__main__":
    run(*sys.argv[1:])
