"""Compile time and seconds per EvIL generation on gridworld as the inner loop grows (k = 1, 2, ...).

    python benchmarks/es_generation.py --population 16 --max-k 5

Demonstrations are random-walk episodes: the cost of a generation does not depend on what the demos contain.
The PPO settings are the small ones of tests/test_ppo.py. Prints one line per generation and a summary.
"""

# isort: off
import evil  # noqa: F401  (sets the safe XLA flags before jax is imported)
# isort: on

import argparse
import time

import jax

from evil.config import DistillConfig, EvilConfig, InnerLoopConfig
from evil.demos import rollout
from evil.envs import make_env
from evil.es import make_evil
from evil.evaluate import random_act_fn
from evil.ppo import PPOConfig


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--population", type=int, default=16)
    ap.add_argument("--max-k", type=int, default=5)
    ap.add_argument("--demos", type=int, default=10)
    ap.add_argument("--no-diagnostics", action="store_true", help="skip the mean-reward and true-reward runs")
    ap.add_argument("--no-distill", action="store_true", help="skip the L1 distillation of the new mean")
    args = ap.parse_args()

    spec = make_env("gridworld")
    act = random_act_fn(spec.env, spec.train_params)
    demos = jax.jit(lambda k: rollout(spec.env, spec.train_params, act, k, args.demos))(jax.random.PRNGKey(0))
    cfg = EvilConfig(
        population=args.population,
        inner=InnerLoopConfig(start=1, every=1, max=args.max_k),
        distill=DistillConfig(enabled=not args.no_distill),
        ppo=PPOConfig(num_envs=8, num_steps=16, num_minibatches=2, update_epochs=2, lr=3e-3, hidden=32),
    )
    ev = make_evil(cfg, spec, demos, diagnostics=not args.no_diagnostics)
    state = ev.init(jax.random.PRNGKey(1))
    key = jax.random.PRNGKey(2)

    t0 = time.perf_counter()
    compiled = ev._generation_jit.lower(state, key, ev._data).compile()
    compile_s = time.perf_counter() - t0
    print(
        f"device={jax.devices()[0].device_kind} population={args.population} "
        f"diagnostics={not args.no_diagnostics} distill={not args.no_distill}"
    )
    print(f"trace+compile: {compile_s:.1f} s")
    for _ in range(args.max_k):
        t = time.perf_counter()
        state, row = compiled(state, key, ev._data)
        jax.block_until_ready(row)
        dt = time.perf_counter() - t
        steps = int(row["inner_updates"]) * ev.ppo.steps_per_update
        fit = float(row["fitness_mean"])
        print(f"k={int(row['k'])}: {dt:.3f} s/generation  fitness_mean={fit:.3f}  env_steps={steps}")


if __name__ == "__main__":
    main()
