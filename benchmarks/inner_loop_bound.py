"""What EvIL's inner loop can reach at k: cross-entropy on the demos of fresh agents trained on the TRUE reward.

    python benchmarks/inner_loop_bound.py gridworld --k 1 5 10 20 40
    python benchmarks/inner_loop_bound.py reacher --k 5 20 40 evil.reacher.ppo.lr=0.003

Uses `evil.<env>.ppo` from params.yaml (plus dotlist overrides) and the train demos of `dvc repro experts@<env>`.
Each k trains `--seeds` agents from fresh random initial policies for k PPO updates, vmapped in one compiled call.
Prints each k's cross-entropy, last true return and wall time. If the CE does not fall well below the untrained
policy's at the k EvIL uses, the ES fitness cannot tell rewards apart.
"""

# isort: off
import evil  # noqa: F401  (sets the safe XLA flags before jax is imported)
# isort: on

import argparse
import time

import jax
import jax.numpy as jnp
import numpy as np

from evil.config import load_config
from evil.demos import load_demos
from evil.envs import make_env_from_config
from evil.fitness import bc_cross_entropy
from evil.ppo import init_agent, make_policy, make_train


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("env", choices=["gridworld", "reacher"])
    ap.add_argument("--k", type=int, nargs="+", default=[1, 5, 10, 20, 40])
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--params", default="params.yaml")
    ap.add_argument("overrides", nargs="*", help="dotlist overrides, e.g. evil.gridworld.ppo.num_envs=32")
    args = ap.parse_args()

    cfg = load_config(args.params, args.overrides)
    spec = make_env_from_config(cfg.envs, args.env)
    ppo = getattr(cfg.evil, args.env).ppo.build()
    demos = load_demos(f"data/experts/{args.env}/train_demos", env=args.env)
    data = dict(obs=jnp.asarray(demos.obs), actions=jnp.asarray(demos.actions), mask=jnp.asarray(demos.mask))
    policy = make_policy(ppo, spec.action_dim, spec.discrete)
    train = make_train(ppo, spec.env, None, max_updates=max(args.k))

    def one(seed, k):
        pi0 = init_agent(ppo, jax.random.PRNGKey(seed + 100), spec.obs_dim, spec.action_dim, spec.discrete)
        ts, m = train(jax.random.PRNGKey(seed), None, spec.train_params, k, pi0)
        return bc_cross_entropy(policy, ts.agent, data, None), m["true_return"]

    run = jax.jit(jax.vmap(one, in_axes=(0, None)))
    seeds = jnp.arange(args.seeds)
    start = time.time()
    jax.block_until_ready(run(seeds, 1))
    print(f"{args.env}: {ppo.steps_per_update} env steps per update; compile + k=1 {time.time() - start:.1f}s")
    print(f"{'k':>4} {'CE mean':>8} {'CE per seed':<24} {'true return':>11} {'s':>6}")
    for k in args.k:
        start = time.time()
        ce, ret = jax.block_until_ready(run(seeds, k))
        ret = np.asarray(ret)[:, :k]
        last = [float(r[np.isfinite(r)][-1]) if np.isfinite(r).any() else float("nan") for r in ret]
        per_seed = " ".join(f"{float(c):.3f}" for c in ce)
        print(f"{k:>4} {float(ce.mean()):>8.3f} {per_seed:<24} {np.mean(last):>11.2f} {time.time() - start:>6.1f}")


if __name__ == "__main__":
    main()
