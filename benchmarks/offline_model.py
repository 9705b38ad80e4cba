"""How good a transition model is one Pointmass expert trajectory? (offline EvIL's premise; `evil.envs.learned`)

    python benchmarks/offline_model.py                                   # the train set, VAE and MLP, 3 keys
    python benchmarks/offline_model.py --set no-obstacle --kind vae --fraction 1 0.2 --updates 300

For each demo set (the experts stage's single-trajectory `<set>_demos_n1`, and its 20-trajectory `<set>_demos` as
the reference with more data), model kind, fraction of the transitions and key, the model is fit (`fit_model`) and
judged two ways:

* one-step MSE per dimension on the set's held-out expert rollouts (`<set>_heldout`), on every step and on the
  steps that do not reach the goal (reaching it re-draws the agent at random: no model can predict where), beside
  the reference of predicting no motion at all;
* the model's usefulness for RL: fresh PPO agents (`transfer.pointmass.ppo`, `--updates` updates) trained INSIDE the
  learned environment on the true reward's definition applied to the model's next observation (1 when the agent
  lies within the goal radius of the goal), then run in the TRUE dynamics of the set: normalised return against the
  set's expert (1) and a random policy (0), beside PPO trained in the true dynamics on the env's own reward with
  the same key and budget (what a perfect model would give).

Keys are probe keys, not the reported seeds; nothing here is a pipeline output.
"""

# isort: off
import evil  # noqa: F401  (sets the safe XLA flags before jax is imported)
# isort: on

import argparse
import dataclasses
import functools
import time

import jax
import jax.numpy as jnp
import numpy as np

from evil.demos import load_demos, policy_act_fn
from evil.envs import make_env_from_config
from evil.envs.learned import ModelConfig, fit_model, learned_spec, make_model, one_step_mse
from evil.evaluate import episode_returns, normalized_return
from evil.params import load_config
from evil.ppo import make_policy, make_train
from evil.recovery import pointmass_set_params
from evil.transfer import random_return


def set_params(cfg, spec, name: str):
    if name in ("train", "val", "test"):
        return spec.params(name)
    return pointmass_set_params(spec.train_params, cfg.envs.pointmass, name)


def without_redraws(demos):
    """The held-out steps that do not reach the goal, as a demo set of one-step trajectories."""
    obs, act, nxt = demos.flat()
    keep = np.asarray(demos.rewards).reshape(-1)[np.asarray(demos.mask).reshape(-1)] <= 0
    n = int(keep.sum())
    return dataclasses.replace(
        demos,
        obs=obs[keep][:, None],
        actions=act[keep][:, None],
        next_obs=nxt[keep][:, None],
        rewards=np.zeros((n, 1), np.float32),
        mask=np.ones((n, 1), bool),
    )


def standing_still(demos) -> float:
    obs, _, nxt = demos.flat()
    return float(np.mean((obs - nxt) ** 2))


@functools.cache
def _trainer(ppo, env, reward_fn, updates: int):
    """One compiled PPO training per (env, reward): the env params are an argument, so every model of a kind (and
    every key) shares it instead of compiling its own."""
    train = make_train(ppo, env, reward_fn, max_updates=updates)
    return jax.jit(lambda key, env_params: train(key, None, env_params, updates)[0].agent)


@functools.cache
def _evaluator(ppo, env, action_dim: int, discrete: bool, episodes: int, horizon: int):
    policy = make_policy(ppo, action_dim, discrete)
    act = lambda agent: policy_act_fn(policy, agent)
    run = lambda agent, env_params, key: episode_returns(env, env_params, act(agent), key, episodes, horizon)
    return jax.jit(lambda agent, env_params, key: run(agent, env_params, key).mean())


def judged(args, spec, ppo, truth, episodes, random, expert, train_spec, reward_fn, key) -> float:
    """Normalised true return (in `truth`) of a PPO agent trained in `train_spec` on `reward_fn`."""
    agent = _trainer(ppo, train_spec.env, reward_fn, args.updates)(key, train_spec.train_params)
    horizon = int(truth.max_steps_in_episode)
    evaluate = _evaluator(ppo, spec.env, spec.action_dim, spec.discrete, episodes, horizon)
    return normalized_return(float(evaluate(agent, truth, jax.random.PRNGKey(7))), random, expert)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--set", nargs="+", default=["train"], help="train | val | test | obstacle | no-obstacle")
    ap.add_argument("--kind", nargs="+", default=["vae", "mlp"])
    ap.add_argument("--fraction", type=float, nargs="+", default=[1.0])
    ap.add_argument("--updates", type=int, default=300, help="PPO updates of each agent")
    ap.add_argument("--keys", type=int, default=3)
    ap.add_argument("--params", default="params.yaml")
    ap.add_argument("overrides", nargs="*", help="dotlist overrides of params.yaml")
    args = ap.parse_args()
    cfg = load_config(args.params, args.overrides)
    spec = make_env_from_config(cfg.envs, "pointmass")
    ppo = cfg.transfer.pointmass.ppo
    episodes = cfg.evaluation.episodes
    radius = float(spec.train_params.goal_radius)

    def indicator(params, obs, action, next_obs):  # the true reward's definition, on the model's next observation
        return (jnp.linalg.norm(next_obs[:2] - next_obs[2:]) < radius).astype(jnp.float32)

    print(
        f"{'set':12s} {'data':5s} {'kind':4s} {'frac':>4s} {'mse all':>8s} {'still':>8s} {'mse move':>8s} "
        f"{'still':>8s} {'norm ret (model)':>17s} {'norm ret (true env)':>19s} {'fit s':>6s}"
    )
    for name in args.set:
        truth = set_params(cfg, spec, name)
        true_spec = dataclasses.replace(spec, train_params=truth)
        held = load_demos(f"data/experts/pointmass/{name}_heldout", spec=spec)
        moves = without_redraws(held)
        meta = load_demos(f"data/experts/pointmass/{name}_demos", spec=spec).meta
        expert = float(meta["expert_return"])
        random = random_return(spec, truth, jax.random.PRNGKey(99), episodes)
        judge = functools.partial(judged, args, spec, ppo, truth, episodes, random, expert)
        reference = [judge(true_spec, None, jax.random.PRNGKey(1000 + k)) for k in range(args.keys)]
        for data in ("n1", "n20"):
            demos = load_demos(f"data/experts/pointmass/{name}_demos" + ("_n1" if data == "n1" else ""), spec=spec)
            for kind in args.kind:
                for frac in args.fraction:
                    rows = []
                    for k in range(args.keys):
                        model = make_model(ModelConfig(kind=kind, fraction=frac), spec)
                        start = time.time()
                        params, _ = fit_model(model, demos, jax.random.PRNGKey(k))
                        fit_s = time.time() - start
                        decoder = params["decoder"]
                        mse = one_step_mse(model, decoder, held, jax.random.PRNGKey(50 + k))
                        mse_move = one_step_mse(model, decoder, moves, jax.random.PRNGKey(50 + k))
                        inside = learned_spec(spec, model, decoder, demos)
                        rows.append((mse, mse_move, judge(inside, indicator, jax.random.PRNGKey(1000 + k)), fit_s))
                    r = np.asarray(rows)
                    print(
                        f"{name:12s} {data:5s} {kind:4s} {frac:4.2f} {r[:, 0].mean():8.4f} "
                        f"{standing_still(held):8.4f} {r[:, 1].mean():8.4f} {standing_still(moves):8.4f} "
                        f"{r[:, 2].mean():8.3f} ± {r[:, 2].std():5.3f} {np.mean(reference):11.3f} ± "
                        f"{np.std(reference):5.3f} {r[:, 3].mean():6.1f}",
                        flush=True,
                    )
    print(
        f"(expert = 1, random = 0 in the set's true dynamics; {args.keys} keys, {args.updates} PPO updates, "
        f"{episodes} episodes)"
    )


if __name__ == "__main__":
    main()
