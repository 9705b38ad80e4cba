"""Does this machine compute the same numbers as another? A short expert training per env, its agent's digest.

    python benchmarks/host_digest.py                         # gridworld and cartpole, under the shipped XLA flags
    python benchmarks/host_digest.py --envs gridworld reacher --updates 20
    SAFE="--xla_cpu_enable_concurrency_optimized_scheduler=false --xla_cpu_multi_thread_eigen=false"  # evil/_xla.py
    XLA_FLAGS="$SAFE --xla_cpu_max_isa=AVX2 --xla_cpu_experimental_ynn_fusion_type=" python benchmarks/host_digest.py

For each env: `evil.demos.train_expert` with `experts.<env>.ppo` of params.yaml (cpu scale) for `--updates` updates
from `PRNGKey(0)` on the train dynamics, then the sha256 of the agent's flattened parameters and the last updates'
mean training return. Two machines (or two flag sets) that print the same digests computed the same floats; the
pipeline's RL then gives the same results. Also prints the host as `results/provenance.json` records it
(`pipeline.report.host`: CPU, widest vector extension, jax, XLA_FLAGS). A caller's own XLA_FLAGS replace the safe
ones (`evil/_xla.py`): start from `$SAFE` as above to keep them. The persistent compilation cache is off,
so nothing compiled under other flags is read back. Why machines differ: `benchmarks/NOTES.md`, "Why another CPU
gives other numbers".
"""

from __future__ import annotations

# isort: off
import evil  # noqa: F401  (sets the safe XLA flags before jax is imported)
# isort: on

import argparse
import hashlib
import json
from pathlib import Path

import jax
import numpy as np
from jax.flatten_util import ravel_pytree

from evil.demos import train_expert
from evil.envs import make_env_from_config
from evil.params import load_config
from pipeline.report import host

REPO = Path(__file__).resolve().parent.parent


def agent_digest(cfg, env: str, updates: int) -> dict:
    spec = make_env_from_config(cfg.envs, env)
    ppo = getattr(cfg.experts, env).ppo
    agent, curve = train_expert(ppo, spec.env, spec.train_params, jax.random.PRNGKey(0), updates)
    flat = np.asarray(ravel_pytree(agent)[0])
    last = np.asarray(curve["true_return"])[-min(3, updates) :]
    return {"env": env, "updates": updates, "sha256": hashlib.sha256(flat.tobytes()).hexdigest()[:16],
            "return": float(np.nanmean(last))}  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--envs", nargs="+", default=["gridworld", "cartpole"])
    ap.add_argument("--updates", type=int, default=10)
    ap.add_argument("--params", type=Path, default=REPO / "params.yaml")
    args = ap.parse_args()
    jax.config.update("jax_enable_compilation_cache", False)
    cfg = load_config(args.params)
    print(json.dumps({"host": host()}))
    for env in args.envs:
        print(json.dumps(agent_digest(cfg, env, args.updates)), flush=True)


if __name__ == "__main__":
    main()
