"""Thin DVC stage scripts over `evil/`: read + validate params.yaml, call the core, write results/.

Stages share a persistent XLA compilation cache (`.jax_cache/` at the repository root, git-ignored): every stage
is its own process, and the programs they compile — a judge's PPO run on a reward, the evaluator, EvIL's
generation chunk — take rewards, seeds and env params as arguments, so a later stage, seed or `dvc repro` reads
them back instead of compiling again. A user's own `JAX_COMPILATION_CACHE_DIR` wins. The setting is made in this
process's JAX config, not in `os.environ`, so other programs started from here (tests' subprocesses) do not
inherit it; the stages' seed workers import this package and set it themselves.

With EVIL_NUM_PROCESSES > 1 (and EVIL_COORDINATOR, EVIL_PROCESS_ID) a stage joins a multi-process run here, before
any stage module is imported: importing evosax already computes with JAX, and `jax.distributed` must come first.
"""

import os
from pathlib import Path

import evil  # noqa: F401  (sets the safe XLA flags before jax is imported)
from evil import sharding

try:
    if sharding.initialize():
        # Every process must run the same programs in the same order: a stage's seeds one after another, here.
        os.environ["EVIL_WORKERS"] = "1"
except ValueError as exc:
    raise SystemExit(f"error: {exc}") from exc

if "JAX_COMPILATION_CACHE_DIR" not in os.environ:
    import jax

    jax.config.update("jax_compilation_cache_dir", str(Path(__file__).resolve().parents[1] / ".jax_cache"))
