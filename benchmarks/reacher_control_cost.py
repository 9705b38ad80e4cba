"""EvIL on a Reacher whose optimum is narrower: the same task with a control cost, end to end, validation only.

    python benchmarks/reacher_control_cost.py --cost 0.1 --seeds 100 101
    python benchmarks/reacher_control_cost.py --cost 0.1 evil.reacher.reward.state_action=true --seeds 100 101

`reacher_optima.py` found that the shipped Reacher (exp(-|fingertip - goal|^2), no control cost) has many optimal
policies, so the cross-entropy to one expert does not single out its reward; with a control cost C |a|^2 the true
reward's agents lead R = 0's on the demos at k = 8 and 32 on every seed. This asks whether EvIL then recovers a
reward that transfers. Everything is rebuilt in this task (`reacher_optima.ControlCost`): experts on the train
(torque 1) and validation (torque 5) dynamics with `experts.reacher`, the train demos (`experts.reacher.demos`
episodes) and validation held-out rollouts, EvIL exactly as stage `online@reacher-evil` runs it (`evil.reacher`
plus dotlist overrides, seed = PRNGKey(seed)), and the pipeline's judge (`transfer.reacher`: fresh PPO agents,
the same rescaling rule) on the validation dynamics. Beside it, with the same judge keys: the task's own reward,
R = 0, and BC (`baselines.reacher.bc`) on the same demos. The test dynamics are not looked at: this is a question
about the task's definition, not a result.
"""

# isort: off
import evil  # noqa: F401  (sets the safe XLA flags before jax is imported)
import pipeline  # noqa: F401  (the stages' shared compilation cache, also before jax)
# isort: on

import argparse
import dataclasses
import json
import time

import jax
import jax.numpy as jnp
from reacher_optima import ControlCost

from evil.baselines.bc import make_bc
from evil.demos import policy_act_fn, rollout, train_expert
from evil.envs import make_env_from_config
from evil.es import make_evil
from evil.evaluate import episode_returns, normalized_return
from evil.params import load_config
from evil.ppo import make_policy
from evil.runner import train_evil
from evil.transfer import Rescaled, evaluate_agents, judge_factor, random_return, train_on_reward
from pipeline.judge import judge_key


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--cost", type=float, default=0.1)
    ap.add_argument("--seeds", type=int, nargs="+", default=[100, 101], help="validation seeds")
    ap.add_argument("--params", default="params.yaml")
    ap.add_argument("overrides", nargs="*", help="dotlist overrides, e.g. evil.reacher.reward.state_action=true")
    args = ap.parse_args()
    cfg = load_config(args.params, args.overrides)
    base = make_env_from_config(cfg.envs, "reacher")
    spec = dataclasses.replace(base, env=ControlCost(args.cost))
    xcfg, tcfg, ecfg = cfg.experts.reacher, cfg.transfer.reacher, cfg.evil.reacher
    episodes = cfg.evaluation.episodes

    start = time.time()
    refs, demos, heldout = {}, {}, {}
    for i, dyn in enumerate(("train", "val")):
        params = spec.params(dyn)
        expert, _ = train_expert(xcfg.ppo, spec.env, params, jax.random.PRNGKey(50 + i), xcfg.num_updates)
        act = policy_act_fn(make_policy(xcfg.ppo, spec.action_dim, False), expert)
        demos[dyn] = jax.jit(lambda k, a=act, p=params: rollout(spec.env, p, a, k, xcfg.demos))(jax.random.PRNGKey(60))
        heldout[dyn] = jax.jit(lambda k, a=act, p=params: rollout(spec.env, p, a, k, xcfg.heldout))(
            jax.random.PRNGKey(61)
        )
        ret = jax.jit(lambda k, a=act, p=params: episode_returns(spec.env, p, a, k, episodes).mean())
        refs[dyn] = float(ret(jax.random.PRNGKey(62))), random_return(spec, params, jax.random.PRNGKey(63), episodes)
    print(f"control cost {args.cost}: experts (return, random) {refs} in {time.time() - start:.0f} s", flush=True)

    def judge(reward_fn, reward_params, key, dyn="val"):
        """The pipeline's judge (`pipeline.judge.judge_reward`) in this task: same rule, PPO, budget, keys."""
        k_train, k_eval = jax.random.split(key)
        factor = judge_factor(reward_fn, reward_params, demos["train"]) if reward_fn is not None else 1.0
        fn, rp = (None, None) if reward_fn is None else (Rescaled(reward_fn), (reward_params, jnp.float32(factor)))
        agents, _ = train_on_reward(spec, spec.params(dyn), fn, rp, tcfg.ppo, tcfg.num_updates, k_train, tcfg.seeds)
        rets, ces = evaluate_agents(spec, spec.params(dyn), tcfg.ppo, agents, k_eval, episodes, heldout[dyn])
        return round(normalized_return(float(rets.mean()), refs[dyn][1], refs[dyn][0]), 3), round(float(ces.mean()), 3)

    evil_ = make_evil(ecfg, spec, demos["train"], spec.train_params)
    zero = jax.tree.map(jnp.zeros_like, evil_.reward.init(jax.random.PRNGKey(0)))
    bc_fit = jax.jit(make_bc(cfg.baselines.reacher.bc, tcfg.ppo, spec))
    for seed in args.seeds:
        key = judge_key(seed, "val")
        row = {"seed": seed, "true_reward": judge(None, None, key), "null_reward": judge(evil_.reward, zero, key)}
        bc_agent, _ = bc_fit(jax.random.PRNGKey(seed), demos["train"])
        bc_ret, bc_ce = evaluate_agents(
            spec, spec.val_params, tcfg.ppo, jax.tree.map(lambda x: x[None], bc_agent), key, episodes, heldout["val"]
        )
        row["bc"] = (
            round(normalized_return(float(bc_ret.mean()), refs["val"][1], refs["val"][0]), 3),
            round(float(bc_ce.mean()), 3),
        )
        t0 = time.time()
        state, hist = train_evil(ecfg, spec, demos["train"], jax.random.PRNGKey(seed), ecfg.generations, evil=evil_)
        fitness = hist["mean_fitness"]
        row |= {
            "evil_s": round(time.time() - t0),
            "mean_fitness": [round(float(f), 3) for f in fitness[::5]] + [round(float(fitness[-1]), 3)],
            "true_fitness": round(float(hist["true_fitness"][-1]), 3),
            "null_fitness": round(float(hist["null_fitness"][-1]), 3),
            "evil": judge(evil_.reward, evil_.mean_genome(state)["reward"], key),
            "evil_on_train": judge(evil_.reward, evil_.mean_genome(state)["reward"], judge_key(seed, "train"), "train"),
        }
        print(json.dumps(row), flush=True)  # (normalised return, CE on held-out) on the validation dynamics


if __name__ == "__main__":
    main()
