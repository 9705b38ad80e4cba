"""What EvIL's inner loop can reach at k: cross-entropy on the demos of fresh agents trained on the TRUE reward.

    python benchmarks/inner_loop_bound.py gridworld --k 1 5 10 20 40
    python benchmarks/inner_loop_bound.py reacher evil.reacher.ppo.lr=0.003 --k 5 20 40   # overrides before --k
    python benchmarks/inner_loop_bound.py reacher --k 5 10 20 --rivals 4

Uses `evil.<env>.ppo` from params.yaml (plus dotlist overrides) and the train demos of `dvc repro experts@<env>`.
Each k trains `--seeds` agents from fresh random initial policies for k PPO updates, vmapped in one compiled call.
Prints each k's cross-entropy, for continuous actions the squared distance of the policy mean to the expert's
action, the last true return and wall time. If the CE does not fall well below the untrained
policy's at the k EvIL uses, the ES fitness cannot tell rewards apart.

`--rivals N` also trains the same agents (same keys, same pi0) on rewards the ES could settle on instead: the null
reward R = 0 (no signal: PPO only drifts) and N random rewards drawn from EvIL's own reward init
(`evil.<env>.reward`). The fitness can only lead the ES towards the true reward if, at EvIL's k, the true reward's
CE is the lowest of all of them; where the null reward's is lower, the ES optimum is a reward that moves pi0 least.
(The true return column is the env's reward seen during training, also for the rivals.)
"""

# isort: off
import evil  # noqa: F401  (sets the safe XLA flags before jax is imported)
# isort: on

import argparse
import time

import jax
import jax.numpy as jnp
import numpy as np

from evil.demos import load_demos
from evil.envs import make_env_from_config
from evil.fitness import bc_cross_entropy
from evil.params import load_config
from evil.ppo import init_agent, make_policy, make_train


def clipped_action_mse(policy, agent, data: dict) -> jax.Array:
    """Continuous actions: squared distance of the policy mean to the expert's action (both clipped to the action
    box) over the valid demo steps of `data` (obs, actions, mask). Unlike the CE it does not grow when a policy
    grows confident, so it tells "learns another way" from "over-commits"."""
    obs = data["obs"].reshape(-1, data["obs"].shape[-1])
    actions = data["actions"].reshape(-1, data["actions"].shape[-1])
    weight = data["mask"].reshape(-1) / data["mask"].sum()
    mean = jax.vmap(lambda o: policy(agent, o).mean())(obs)
    return (jnp.sum((jnp.clip(mean, -1, 1) - jnp.clip(actions, -1, 1)) ** 2, -1) * weight).sum()


def make_runner(ppo, spec, env, env_params, reward_fn, data: dict, max_k: int):
    """`run(seeds, k, reward_params) -> (CE on data, action MSE, per-update true return)`, one compiled call: each
    seed's agent trained k updates by `ppo` on `reward_fn` (None: the env's own reward) from the fresh pi0 of
    PRNGKey(seed + 100), the same pi0 for every reward."""
    train = make_train(ppo, env, reward_fn, max_updates=max_k)
    policy = make_policy(ppo, spec.action_dim, spec.discrete)

    def one(seed, k, reward_params):
        pi0 = init_agent(ppo, jax.random.PRNGKey(seed + 100), spec.obs_dim, spec.action_dim, spec.discrete)
        ts, m = train(jax.random.PRNGKey(seed), reward_params, env_params, k, pi0)
        mse = jnp.nan if spec.discrete else clipped_action_mse(policy, ts.agent, data)
        return bc_cross_entropy(policy, ts.agent, data, None), mse, m["true_return"]

    return jax.jit(jax.vmap(one, in_axes=(0, None, None)))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("env", choices=["gridworld", "reacher"])
    ap.add_argument("--k", type=int, nargs="+", default=[1, 5, 10, 20, 40])
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--rivals", type=int, default=0, help="also the null reward and this many random rewards")
    ap.add_argument("--params", default="params.yaml")
    ap.add_argument("overrides", nargs="*", help="dotlist overrides, e.g. evil.gridworld.ppo.num_envs=32")
    args = ap.parse_args()

    cfg = load_config(args.params, args.overrides)
    spec = make_env_from_config(cfg.envs, args.env)
    ecfg = getattr(cfg.evil, args.env)
    ppo = ecfg.ppo
    demos = load_demos(f"data/experts/{args.env}/train_demos", env=args.env)
    data = dict(obs=jnp.asarray(demos.obs), actions=jnp.asarray(demos.actions), mask=jnp.asarray(demos.mask))
    max_k = max(args.k)
    reward = ecfg.reward.build(spec)

    def runner(reward_fn):
        """One compiled call: `--seeds` agents trained for k updates on `reward_fn(reward_params, ...)`."""
        return make_runner(ppo, spec, spec.env, spec.train_params, reward_fn, data, max_k)

    # name -> (compiled runner, reward params); None params with the true-reward runner: the env's own reward.
    candidates = {"true": (runner(None), None)}
    if args.rivals:
        learned = runner(reward)
        candidates["null"] = (learned, jax.tree.map(jnp.zeros_like, reward.init(jax.random.PRNGKey(0))))
        for i in range(args.rivals):
            candidates[f"random{i}"] = (learned, reward.init(jax.random.PRNGKey(1000 + i)))

    seeds = jnp.arange(args.seeds)
    start = time.time()
    jax.block_until_ready(candidates["true"][0](seeds, 1, None))
    print(f"{args.env}: {ppo.steps_per_update} env steps per update; compile + k=1 {time.time() - start:.1f}s")
    print(f"{'k':>4} {'reward':<8} {'CE mean':>8} {'CE per seed':<24} {'action MSE':>10} {'true return':>11} {'s':>6}")
    for k in args.k:
        for name, (run, reward_params) in candidates.items():
            start = time.time()
            ce, mse, ret = jax.block_until_ready(run(seeds, k, reward_params))
            ret = np.asarray(ret)[:, :k]
            last = [float(r[np.isfinite(r)][-1]) if np.isfinite(r).any() else float("nan") for r in ret]
            per_seed = " ".join(f"{float(c):.3f}" for c in ce)
            print(
                f"{k:>4} {name:<8} {float(ce.mean()):>8.3f} {per_seed:<24} {float(mse.mean()):>10.3f} "
                f"{np.mean(last):>11.2f} {time.time() - start:>6.1f}"
            )


if __name__ == "__main__":
    main()
