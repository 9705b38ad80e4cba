"""Stage `ablate_signal@gridworld`: does the ES gradient vanish as the inner loop grows? (issue 16 item 3)

    python -m pipeline.ablate_signal gridworld --k 1 2 4 8 --population 16 64 --pairs 4

At EvIL's initial ES mean (params.yaml's `evil.gridworld`, π₀ and mean from key `seeds[0]`), for every inner-loop
length k and population size N, `--pairs` times: two independent Open-ES gradient estimates
(`evil.es_signal.gradient_signal` on `evil_fitness`: members trained from π₀ for k PPO updates, scored by EvIL's
fitness on the train demos), their norms and the cosine between them. The cosine's reference stands beside it:
two estimates without signal have cosine 0 with spread 1/sqrt(dim). Train dynamics and train demos only.
Each (N, k, pair) is one resumable task; the workers build one program per N (k is traced: no recompiling).
Writes results/ablate_signal/<env>/{metrics.json (per N and k: mean and sd of the cosine and norms, the chance
sd), signal.csv (one row per pair)}.
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import sys

import jax
import jax.numpy as jnp
import numpy as np
from jax.flatten_util import ravel_pytree

from evil.io import save_csv, save_json
from evil.params import load_config
from pipeline.common import DATA, RESULTS, Staging, exit_on_bad_input
from pipeline.judge import demos_of
from pipeline.resumable import TaskStore, map_resumable

ENVS = ("gridworld",)


@functools.cache
def _measure(env: str, params: str, overrides: tuple[str, ...], max_k: int, population: int):
    """(jitted (key, k) -> signal, genome dim): built once per worker process and population."""
    from evil.envs import make_env_from_config
    from evil.es import make_evil
    from evil.es_signal import evil_fitness, gradient_signal

    cfg = load_config(params, list(overrides))
    base = getattr(cfg.evil, env)
    ecfg = dataclasses.replace(base, inner=dataclasses.replace(base.inner, max=max(max_k, base.inner.max)))
    spec = make_env_from_config(cfg.envs, env)
    run = make_evil(ecfg, spec, demos_of(spec, "train", "demos"), diagnostics=False)
    state = run.init(jax.random.PRNGKey(int(cfg.seeds[0])))

    def signal(key, k):
        fitness, mean = evil_fitness(run, state, k)
        return gradient_signal(fitness, mean, ecfg.sigma, key, population)

    dim = int(ravel_pytree(run.mean_genome(state))[0].shape[0])
    return jax.jit(signal), dim, ecfg.sigma


def measure(env: str, params: str, overrides: tuple[str, ...], max_k: int, task: tuple[int, int, int]) -> dict:
    population, k, pair = task
    signal, dim, sigma = _measure(env, params, overrides, max_k, population)
    key = jax.random.fold_in(jax.random.PRNGKey(1000 + pair), population)  # the pair's key, the same for every k
    out = jax.block_until_ready(signal(key, jnp.asarray(k, jnp.int32)))
    print(f"ablate_signal@{env} N={population} k={k} pair {pair}: cosine {float(out['cosine']):.3f}", file=sys.stderr)
    return {"cosine": float(out["cosine"]), "norm_a": float(out["norm_a"]), "norm_b": float(out["norm_b"]),
            "dim": dim, "sigma": sigma}  # fmt: skip


def run(env: str, ks: list[int], populations: list[int], pairs: int, params: str, overrides: list[str]) -> None:
    cfg = load_config(params, overrides)  # checked before any work
    from evil.envs import make_env_from_config

    demos_of(make_env_from_config(cfg.envs, env), "train", "demos")
    # Longest first: the big populations at the longest k set the stage's wall time.
    tasks = sorted(((n, k, p) for n in populations for k in ks for p in range(pairs)), key=lambda t: -t[0] * t[1])
    store = TaskStore.open("ablate_signal", env, cfg, inputs=[DATA / "experts" / env])
    fn = functools.partial(measure, env, params, tuple(overrides), max(ks))
    results = dict(zip(tasks, map_resumable(fn, tasks, store), strict=True))
    dim = next(iter(results.values()))["dim"]
    cells = []
    for n in populations:
        for k in ks:
            got = [results[(n, k, p)] for p in range(pairs)]
            cos = np.array([g["cosine"] for g in got])
            norms = np.array([g[s] for g in got for s in ("norm_a", "norm_b")])
            cells.append(
                {
                    "population": n,
                    "k": k,
                    "pairs": pairs,
                    "cosine_mean": float(cos.mean()),
                    "cosine_sd": float(cos.std(ddof=1)) if pairs > 1 else 0.0,
                    "cosine_se": float(cos.std(ddof=1) / np.sqrt(pairs)) if pairs > 1 else 0.0,
                    "norm_mean": float(norms.mean()),
                    "norm_sd": float(norms.std()),
                }  # fmt: skip
            )
    order = sorted(results)
    staging = Staging(f"ablate_signal/{env}")
    out = staging.root / RESULTS / "ablate_signal" / env
    save_csv(
        out / "signal.csv",
        {
            "population": [t[0] for t in order],
            "k": [t[1] for t in order],
            "pair": [t[2] for t in order],
            "cosine": [results[t]["cosine"] for t in order],
            "norm_a": [results[t]["norm_a"] for t in order],
            "norm_b": [results[t]["norm_b"] for t in order],
        },
    )
    save_json(
        out / "metrics.json",
        {
            "env": env,
            "dim": dim,
            "sigma": results[order[0]]["sigma"],
            "chance_cosine_sd": 1 / np.sqrt(dim),
            "init_key": int(cfg.seeds[0]),
            "cells": cells,
        },  # fmt: skip
    )
    staging.commit()
    store.clear()


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(prog="python -m pipeline.ablate_signal", description=__doc__.split("\n\n")[0])
    ap.add_argument("env", choices=ENVS)
    ap.add_argument("--k", type=int, nargs="+", default=[1, 2, 4, 8])
    ap.add_argument("--population", type=int, nargs="+", default=[16, 64])
    ap.add_argument("--pairs", type=int, default=4, help="independent pairs of estimates per (N, k)")
    ap.add_argument("--params", default="params.yaml")
    ap.add_argument("--set", nargs="*", default=[], dest="overrides", help="dotlist overrides, e.g. scale=smoke")
    args = ap.parse_args(argv)
    bad = [n for n in args.population if n < 2 or n % 2] + [k for k in args.k if k < 1]
    if bad or args.pairs < 1:
        ap.error(f"--population: even numbers >= 2, --k: >= 1, --pairs >= 1; got {bad or args.pairs}")
    exit_on_bad_input(run, args.env, args.k, args.population, args.pairs, args.params, args.overrides)


if __name__ == "__main__":
    main()
