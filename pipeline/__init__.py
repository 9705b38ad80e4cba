"""Thin DVC stage scripts over `evil/`: read + validate params.yaml, call the core, write results/.

Stages share a persistent XLA compilation cache (`.jax_cache/` at the repository root, git-ignored): every stage
is its own process, and the programs they compile — a judge's PPO run on a reward, the evaluator, EvIL's
generation chunk — take rewards, seeds and env params as arguments, so a later stage, seed or `dvc repro` reads
them back instead of compiling again. A user's own `JAX_COMPILATION_CACHE_DIR` wins.
"""

import os
from pathlib import Path

os.environ.setdefault("JAX_COMPILATION_CACHE_DIR", str(Path(__file__).resolve().parents[1] / ".jax_cache"))

import evil  # noqa: E402,F401  (sets the safe XLA flags before jax is imported)
