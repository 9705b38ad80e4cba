"""Thin DVC stage scripts over `evil/`: read + validate params.yaml, call the core, write results/.

Stages share a persistent XLA compilation cache (`.jax_cache/` at the repository root, git-ignored): every stage
is its own process, and the programs they compile — a judge's PPO run on a reward, the evaluator, EvIL's
generation chunk — take rewards, seeds and env params as arguments, so a later stage, seed or `dvc repro` reads
them back instead of compiling again. A user's own `JAX_COMPILATION_CACHE_DIR` wins. The setting is made in this
process's JAX config, not in `os.environ`, so other programs started from here (tests' subprocesses) do not
inherit it; the stages' seed workers import this package and set it themselves.
"""

import os
from pathlib import Path

import evil  # noqa: F401  (sets the safe XLA flags before jax is imported)

if "JAX_COMPILATION_CACHE_DIR" not in os.environ:
    import jax

    jax.config.update("jax_compilation_cache_dir", str(Path(__file__).resolve().parents[1] / ".jax_cache"))
