"""Process-wide XLA settings, applied before JAX is first imported.

jax 0.10 on a 2-core CPU was seen to deadlock at random in jitted code with nested ``scan``/``while_loop``
inside ``vmap``. Disabling the concurrency-optimised CPU scheduler made most stress runs clean, but a vmapped PPO
still wedged once at 0 % CPU; single-threaded Eigen (XLA's intra-op pool; PyAutoFit#1528/#1530 report the same
wedge on vmap graphs) closes that and measured no slower here (same numbers, 3.3 s vs 3.2 s for 60 PPO updates
of 3 agents). A rarer wedge remained, which flags cannot fix: a *batched* LAPACK call (the QR of a vmapped
orthogonal init) blocks a pool thread on pieces it schedules into the same pool; `evil.networks.orthogonal`
keeps every QR unbatched, and `lapack_calls` lets a test hold every compiled program to that. Every entry point
(``evil``, ``pipeline``, tests, benchmarks) imports this module first. A user's own ``XLA_FLAGS`` wins.
"""

import os
import re

SAFE_CPU_FLAG = "--xla_cpu_enable_concurrency_optimized_scheduler=false --xla_cpu_multi_thread_eigen=false"


def apply_safe_xla_flags() -> None:
    if "XLA_FLAGS" not in os.environ:
        os.environ["XLA_FLAGS"] = SAFE_CPU_FLAG


apply_safe_xla_flags()


def lapack_calls(hlo_text: str) -> list[tuple[str, int | None]]:
    """(target, batch dims) of every LAPACK custom call in lowered StableHLO text; None where it is not stated.

    jaxlib's CPU LAPACK kernels split a batched call over XLA's intra-op pool and wait for it from a pool thread,
    which can deadlock the pool (see `evil.networks.orthogonal`); an unbatched call (0 batch dims) runs inline."""
    calls = []
    for line in hlo_text.splitlines():
        target = re.search(r"custom_call @(lapack_\w+)\(", line)
        if target:
            dims = re.search(r'num_batch_dims = "(\d+)"', line)
            calls.append((target.group(1), int(dims.group(1)) if dims else None))
    return calls
