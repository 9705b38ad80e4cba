"""The ES population over every device, and several processes (hosts) as one run.

`map_population(fn, batch, *args)` is `jax.vmap(fn)` over the leading (member) axis of `batch`, the other arguments
shared. On one device it is exactly that: no padding, no constraint, the same program and numbers as ever. On
several devices (`jax.devices()`: every local GPU, or every process's devices after `initialize`) the members are
split evenly over a one-axis mesh, "population": the batch is padded with copies of its last member to a multiple
of the device count (17 members on 4 devices -> 20; the diagnostic agents ride along as members), constrained to
that axis so the compiler partitions the vmapped PPO trainings, and the padding is dropped from the results, which
are made replicated: every device (and process) then holds the whole fitness vector, the ES tell and everything
after it run replicated, and the state a generation returns is readable on every process.

`initialize()` joins a multi-process run (`jax.distributed`) from the environment: EVIL_COORDINATOR (host:port of
process 0), EVIL_NUM_PROCESSES, EVIL_PROCESS_ID. Environment only, not params.yaml: it must run before anything
computes with JAX, and importing the stage modules already does (evosax builds arrays at import), long before a
config is read. Across processes on CPU the collectives are gloo over TCP, so two processes on one machine make a
test; `pipeline` calls it on import.

EVIL_MEMBER_BATCH=B (environment, read when a generation is traced; unset or 0: off) trains each device's members B
at a time (`lax.map(..., batch_size=B)`, a `shard_map` over the devices) instead of all at once. Why: a vmapped PPO
step touches every member's weights, gradients and Adam moments, which for W1's 16 members are 8.6 MB arrays that
no cache holds; a group of 2 stays in cache (benchmarks/NOTES.md, "member batches"). Like the device count it is
how the members are laid out on the hardware, not what they compute: the numbers agree to float32 rounding, not
bit for bit, so it is an environment setting and off by default (the committed results are the plain vmap's).
"""

from __future__ import annotations

import functools
import os

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding
from jax.sharding import PartitionSpec as P

AXIS = "population"
ENV_VARS = ("EVIL_COORDINATOR", "EVIL_NUM_PROCESSES", "EVIL_PROCESS_ID")
MEMBER_BATCH = "EVIL_MEMBER_BATCH"


def population_mesh() -> Mesh | None:
    """A mesh of every device along "population"; None on one device (nothing to shard)."""
    devices = jax.devices()
    return None if len(devices) == 1 else Mesh(np.asarray(devices), (AXIS,))


def member_batch() -> int:
    """EVIL_MEMBER_BATCH as a whole number >= 0 (0 when unset: every device's members in one vmapped step)."""
    raw = os.environ.get(MEMBER_BATCH, "").strip() or "0"
    try:
        value = int(raw)
    except ValueError:
        value = -1
    if value < 0:
        raise ValueError(f"{MEMBER_BATCH}={raw!r}: expected a whole number >= 0 (members per step; 0 = all at once)")
    return value


def map_population(fn, batch, *args):
    """`jax.vmap(fn, in_axes=(0, None, ...))(batch, *args)`, the members split evenly over all devices (and, with
    EVIL_MEMBER_BATCH, trained that many at a time on each)."""
    vmapped = jax.vmap(fn, in_axes=(0,) + (None,) * len(args))
    mesh, group = population_mesh(), member_batch()
    n = jax.tree.leaves(batch)[0].shape[0]
    if mesh is None:
        return _in_groups(fn, group, batch, *args) if 0 < group < n else vmapped(batch, *args)
    pad = -n % mesh.size
    # Copies of a real member, not zeros: a padded member trains like any other (no NaN, no odd branch).
    batch = jax.tree.map(lambda x: jnp.concatenate([x, jnp.repeat(x[-1:], pad, axis=0)]), batch)
    if 0 < group < (n + pad) // mesh.size:
        # A per-device program (`shard_map`), so every device maps over its own members only. check_vma off: the
        # shared arguments (the training key, pi0) meet per-device values inside PPO's scans.
        local = functools.partial(_in_groups, fn, group)
        specs = (P(AXIS),) + (P(),) * len(args)
        out = jax.shard_map(local, mesh=mesh, in_specs=specs, out_specs=P(AXIS), check_vma=False)(batch, *args)
    else:
        batch = jax.lax.with_sharding_constraint(batch, NamedSharding(mesh, P(AXIS)))
        out = vmapped(batch, *args)
    # The real members, replicated: the ES tell and everything after it see the whole population everywhere.
    return jax.tree.map(lambda x: jax.lax.with_sharding_constraint(x[:n], NamedSharding(mesh, P())), out)


def _in_groups(fn, group: int, members, *shared):
    """`fn` over `members`, `group` of them vmapped at a time (the shared arguments the same for all)."""
    return jax.lax.map(lambda member: fn(member, *shared), members, batch_size=group)


def replicate(tree):
    """`tree` placed as every generation takes and returns its state: on one device as `jax.device_put` puts it;
    on several, whole on each, so the first chunk and the rest are one compiled program."""
    mesh = population_mesh()
    if mesh is None:
        return jax.device_put(tree)
    whole = NamedSharding(mesh, P())

    def put(x):
        if isinstance(x, jax.Array) and x.sharding.is_equivalent_to(whole, x.ndim):
            return x  # a computed state: already in place
        # Each process's own whole copy (read from a file, or computed on its own device). Not `device_put`: across
        # processes it checks that the copies are equal, and evosax's NaN fills never compare equal.
        return jax.make_array_from_process_local_data(whole, np.asarray(x))

    return jax.tree.map(put, tree)


def distributed_settings() -> tuple[str, int, int]:
    """(coordinator host:port, number of processes, this process's id) from EVIL_COORDINATOR,
    EVIL_NUM_PROCESSES and EVIL_PROCESS_ID; one process when they are unset."""
    coordinator = os.environ.get("EVIL_COORDINATOR", "")
    try:
        count = int(os.environ.get("EVIL_NUM_PROCESSES") or 1)
        pid = int(os.environ.get("EVIL_PROCESS_ID") or 0)
    except ValueError as exc:
        raise ValueError(f"EVIL_NUM_PROCESSES / EVIL_PROCESS_ID must be whole numbers: {exc}") from exc
    if count < 1 or not 0 <= pid < count:
        raise ValueError(f"EVIL_PROCESS_ID={pid} of EVIL_NUM_PROCESSES={count}: expected 0 <= id < count")
    if count > 1 and not coordinator:
        raise ValueError(f"EVIL_NUM_PROCESSES={count} needs EVIL_COORDINATOR (host:port of process 0)")
    return coordinator, count, pid


def initialize() -> bool:
    """Join the multi-process run the environment describes (True), or do nothing for one process (False).

    Call it once per process before anything computes with JAX (jax.distributed's rule; importing evosax
    already does, so before `evil.es` too), with the same settings everywhere but the process id. Every process
    then runs the same program, and `map_population` spreads the members over the devices of all of them."""
    coordinator, count, pid = distributed_settings()
    if count == 1:
        return False
    # CPU devices talk over gloo (TCP). It is jax 0.10's default, named so that a changed default cannot turn
    # the cross-process collectives off; GPUs use NCCL whatever this says.
    jax.config.update("jax_cpu_collectives_implementation", "gloo")
    jax.distributed.initialize(coordinator_address=coordinator, num_processes=count, process_id=pid)
    return True
