"""Does Reacher have one way to act well? Experts trained independently, side by side with the demos' expert.

    python benchmarks/reacher_optima.py                    # 4 agents x 500 updates, the experts' own recipe
    python benchmarks/reacher_optima.py --agents 6 --updates 250

EvIL's fitness is the cross-entropy of a trained policy on the expert's (s, a). It can only steer the ES to the
true reward if an agent trained on the true reward acts like *this* expert. Here N agents are trained exactly as
`experts@reacher` trained the expert (`experts.reacher.ppo`, `experts.reacher.num_updates`, the train dynamics,
the true reward) from other seeds, and each is set beside the expert (`data/experts/reacher/train_agent.msgpack`)
and an untrained policy:

- CE and action MSE (policy mean against the demo action, both clipped to the action box) on the train demos;
- return over the same fresh episodes (same reset keys for every policy; actions sampled, as the judge does);
- elbow: from the same initial states, each policy's greedy rollout; the share of episodes that end on the same
  elbow side (sign of sin(q2 - q1)) as the expert's, among those where both end within `--near` of the goal
  (two joint configurations put the fingertip on most goals);
- the CE split by branch: each policy's greedy rollout from each demo episode's own initial state, and its CE on
  that demo episode, averaged over the episodes it ends on the demo's elbow side and over those it ends on the other.

`--control-cost C` asks whether a narrower optimum changes that: the same task paying exp(-|tip - goal|^2) -
C |a|^2 (`ControlCost`, a subclass of gymnax's Reacher, only here). There agent 0 of `--agents + 1` plays the
expert and rolls out the demos (`experts.reacher.demos` episodes); the others are set beside it.

`--k K ...` then trains `--agents` fresh agents per k with EvIL's inner loop (`evil.reacher.ppo`, k updates) on
the true reward and on R = 0 from the same pi0 and keys, and prints their CE on the demos: the lead EvIL's fitness
would need.

Train dynamics and train demos only (nothing here looks at validation or test dynamics).
"""

# isort: off
import evil  # noqa: F401  (sets the safe XLA flags before jax is imported)
# isort: on

import argparse
import time

import jax
import jax.numpy as jnp
import numpy as np
from gymnax.environments.misc.reacher import Reacher
from inner_loop_bound import clipped_action_mse, make_runner

from evil.demos import load_demos, policy_act_fn, rollout
from evil.envs import make_env_from_config
from evil.envs.reacher import fingertip_xy, goal_xy
from evil.io import load_params
from evil.params import load_config
from evil.ppo import init_agent, make_policy, make_train


class ControlCost(Reacher):
    """gymnax's Reacher paying exp(-|fingertip - goal|^2) - cost * |a|^2 (a clipped to the action box)."""

    def __init__(self, cost: float):
        super().__init__(num_joints=2)
        self.cost = float(cost)

    def step_env(self, key, state, action, params):
        obs, state, reward, done, info = super().step_env(key, state, action, params)
        return obs, state, reward - self.cost * jnp.sum(jnp.clip(action, -1.0, 1.0) ** 2), done, info


def elbow_side(obs: jax.Array) -> jax.Array:
    """sign(sin(q2 - q1)) from Reacher observations [cos q1, cos q2, sin q1, sin q2, ...] (absolute link angles)."""
    return jnp.sign(obs[..., 3] * obs[..., 0] - obs[..., 1] * obs[..., 2])


def state_of(env, params, obs: jax.Array):
    """The gymnax Reacher state behind an initial observation (time 0)."""
    angles = jnp.arctan2(obs[2:4], obs[0:2])
    return env.reset_env(jax.random.PRNGKey(0), params)[1].replace(angles=angles, angle_vels=obs[4:6], goal_xy=obs[6:8])


def greedy_from(env, params, policy, agent, obs0: jax.Array, horizon: int) -> jax.Array:
    """Final observation of the policy's greedy rollout from the state behind `obs0` (no reset: `step_env`)."""

    def step(carry, _):
        obs, state = carry
        action = jnp.clip(policy(agent, obs).mode(), -1.0, 1.0)
        obs, state = env.step_env(jax.random.PRNGKey(0), state, action, params)[:2]
        return (obs, state), None

    return jax.lax.scan(step, (obs0, state_of(env, params, obs0)), None, length=horizon)[0][0]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--agents", type=int, default=4)
    ap.add_argument("--updates", type=int, default=None, help="default: experts.reacher.num_updates")
    ap.add_argument("--episodes", type=int, default=200)
    ap.add_argument("--near", type=float, default=0.3, help="fingertip-goal distance counted as reached")
    ap.add_argument("--control-cost", type=float, default=0.0, help="> 0: the task with this control cost")
    ap.add_argument("--k", type=int, nargs="*", default=[], help="EvIL inner-loop lengths for true vs R = 0")
    ap.add_argument("--params", default="params.yaml")
    args = ap.parse_args()

    cfg = load_config(args.params)
    spec = make_env_from_config(cfg.envs, "reacher")
    ppo = cfg.experts.reacher.ppo
    updates = args.updates or cfg.experts.reacher.num_updates
    env, params = spec.env, spec.train_params
    if args.control_cost > 0:
        env = ControlCost(args.control_cost)
    policy = make_policy(ppo, spec.action_dim, spec.discrete)

    train = make_train(ppo, env, None, max_updates=updates)
    start = time.time()
    own_expert = args.control_cost > 0  # then agent 0 is the expert and the others are set beside it
    seeds = 1000 + jnp.arange(args.agents + own_expert)  # not experts@reacher's key: fold_in(PRNGKey(seed), dynamics)
    agents = jax.jit(jax.vmap(lambda s: train(jax.random.PRNGKey(s), None, params, updates)[0].agent))(seeds)
    agents = jax.block_until_ready(agents)
    task = f"control cost {args.control_cost}" if own_expert else "the shipped task"
    took = time.time() - start
    print(f"reacher, {task}: {len(seeds)} agents x {updates} updates of the experts' recipe in {took:.0f} s")
    agents = [jax.tree.map(lambda x, i=i: x[i], agents) for i in range(len(seeds))]
    if own_expert:
        expert, agents = agents[0], agents[1:]
        act = policy_act_fn(policy, expert)
        demos = jax.jit(lambda k: rollout(env, params, act, k, cfg.experts.reacher.demos))(jax.random.PRNGKey(3))
    else:
        template = init_agent(ppo, jax.random.PRNGKey(0), spec.obs_dim, spec.action_dim, spec.discrete)
        expert = load_params("data/experts/reacher/train_agent.msgpack", template)
        demos = load_demos("data/experts/reacher/train_demos", env="reacher")
    data = dict(obs=jnp.asarray(demos.obs), actions=jnp.asarray(demos.actions), mask=jnp.asarray(demos.mask))
    demo_obs, demo_mask = data["obs"], data["mask"].astype(jnp.float32)
    horizon = demos.obs.shape[1]

    key = jax.random.PRNGKey(7)

    @jax.jit
    def judge(agent):
        mse = clipped_action_mse(policy, agent, data)
        std = policy(agent, demo_obs[0, 0]).stddev()  # state-independent in these policies
        sampled = rollout(env, params, policy_act_fn(policy, agent), key, args.episodes)
        greedy = rollout(env, params, policy_act_fn(policy, agent, greedy=True), key, args.episodes)
        last = greedy.next_obs[:, -1]  # same keys: the same initial states and goals for every policy
        dist = jnp.linalg.norm(fingertip_xy(last) - goal_xy(last), axis=-1)
        ret = (sampled.rewards * sampled.mask).sum(1).mean()
        # Per demo episode: where this policy takes the episode's own start, and its CE on the expert's actions.
        ends = jax.vmap(lambda o: greedy_from(env, params, policy, agent, o, horizon))(demo_obs[:, 0])
        logp = jax.vmap(jax.vmap(lambda o, a: policy(agent, o).log_prob(a)))(demo_obs, data["actions"]) * demo_mask
        episode_ce, ce = -logp.sum(1) / demo_mask.sum(1), -logp.sum() / demo_mask.sum()
        same = elbow_side(ends) == elbow_side(demo_obs[:, -1])
        split = jnp.stack([(episode_ce * same).sum() / same.sum(), (episode_ce * ~same).sum() / (~same).sum()])
        extra = split, same.mean()
        return ce, mse, std.mean(), ret, elbow_side(last), dist, extra

    rows = {"expert (the demos')": expert, "untrained": init_agent(ppo, key, spec.obs_dim, spec.action_dim, False)}
    rows |= {f"independent {i}": agent for i, agent in enumerate(agents)}
    results = {name: judge(agent) for name, agent in rows.items()}
    ref_side, ref_dist = results["expert (the demos')"][4:6]
    print(
        f"{'policy':<20} {'CE':>8} {'act MSE':>8} {'sigma':>6} {'return':>7} {'reached':>8} {'same elbow':>10} "
        f"| demo episodes: {'same side':>9} {'its CE':>7} {'other CE':>8}"
    )
    for name, (ce, mse, std, ret, side, dist, (split, share)) in results.items():
        both = (dist < args.near) & (ref_dist < args.near)
        same = float(((side == ref_side) & both).sum() / max(int(both.sum()), 1))
        print(
            f"{name:<20} {float(ce):>8.3f} {float(mse):>8.3f} {float(std):>6.3f} {float(ret):>7.1f} "
            f"{float((dist < args.near).mean()):>8.2f} {same:>10.2f} | {'':>14}{float(share):>9.2f} "
            f"{float(split[0]):>7.2f} {float(split[1]):>8.2f}"
        )
    if args.k:
        fitness_lead(cfg, spec, env, params, data, args.k, args.agents)


def fitness_lead(cfg, spec, env, params, data: dict, ks, agents: int) -> None:
    """CE on the demos of agents trained k updates by EvIL's inner loop on the true reward and on R = 0 (same pi0s:
    `inner_loop_bound.make_runner`, whose --rivals prints the same on the shipped task)."""
    ppo, seeds = cfg.evil.reacher.ppo, jnp.arange(agents)
    true = make_runner(ppo, spec, env, params, None, data, max(ks))
    null = make_runner(ppo, spec, env, params, lambda p, o, a, n: jnp.zeros(()), data, max(ks))
    print(f"EvIL's inner loop (evil.reacher.ppo), {agents} agents per k from the same pi0s: CE on the demos")
    print(f"{'k':>5} {'true':>8} {'null':>8} {'null - true':>12} {'per seed':<}")
    for k in ks:
        ce_true, ce_null = np.asarray(true(seeds, k, None)[0]), np.asarray(null(seeds, k, None)[0])
        lead = ce_null - ce_true
        per_seed = " ".join(f"{x:+.3f}" for x in lead)
        print(f"{k:>5} {ce_true.mean():>8.3f} {ce_null.mean():>8.3f} {lead.mean():>+12.3f} {per_seed}")


if __name__ == "__main__":
    main()
