"""Can EvIL's fitness tell rewards apart? One generation of the real ES loop per (k, seed), its reference agents
beside its members: the TRUE reward's fitness, the null reward's (R = 0), and the members' (random rewards near
the initial ES mean) mean, std and best.

    python benchmarks/fitness_signal.py reacher --k 10 20 --seeds 0 1
    python benchmarks/fitness_signal.py reacher evil.reacher.init_policy=bc evil.reacher.critic_warmup=5 \\
        evil.reacher.fitness=cross_entropy_fixed_std --k 10 20

Overrides (dotlist, before `--k`) are any `evil.<env>.*` key. Every agent trains on the train dynamics from the
train demos of `dvc repro experts@<env>` (selection data: nothing here looks at the validation or test dynamics).
The ES can only be steered to the true reward where `null - true` is several times the members' std and the
true reward beats the best member: the printed `ratio` and `beats`.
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
from evil.params import load_config


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("env", choices=["gridworld", "reacher"])
    ap.add_argument("--k", type=int, nargs="+", default=[10, 20])
    ap.add_argument("--seeds", type=int, nargs="+", default=[100, 101], help="probe seeds (not the reported ones)")
    ap.add_argument("--params", default="params.yaml")
    ap.add_argument("overrides", nargs="*", help="dotlist overrides, e.g. evil.reacher.init_policy=bc")
    args = ap.parse_args()

    cfg = load_config(args.params, args.overrides)
    spec = make_env_from_config(cfg.envs, args.env)
    base = getattr(cfg.evil, args.env)
    demos = load_demos(f"data/experts/{args.env}/train_demos", env=args.env)
    print(f"{args.env}: {' '.join(args.overrides) or '(params.yaml as is)'}")
    head = ("k", 4), ("seed", 5), ("true", 8), ("null", 8), ("members", 15), ("best", 8), ("ratio", 7), ("beats", 7)
    print(" ".join(f"{name:>{width}}" for name, width in head), f"{'s':>6}")
    for k in args.k:
        ecfg = dataclasses.replace(base, inner=dataclasses.replace(base.inner, fixed=k, max=max(k, base.inner.max)))
        run = make_evil(ecfg, spec, demos)
        for seed in args.seeds:
            key = jax.random.PRNGKey(seed)
            start = time.time()
            _, row = jax.block_until_ready(run.generation(run.init(key), key))
            fit = np.asarray(row["fitness"])
            true, null = float(row["true_fitness"]), float(row["null_fitness"])
            ratio = (null - true) / max(float(fit.std()), 1e-12)
            print(
                f"{k:>4} {seed:>5} {true:>8.3f} {null:>8.3f} {fit.mean():>8.3f}±{fit.std():<6.3f} {fit.min():>8.3f} "
                f"{ratio:>7.1f} {fit.min() - true:>7.3f} {time.time() - start:>6.1f}"
            )


if __name__ == "__main__":
    main()
