"""EvIL's fitness along one direction of the reward: a constant reward R(s) = b, for a range of offsets b.

    python benchmarks/offset_scan.py gridworld --k 5 10
    python benchmarks/offset_scan.py gridworld --k 5 --offsets -1 -0.05 0 0.05 1 --seeds 0 1 evil.gridworld.ppo.lr=0.006

In an episodic task a constant reward is not neutral: b < 0 pays the agent to end the episode, b > 0 to make it
last. PPO normalises advantages, so mostly the sign of b matters, not its size. The scan trains every offset's
member from the same training key and the same π₀ for k updates (one vmapped call, exactly as a generation trains
the population) and prints its cross-entropy on the demos and the agent's true return. A fitness that is flat on
each side of b = 0 and jumps at 0 is a plateau the ES cannot climb out of from the wrong side.
"""

# isort: off
import evil  # noqa: F401  (sets the safe XLA flags before jax is imported)
# isort: on

import argparse

import jax
import jax.numpy as jnp
import numpy as np

from evil.demos import load_demos
from evil.envs import make_env_from_config
from evil.es import make_evil
from evil.params import load_config


def output_bias_path(reward_params) -> tuple:
    """Path of the output layer's bias: the bias of the highest-numbered Dense layer."""
    paths = [p for p, _ in jax.tree_util.tree_flatten_with_path(reward_params)[0] if "bias" in jax.tree_util.keystr(p)]
    return max(paths, key=lambda p: jax.tree_util.keystr(p))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("env", help="gridworld | reacher")
    ap.add_argument("--k", type=int, nargs="+", default=[5, 10], help="inner-loop PPO updates")
    ap.add_argument("--offsets", type=float, nargs="+", default=[-1.0, -0.2, -0.05, 0.0, 0.05, 0.2, 1.0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1], help="run seeds (pi0) to scan from")
    ap.add_argument("--keys", type=int, default=2, help="training keys per (seed, k)")
    ap.add_argument("--params", default="params.yaml")
    ap.add_argument("overrides", nargs="*", help="dotlist overrides, e.g. evil.gridworld.ppo.lr=0.006")
    args = ap.parse_args()
    # The flat start: every weight of the output layer zero, so the reward is exactly the output bias.
    overrides = [*args.overrides, f"evil.{args.env}.reward.init_scale=0.0", f"evil.{args.env}.inner.max={max(args.k)}"]
    cfg = load_config(args.params, overrides)
    ecfg = getattr(cfg.evil, args.env)
    spec = make_env_from_config(cfg.envs, args.env)
    demos = load_demos(f"data/experts/{args.env}/train_demos", env=args.env)
    evil_ = make_evil(ecfg, spec, demos, spec.train_params, diagnostics=False)
    offsets = jnp.asarray(args.offsets, jnp.float32)
    print(f"{'seed':>4s} {'k':>3s} {'key':>3s}  " + " ".join(f"{b:>7.2f}" for b in args.offsets) + "   (b)")
    for seed in args.seeds:
        state = evil_.init(jax.random.split(jax.random.PRNGKey(seed))[0])
        genome = evil_.mean_genome(state)
        where = output_bias_path(genome["reward"])
        population = jax.tree.map(lambda x: jnp.repeat(x[None], len(offsets), 0), genome)
        population["reward"] = jax.tree_util.tree_map_with_path(
            lambda p, x, where=where: (
                jnp.broadcast_to(offsets.reshape((-1,) + (1,) * (x.ndim - 1)), x.shape) if p == where else x
            ),
            population["reward"],
        )
        for k in args.k:
            for t in range(args.keys):
                fit, ret = evil_.evaluate_population(state, population, jax.random.PRNGKey(100 + t), k)
                print(f"{seed:4d} {k:3d} {t:3d}  CE " + " ".join(f"{v:7.3f}" for v in np.asarray(fit)))
                print(f"{'':14s}return " + " ".join(f"{v:7.2f}" for v in np.asarray(ret)))


if __name__ == "__main__":
    main()
