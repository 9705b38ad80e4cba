"""Process-wide XLA settings, applied before JAX is first imported.

jax 0.10 on a 2-core CPU was seen to deadlock at random in jitted code with nested ``scan``/``while_loop``
inside ``vmap``. Disabling the concurrency-optimised CPU scheduler made most stress runs clean, but a vmapped PPO
still wedged once at 0 % CPU; single-threaded Eigen (XLA's intra-op pool; PyAutoFit#1528/#1530 report the same
wedge on vmap graphs) closes that and measured no slower here (same numbers, 3.3 s vs 3.2 s for 60 PPO updates
of 3 agents). Every entry point
(``evil``, ``pipeline``, tests, benchmarks) imports this module first. A user's own ``XLA_FLAGS`` wins.
"""

import os

SAFE_CPU_FLAG = "--xla_cpu_enable_concurrency_optimized_scheduler=false --xla_cpu_multi_thread_eigen=false"


def apply_safe_xla_flags() -> None:
    if "XLA_FLAGS" not in os.environ:
        os.environ["XLA_FLAGS"] = SAFE_CPU_FLAG


apply_safe_xla_flags()
