"""Does the ES gradient vanish as the inner loop grows? At EvIL's initial ES mean, two independent Open-ES gradient
estimates per (k, population, key) (`evil.es_signal.gradient_signal` on `evil_fitness`: members trained from π₀
for k PPO updates, scored on the train demos), their norms and the cosine between them.

    python benchmarks/es_signal.py gridworld --k 1 2 4 8 --population 16 32 --keys 3
    python benchmarks/es_signal.py reacher --k 5 20 --population 16 evil.reacher.init_policy=bc

A cosine near 0 (within about 1/sqrt(dim) of it) is an estimate without signal: the ES step is a random walk. The
same key (`--shared-key`) scores both populations with one training key, as a generation does. Overrides (dotlist,
before `--k`) are any `evil.<env>.*` key. Train dynamics and train demos only (from `dvc repro experts@<env>`):
nothing here looks at the validation or test dynamics. Keys are probe keys, not the reported seeds.
"""

# isort: off
import evil  # noqa: F401  (sets the safe XLA flags before jax is imported)
# isort: on

import argparse
import dataclasses
import time

import jax
import numpy as np

from evil.demos import load_demos
from evil.envs import make_env_from_config
from evil.es import make_evil
from evil.es_signal import evil_fitness, gradient_signal
from evil.params import load_config


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("env", choices=["gridworld", "reacher"])
    ap.add_argument("--k", type=int, nargs="+", default=[1, 2, 4, 8])
    ap.add_argument("--population", type=int, nargs="+", default=[16, 32])
    ap.add_argument("--keys", type=int, default=3, help="independent pairs of estimates per (k, population)")
    ap.add_argument("--shared-key", action="store_true", help="one training key for both populations")
    ap.add_argument("--params", default="params.yaml")
    ap.add_argument("overrides", nargs="*", help="dotlist overrides, e.g. evil.gridworld.sigma=0.1")
    args = ap.parse_args()

    cfg = load_config(args.params, args.overrides)
    spec = make_env_from_config(cfg.envs, args.env)
    base = getattr(cfg.evil, args.env)
    demos = load_demos(f"data/experts/{args.env}/train_demos", env=args.env)
    ecfg = dataclasses.replace(base, inner=dataclasses.replace(base.inner, max=max(max(args.k), base.inner.max)))
    run = make_evil(ecfg, spec, demos, diagnostics=False)
    state = run.init(jax.random.PRNGKey(100))
    print(f"{args.env}: sigma {ecfg.sigma}, {' '.join(args.overrides) or '(params.yaml as is)'}")
    print(f"{'k':>3} {'N':>4} {'dim':>6} {'cosine':>15} {'|g|':>15} {'1/sqrt(dim)':>11} {'s':>6}")
    for k in args.k:
        fitness, mean = evil_fitness(run, state, k)
        for n in args.population:
            measure = lambda key, n=n, f=fitness, m=mean: gradient_signal(f, m, ecfg.sigma, key, n, args.shared_key)
            signal = jax.jit(measure)
            start = time.time()
            out = [jax.block_until_ready(signal(jax.random.PRNGKey(1000 + i))) for i in range(args.keys)]
            cos = np.array([float(o["cosine"]) for o in out])
            norm = np.array([float(o[f"norm_{s}"]) for o in out for s in "ab"])
            print(
                f"{k:>3} {n:>4} {mean.shape[0]:>6} {cos.mean():>7.3f}±{cos.std():<7.3f} {norm.mean():>7.3f}±"
                f"{norm.std():<7.3f} {1 / np.sqrt(mean.shape[0]):>11.3f} {time.time() - start:>6.1f}"
            )


if __name__ == "__main__":
    main()
