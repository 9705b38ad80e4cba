"""The Pointmass simulator's one-step error on a recovery demo set, over candidate obstacles (issue 14).

    python benchmarks/transition_landscape.py                      # the obstacle and no-obstacle sets of params.yaml
    python benchmarks/transition_landscape.py envs.pointmass.obstacle_theta=-0.785398   # another truth's demos

`evil.transitions.pointmass_step_error` averaged over experts@pointmass's demos (the stage's own, checked against
the set's env params), at named obstacles (the truth, the search's start, none, a bigger / smaller / shifted one)
and on a 19 x 19 grid of centres at the truth's radius (the grid printed every other row and column, north up).
0 means the obstacle predicts every demo step. No training: the error needs only the known simulator.
"""

from __future__ import annotations

# isort: off
import evil  # noqa: F401  (sets the safe XLA flags before jax is imported)
import pipeline  # noqa: F401  (the stages' shared compilation cache, also before jax)
# isort: on

import argparse

import jax
import jax.numpy as jnp
import numpy as np

import pipeline.underspecified as us
from evil import recovery, transitions
from evil.params import load_config


def genome(r: float, theta: float, radius: float) -> dict:
    leaves = recovery.init_env_leaves({"obstacle_r": r, "obstacle_theta": theta, "obstacle_radius": radius})
    return {"reward": {}, "env": leaves}


def stack(genomes: list[dict]) -> dict:
    return jax.tree.map(lambda *x: jnp.stack(x), *genomes)


def per_step(g: dict, data: dict) -> np.ndarray:
    """Each valid demo step's error at genome `g` (float[valid steps])."""
    sq, valid = transitions.step_errors(transitions.pointmass_step_error, recovery.pointmass_genome_to_env_params)(
        g, data
    )
    return np.asarray(sq)[np.asarray(valid) > 0]


def reached(params, data: dict) -> int:
    """Valid demo steps whose move, in the demos' own arena, lands on the goal (the simulator's re-draws)."""
    mask = np.asarray(data["mask"], bool)
    obs, act = (np.asarray(data[k])[mask] for k in ("obs", "actions"))
    return int(np.asarray(jax.vmap(lambda o, a: transitions.pointmass_predict(params, o, a)[1])(obs, act)).sum())


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("overrides", nargs="*", help="config overrides (dotlist), as the stage takes them")
    args = ap.parse_args(argv)
    cfg = load_config("params.yaml", args.overrides)
    e = cfg.envs.pointmass
    truth = (float(e.obstacle_r), float(e.obstacle_theta), float(e.obstacle_radius))
    r0 = cfg.recovery.pointmass
    named = {
        "truth": truth,
        "search start": (r0.init_obstacle_r, r0.init_obstacle_theta, r0.init_obstacle_radius),
        "none (radius 1e-4)": (truth[0], truth[1], 1e-4),
        "radius x0.8": (truth[0], truth[1], 0.8 * truth[2]),
        "radius x1.2": (truth[0], truth[1], 1.2 * truth[2]),
        "centre 0.05 farther out": (truth[0] + 0.05, truth[1], truth[2]),
    }
    xs = np.linspace(-0.9, 0.9, 19)
    cells = [(float(np.hypot(x, y)), float(np.arctan2(y, x)), truth[2]) for y in xs for x in xs]
    error = jax.jit(jax.vmap(us.transition_error_fn(), (0, None)))
    for name in ("obstacle", "no-obstacle"):
        _, base = us._set_params(cfg, name)
        demos = us._demos(cfg, name, "demos")
        data = us.demo_data(demos, base)
        print(f"\n{name} demos ({int(np.asarray(demos.mask).sum())} steps); truth obstacle r, theta, radius = {truth}")
        print(f"  steps onto the goal (re-drawn): {reached(base, data)}; steps an open arena mispredicts: "
              f"{int((per_step(genome(truth[0], truth[1], 1e-4), data) > 1e-9).sum())}")  # fmt: skip
        values = np.asarray(error(stack([genome(*v) for v in named.values()]), data))
        for label, value in zip(named, values, strict=True):
            print(f"  {label:26s} {value:.5f}")
        grid = np.asarray(error(stack([genome(*c) for c in cells]), data)).reshape(19, 19)
        print(f"  grid of centres at radius {truth[2]}: {int((grid < 1e-9).sum())} of {grid.size} cells at 0, "
              f"lowest {grid.min():.4f}, median {np.median(grid):.4f}")  # fmt: skip
        for row in grid[::-1][::2]:
            print("   " + " ".join(f"{v:5.2f}" for v in row[::2]))


if __name__ == "__main__":
    main()
