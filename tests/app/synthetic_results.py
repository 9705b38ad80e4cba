"""Synthetic TEST DATA for the dashboard: a complete, contract-conforming results directory (see app/data.py).

Nothing here is a result. The numbers are made up (seeded) so that every page has something to draw: several
seeds per configuration, train, validation (optional: `with_val=False` writes results as they were before
validation existed) and test dynamics, gridworld paths found by breadth-first search around walls,
point-mass paths that curve around their obstacle, training curves that improve with noise, reward maps that
peak near the goals with an arbitrary scale and offset.
"""

from __future__ import annotations

import json
from collections import deque
from pathlib import Path

import numpy as np

from evil.contract import ONLINE_ENVS

SEEDS = (0, 1, 2)
ENVS = ("gridworld", "reacher", "pointmass", "cartpole")
GRID = 5
GRID_EPISODES, GRID_STEPS = 6, 16
POINT_EPISODES, POINT_STEPS = 8, 60
ONLINE_METHODS = ("evil", "bc", "airl")
REWARD_METHODS = ("evil", "airl")
GRID_GOALS = ((0, 4), (4, 0))
REACHER_RESOLUTION, REACHER_GOAL = 41, (1.0, 1.0)
# (steps, env steps per step or None, cross-entropy at the end relative to random) per method
TRAINING = {"evil": (40, 9216, 0.25), "bc": (50, None, 0.35), "airl": (30, 16384, 0.55)}

CLAIMS = [
    {
        "id": "C1",
        "text": "EvIL matches the expert on train dynamics.",
        "verdict": "holds",
        "evidence": "0.97",
    },
    {
        "id": "C2",
        "text": "EvIL transfers to test dynamics.",
        "verdict": "holds",
        "evidence": "0.91 vs BC 0.42",
    },
    {
        "id": "C3",
        "text": "AIRL beats BC on transfer.",
        "verdict": "does not hold",
        "evidence": "0.40 vs 0.42",
    },
    {"id": "C4", "text": "Shaping speeds up training.", "verdict": "not run", "evidence": ""},
]

# (stage, env, method, variant, mean normalized return on train, on test); on validation: their mean
CONFIGS = [
    ("experts", "gridworld", "expert", "", 1.0, 1.0),
    ("experts", "gridworld", "random", "", 0.0, 0.0),
    ("experts", "reacher", "expert", "", 1.0, 1.0),
    ("experts", "reacher", "random", "", 0.0, 0.0),
    ("online", "gridworld", "evil", "", 0.95, 0.90),
    ("online", "gridworld", "bc", "", 0.80, 0.35),
    ("online", "gridworld", "airl", "", 0.85, 0.55),
    ("online", "reacher", "evil", "", 0.92, 0.85),
    ("online", "reacher", "bc", "", 0.90, 0.40),
    ("online", "reacher", "airl", "", 0.80, 0.60),
    ("transfer", "gridworld", "evil", "", 0.93, 0.88),
    ("transfer", "gridworld", "bc", "", 0.80, 0.33),
    ("transfer", "gridworld", "airl", "", 0.84, 0.52),
    ("transfer", "reacher", "evil", "", 0.90, 0.82),
    ("transfer", "reacher", "bc", "", 0.88, 0.30),
    ("transfer", "reacher", "airl", "", 0.78, 0.58),
    ("transfer", "pointmass", "evil", "", 0.93, 0.88),
    ("underspecified", "pointmass", "evil", "", 0.86, 0.80),
    ("gravity", "cartpole", "evil", "", 0.97, 0.91),
    ("offline", "cartpole", "evil", "2a", 0.90, 0.70),
    ("offline", "cartpole", "evil", "2c", 0.94, 0.85),
    ("ablate", "gridworld", "evil", "no-l1", 0.93, 0.61),
]


# Stages whose rows have no validation dynamics (the online stage trains and reports on the train dynamics).
NO_VAL_STAGES = ("online",)


def _summary_rows(rng: np.random.Generator, with_val: bool) -> list[dict]:
    rows = []
    for stage, env, method, variant, train_mean, test_mean in CONFIGS:
        means = {"train": train_mean, "test": test_mean}
        if with_val and stage not in NO_VAL_STAGES:
            means = {"train": train_mean, "val": (train_mean + test_mean) / 2, "test": test_mean}
        for seed in SEEDS:
            for dynamics, mean in means.items():
                normalized = float(mean + rng.normal(0.0, 0.03))
                rows.append(
                    {
                        "stage": stage,
                        "env": env,
                        "method": method,
                        "variant": variant,
                        "seed": seed,
                        "dynamics": dynamics,
                        "normalized_return": normalized,
                        "return": float(-20.0 + 30.0 * normalized),
                        # The random policy has no demonstrations to score, so its cross-entropy is null.
                        "cross_entropy": None if method == "random" else float(0.3 + rng.uniform(0, 0.2)),
                        "env_steps": 1_966_080,
                        "wall_s": float(rng.uniform(60, 600)),
                    }
                )
    return rows


def _recovery_rows() -> list[dict]:
    rows = []
    for seed in SEEDS:
        for param, truth, estimate in (("gravity", 9.8, 9.6 + 0.1 * seed), ("pole_length", 0.5, 0.55)):
            abs_error = abs(estimate - truth)
            rows.append(
                {
                    "stage": "gravity",
                    "experiment": "cartpole-gravity",
                    "seed": seed,
                    "param": param,
                    "truth": truth,
                    "estimate": estimate,
                    "abs_error": abs_error,
                    "rel_error": abs_error / truth,
                }
            )
    return rows


def _grid_path(walls: np.ndarray, start: tuple, goal: tuple) -> list[tuple]:
    previous = {start: None}
    queue = deque([start])
    while queue:
        cell = queue.popleft()
        if cell == goal:
            break
        r, c = cell
        for nxt in ((r + 1, c), (r - 1, c), (r, c + 1), (r, c - 1)):
            if 0 <= nxt[0] < GRID and 0 <= nxt[1] < GRID and not walls[nxt] and nxt not in previous:
                previous[nxt] = cell
                queue.append(nxt)
    path, cell = [], goal
    while cell is not None:
        path.append(cell)
        cell = previous[cell]
    return path[::-1]


def _gridworld(rng: np.random.Generator, walls: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    free = [tuple(cell) for cell in np.argwhere(~walls)]
    agent = np.full((GRID_EPISODES, GRID_STEPS, 2), -1, dtype=np.int32)
    goals = np.zeros((GRID_EPISODES, 2, 2), dtype=np.int32)
    for n in range(GRID_EPISODES):
        start, goal, other = (free[i] for i in rng.choice(len(free), size=3, replace=False))
        path = _grid_path(walls, start, goal)[:GRID_STEPS]
        agent[n, : len(path)] = path
        goals[n] = [goal, other]
    return agent, goals


def _pointmass(rng: np.random.Generator, obstacle: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    xy = np.full((POINT_EPISODES, POINT_STEPS, 2), np.nan, dtype=np.float32)
    goal = rng.uniform(-1.0, 1.0, size=(POINT_EPISODES, 2)).astype(np.float32)
    cx, cy, radius = obstacle
    for n in range(POINT_EPISODES):
        steps = int(rng.integers(POINT_STEPS // 2, POINT_STEPS + 1))
        start = rng.uniform(-1.0, 1.0, size=2)
        t = np.linspace(0.0, 1.0, steps)[:, None]
        line = (1 - t) * start + t * goal[n]
        # Push points that would cross the obstacle out to just beyond its rim.
        offset = line - [cx, cy]
        distance = np.linalg.norm(offset, axis=1, keepdims=True)
        inside = distance < radius * 1.15
        line = np.where(inside, [cx, cy] + offset / np.maximum(distance, 1e-6) * radius * 1.15, line)
        xy[n, :steps] = line + rng.normal(0.0, 0.01, size=line.shape)
    return xy, goal


def _curve(rng: np.random.Generator, expert: float, random: float) -> str:
    lines = ["update,env_steps,true_return"]
    for update in range(1, 41):
        progress = 1.0 / (1.0 + np.exp(-(update - 15) / 4.0))
        value = random + (expert - random) * progress + rng.normal(0.0, 0.02 * abs(expert - random))
        lines.append(f"{update},{update * 2048 * 8},{value:.4f}")
    return "\n".join(lines) + "\n"


def _cell(value: float) -> str:
    return "" if np.isnan(value) else f"{value:.6g}"


def _training_curves(rng: np.random.Generator, env: str, method: str, expert: float, random: float) -> str:
    """curves.csv of one method: cross-entropy falls from the uniform policy's, the true return rises."""
    steps, steps_per, final = TRAINING[method]
    start_ce, end_ce = (np.log(4.0), final) if env == "gridworld" else (1.5, -0.8 + final)
    columns = ["seed", "step", "env_steps", "cross_entropy", "true_return"]
    if method == "evil":
        columns += ["true_fitness", "null_fitness", "true_reward_return", "k", "fitness_min", "fitness_max", "l1_after"]
    lines = [",".join(columns)]
    for seed in SEEDS:
        rate = rng.uniform(0.08, 0.14) * 40 / steps
        for step in range(1, steps + 1):
            progress = 1.0 - np.exp(-rate * step)
            ce = start_ce + (end_ce - start_ce) * progress + rng.normal(0.0, 0.02)
            # BC never interacts with the environment while it trains: no env steps, no return.
            env_steps = np.nan if steps_per is None else float(step * steps_per)
            ret = (
                np.nan if method == "bc" else random + (expert - random) * progress + rng.normal(0, 0.03 * abs(expert))
            )
            row = [float(seed), float(step), env_steps, ce, ret]
            if method == "evil":
                k = float(2 ** min(step // 10, 3))
                bound = ce - 0.1 - 0.05 * np.log2(k) + rng.normal(0.0, 0.01)
                spread = abs(rng.normal(0.05, 0.01))
                null = start_ce + 0.05 * np.log2(k)  # R = 0: PPO drifts away from the untrained policy
                row += [bound, null, expert + rng.normal(0.0, 0.02 * abs(expert)), k, ce - spread, ce + spread]
                row += [500.0 * np.exp(-0.15 * step) + 5.0]
            lines.append(",".join(_cell(v) for v in row))
    return "\n".join(lines) + "\n"


def _grid_reward(rng: np.random.Generator, walls: np.ndarray, peak: tuple, noise: float) -> np.ndarray:
    rows, cols = np.indices(walls.shape)
    distance = np.abs(rows - peak[0]) + np.abs(cols - peak[1])
    # An arbitrary scale and offset, like a recovered reward.
    reward = -1.4 + 0.3 * np.exp(-distance / 1.5) + rng.normal(0.0, noise, walls.shape)
    return np.where(walls, np.nan, reward).astype(np.float32)


def _save_trajectories(path: Path, rng, simulate, layout_name: str, names: tuple[str, str], layouts: dict) -> None:
    """An env's trajectories.npz: per dynamics its layout and what `simulate(rng, layout)` returns, as
    `<dynamics>_<name>` arrays (the layout of experts' trajectories.npz)."""
    arrays = {}
    for dynamics, layout in layouts.items():
        arrays[f"{dynamics}_{layout_name}"] = layout
        arrays.update({f"{dynamics}_{n}": a for n, a in zip(names, simulate(rng, layout), strict=True)})
    np.savez_compressed(path, **arrays)


def _gridworld_reward_maps(rng: np.random.Generator, method: str, walls: dict) -> dict[str, np.ndarray]:
    noise = 0.01 if method == "evil" else 0.04
    maps = {"goals": np.asarray(GRID_GOALS, dtype=np.int32)}
    for dynamics, layout in walls.items():
        maps[f"{dynamics}_walls"] = layout
        for stage, peak in enumerate(GRID_GOALS):
            maps[f"{dynamics}_stage{stage}"] = _grid_reward(rng, layout, peak, noise)
    for stage, peak in enumerate(GRID_GOALS):
        true = np.zeros((GRID, GRID))
        true[peak] = 1.0
        maps[f"true_stage{stage}"] = true
    return maps


def _demo_rewards(seed: int) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(100 + seed)  # 40 made-up demo states; own generator: the other arrays unchanged
    true = (rng.uniform(size=40) < 0.2).astype(np.float32)
    return {"demo_true": true, "demo_learned": (3.0 * true - 1.0 + rng.normal(0.0, 0.3, 40)).astype(np.float32)}


def _reacher_reward_maps(rng: np.random.Generator, method: str) -> dict[str, np.ndarray]:
    xs = np.linspace(-2.0, 2.0, REACHER_RESOLUTION, dtype=np.float32)
    gx, gy = np.meshgrid(xs, xs)
    reach = np.hypot(gx, gy) <= 2.0
    distance2 = (gx - REACHER_GOAL[0]) ** 2 + (gy - REACHER_GOAL[1]) ** 2
    width = 0.8 if method == "evil" else 1.6
    learned = 3.0 + 2.0 * np.exp(-distance2 / width) + rng.normal(0.0, 0.05, gx.shape)
    return {
        "x": xs,
        "y": xs,
        "goal": np.asarray(REACHER_GOAL, dtype=np.float32),
        "learned": np.where(reach, learned, np.nan).astype(np.float32),
        "true": np.where(reach, np.exp(-distance2), np.nan),
    }


def write_synthetic_results(root: Path, seed: int = 0, with_val: bool = True) -> Path:
    """Write summary.json, claims.json, experts/<env>/{metrics.json,curve_*.csv,trajectories.npz} and
    online/<env>-<method>/{curves.csv,reward_maps_seed<s>.npz}.

    with_val: also the validation dynamics (a "val" metrics block, curve_val.csv, val_* arrays, summary rows with
    dynamics "val"), as the pipeline writes now; False: results as written before validation existed."""
    rng = np.random.default_rng(seed)
    root.mkdir(parents=True, exist_ok=True)
    summary = {"schema": 1, "rows": _summary_rows(rng, with_val), "recovery": _recovery_rows()}
    (root / "summary.json").write_text(json.dumps(summary, indent=1))
    (root / "claims.json").write_text(json.dumps({"schema": 1, "claims": CLAIMS}, indent=1))

    returns = {
        "gridworld": (1.0, 0.1),
        "reacher": (-4.0, -40.0),
        "pointmass": (8.0, -12.0),
        "cartpole": (500.0, 22.0),
    }
    for env in ENVS:
        folder = root / "experts" / env
        folder.mkdir(parents=True, exist_ok=True)
        expert, random = returns[env]
        metrics = {
            "env": env,
            "train": {"expert_return": expert, "random_return": random, "episodes": 64, "note": "synthetic"},
            "test": {"expert_return": 0.9 * expert, "random_return": random, "oracle_return": expert},
        }
        if with_val:
            metrics["val"] = {"expert_return": 0.95 * expert, "random_return": random, "episodes": 64}
        (folder / "metrics.json").write_text(json.dumps(metrics, indent=1))
        (folder / "curve_train.csv").write_text(_curve(rng, expert, random))
        (folder / "curve_test.csv").write_text(_curve(rng, 0.9 * expert, random))
        if with_val:
            (folder / "curve_val.csv").write_text(_curve(rng, 0.95 * expert, random))

    train_walls = np.zeros((GRID, GRID), dtype=bool)
    train_walls[1:4, 2] = True
    test_walls = np.zeros((GRID, GRID), dtype=bool)
    test_walls[2, 0:3] = True
    test_walls[3, 4] = True
    walls = {"train": train_walls, "test": test_walls}
    if with_val:
        val_walls = np.zeros((GRID, GRID), dtype=bool)
        val_walls[0:3, 1] = True
        val_walls[3, 3] = True
        walls = {"train": train_walls, "val": val_walls, "test": test_walls}
    experts = root / "experts"
    _save_trajectories(experts / "gridworld" / "trajectories.npz", rng, _gridworld, "walls", ("agent", "goals"), walls)
    obstacles = {
        "train": np.array([0.0, 0.0, 0.35], dtype=np.float32),
        "test": np.array([0.25, -0.2, 0.5], dtype=np.float32),
    }
    if with_val:  # the test obstacle mirrored
        obstacles["val"] = np.array([-0.25, 0.2, 0.5], dtype=np.float32)
    _save_trajectories(
        experts / "pointmass" / "trajectories.npz", rng, _pointmass, "obstacle", ("xy", "goal"), obstacles
    )

    for env in ONLINE_ENVS:
        for method in ONLINE_METHODS:
            folder = root / "online" / f"{env}-{method}"
            folder.mkdir(parents=True, exist_ok=True)
            (folder / "curves.csv").write_text(_training_curves(rng, env, method, *returns[env]))
            if method not in REWARD_METHODS:
                continue
            for map_seed in SEEDS:
                if env == "gridworld":
                    maps = {**_gridworld_reward_maps(rng, method, walls), **_demo_rewards(map_seed)}
                else:
                    maps = _reacher_reward_maps(rng, method)
                np.savez_compressed(folder / f"reward_maps_seed{map_seed}.npz", **maps)
    return root
