"""Offline EvIL's variants in another Pointmass arena: the stage's own code (`pipeline.offline.run_seed`) on demos
this script makes, so a question about the arena or the model can be answered before any stage or default changes.

    python benchmarks/offline_probe.py --terminate 2d 2e 2f bc          # episodes end on the goal (no re-draw)
    python benchmarks/offline_probe.py --terminate 2d -o offline.model.kind=mlp --seeds 100 101 102

The arena is `offline.demos`'s fixed-goal set (envs.pointmass) with `terminate_on_goal` as given. An expert is
trained there (`experts.pointmass`: its PPO and budget), its one trajectory (key 1) is what every variant sees, 50
held-out rollouts (key 2) and the expert's and a random policy's returns over `evaluation.episodes` are the judge's.
Prints each variant's normalised return per seed (mean ± se), its reward alone judged in the true arena and its
model's held-out one-step MSE. Overrides (`-o key=value`, repeatable) are any params.yaml key. Nothing here is a
pipeline output; use seeds other than the reported ones for any choice.
"""

# isort: off
import evil  # noqa: F401  (sets the safe XLA flags before jax is imported)
# isort: on

import argparse
import dataclasses
import time

import jax
import numpy as np

from evil.demos import Demonstrations, policy_act_fn, rollout, train_expert
from evil.envs import make_env_from_config
from evil.evaluate import episode_returns
from evil.params import load_config
from evil.ppo import make_policy
from evil.recovery import pointmass_set_params
from evil.transfer import random_return
from pipeline.offline import TARGETS, OfflineData, run_seed


def arena_data(cfg, terminate: bool) -> OfflineData:
    spec = make_env_from_config(cfg.envs, "pointmass")
    truth = pointmass_set_params(spec.train_params, cfg.envs.pointmass, cfg.offline.demos)
    truth = truth.replace(terminate_on_goal=terminate)
    spec = dataclasses.replace(spec, train_params=truth)
    ecfg = cfg.experts.pointmass
    agent, _ = train_expert(ecfg.ppo, spec.env, truth, jax.random.PRNGKey(0), ecfg.num_updates)
    act = policy_act_fn(make_policy(ecfg.ppo, spec.action_dim, spec.discrete), agent)
    host = lambda d: Demonstrations.create({}, **{k: np.asarray(v) for k, v in d.arrays().items()})
    demos = host(jax.jit(lambda k: rollout(spec.env, truth, act, k, 1))(jax.random.PRNGKey(1)))
    heldout = host(jax.jit(lambda k: rollout(spec.env, truth, act, k, 50))(jax.random.PRNGKey(2)))
    episodes = cfg.evaluation.episodes
    expert = float(jax.jit(lambda k: episode_returns(spec.env, truth, act, k, episodes).mean())(jax.random.PRNGKey(3)))
    rand = random_return(spec, truth, jax.random.PRNGKey(4), episodes)
    print(f"arena terminate_on_goal={terminate}: expert {expert:.3f}, random {rand:.3f}, the trajectory "
          f"{int(demos.lengths[0])} steps, return {float(demos.returns[0]):.2f}", flush=True)  # fmt: skip
    return OfflineData(spec, demos, heldout, (expert, rand))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("variants", nargs="+", choices=TARGETS)
    ap.add_argument("--terminate", action="store_true", help="episodes end on reaching the goal")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--params", default="params.yaml")
    ap.add_argument("-o", "--override", action="append", default=[], help="a params.yaml override, key=value")
    args = ap.parse_args()
    cfg = load_config(args.params, args.override)
    data = arena_data(cfg, args.terminate)
    for variant in args.variants:
        start = time.time()
        runs = [run_seed(variant, cfg, seed, data) for seed in args.seeds]
        policy = np.array([r["policy"]["normalized_return"] for r in runs])
        alone = [(r.get("reward_in_true_env") or {}).get("normalized_return") for r in runs]
        mse = [r.get("model_heldout_mse") for r in runs]
        se = policy.std(ddof=1) / np.sqrt(len(policy)) if len(policy) > 1 else float("nan")
        fmt = lambda xs: "—" if xs[0] is None else " ".join(f"{x:.3g}" for x in xs)
        print(f"{variant}: normalised return {' '.join(f'{x:.3f}' for x in policy)} (mean {policy.mean():.3f} ± "
              f"{se:.3f}); reward alone {fmt(alone)}; model MSE {fmt(mse)}; {time.time() - start:.0f} s",
              flush=True)  # fmt: skip


if __name__ == "__main__":
    main()
