"""Can an evolved potential make a recovered reward faster to learn? (`evil.shaping`; issue 16 item 5, a probe)

    python benchmarks/shaping_probe.py gridworld --method evil --seed 0 --generations 5 --population 8

Loads the reward a method saved at `data/online/<env>-<method>/seed<seed>/reward`, rescaled by the transfer judge's
one rule (`transfer.<env>.reward_rule`), and runs `ShapingSearch` on the train dynamics with the judge's PPO: the
fitness is the area under a fresh agent's learning curve measured by the recovered reward itself (`--measure
reward`) or by the cross-entropy on the train demos — never the true reward. Prints the ES mean's area per
generation, then, at fresh keys, the agents' normalised TRUE return (expert 1, random 0; from the experts stage)
along the curve with and without the evolved shaping, in the train and the test dynamics, and the env steps each
took to reach 0.9 of the expert's return. Keys are probe keys; nothing here is a pipeline output.
"""

# isort: off
import evil  # noqa: F401  (sets the safe XLA flags before jax is imported)
# isort: on

import argparse
import time

import jax
import jax.numpy as jnp
import numpy as np

from evil.envs import make_env_from_config
from evil.io import load_reward
from evil.params import load_config
from evil.shaping import ShapingConfig, ShapingSearch, steps_to
from evil.transfer import Rescaled, judge_factor
from pipeline.judge import demos_of, expert_reference, judge_ppo


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("env", choices=["gridworld", "reacher"])
    ap.add_argument("--method", default="evil", choices=["evil", "airl"])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--generations", type=int, default=5)
    ap.add_argument("--population", type=int, default=8)
    ap.add_argument("--updates", type=int, default=100, help="PPO updates of each learning curve")
    ap.add_argument("--every", type=int, default=10)
    ap.add_argument("--sigma", type=float, default=0.05)
    ap.add_argument("--lr", type=float, default=0.05)
    ap.add_argument("--measure", default="reward", choices=["reward", "cross_entropy"])
    ap.add_argument("--keys", type=int, default=3, help="fresh keys of the reported curves")
    ap.add_argument("--params", default="params.yaml")
    args = ap.parse_args()
    cfg = load_config(args.params)
    spec = make_env_from_config(cfg.envs, args.env)
    reward, params, _ = load_reward(f"data/online/{args.env}-{args.method}/seed{args.seed}/reward", spec=spec)
    demos = demos_of(spec, "train", "demos")
    rule = getattr(cfg.transfer, args.env).reward_rule
    factor = judge_factor(reward, params, demos) if rule == "true_mean_abs" else 1.0
    scfg = ShapingConfig(
        population=args.population,
        generations=args.generations,
        sigma=args.sigma,
        lr=args.lr,
        num_updates=args.updates,
        every=args.every,
        measure=args.measure,
    )
    scaled = (params, jnp.asarray(factor, jnp.float32))
    search = ShapingSearch(scfg, judge_ppo(cfg, args.env), spec, spec.train_params, Rescaled(reward), scaled, demos)
    state = search.init(jax.random.PRNGKey(0))
    for g in range(args.generations):
        start = time.time()
        state, row = search.generation(state, jax.random.PRNGKey(1))
        f = np.asarray(row["fitness"])
        print(
            f"generation {g}: members' area {f.mean():.3f} (best {f.min():.3f}), the new mean's "
            f"{float(row['mean_area']):.3f} ({args.measure}, lower is better), {time.time() - start:.1f}s",
            flush=True,
        )
    shaped = search.mean_phi(state)
    curve = jax.jit(lambda phi, k, ep: search.curve(phi, k, ep))
    print(f"\nnormalised true return along the curve ({args.keys} fresh keys), steps to 0.9 of the expert:")
    for dynamics in ("train", "test"):
        expert, random = expert_reference(args.env, dynamics)
        for name, phi in (("no shaping", search.phi0), ("evolved", shaped)):
            norm, reached = [], []
            for k in range(args.keys):
                scores, steps = curve(phi, jax.random.PRNGKey(100 + k), spec.params(dynamics))
                n = (-np.asarray(scores["true_return"]) - random) / (expert - random)
                norm.append(n)
                reached.append(float(steps_to(jnp.asarray(n), steps, 0.9)))
            mean = np.mean(norm, axis=0)
            print(f"{dynamics:5s} {name:10s} " + " ".join(f"{v:5.2f}" for v in mean) + f"  steps to 0.9: {reached}")


if __name__ == "__main__":
    main()
