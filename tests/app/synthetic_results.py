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
        columns += ["heldout_cross_entropy", "true_heldout_ce", "null_heldout_ce"]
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
                # Off the fit: the held-out cross-entropy of the same three agents sits above the training one.
                row += [ce + 0.2 + rng.normal(0.0, 0.02), bound + 0.1, null + 0.05]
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


# Environment recovery (issue 14; the format of /work/scratch/RECOVERY_FORMAT.md, read by app/recovery_files.py).
RECOVERY_GENERATIONS = {"obstacle": 12, "no-obstacle": 10, "cartpole": 15}
POINTMASS_PARAMS = ("goal_x", "goal_y", "obstacle_r", "obstacle_theta", "obstacle_radius")
POINTMASS_RANGES = ((-1.0, 1.0), (-1.0, 1.0), (0.0, 1.0), (-np.pi, np.pi), (0.05, 0.5))
POINTMASS_INITS = (0.0, 0.0, 0.3, 0.0, 0.2)
# (goal x, goal y), (r, theta, radius) of the obstacle, or None: no obstacle in the demos
RECOVERY_TRUTH = {"obstacle": ((0.6, -0.4), (0.45, 2.2, 0.3)), "no-obstacle": ((0.6, -0.4), None)}
GRAVITY_TRUTH, GRAVITY_INIT, GRAVITY_RANGE = 12.5, 9.8, (4.0, 20.0)
ARENA_RESOLUTION = 21
RECOVERY_DEMOS, RECOVERY_STEPS = 6, 40


def _recovered_doc(stage: str, experiment: str, names, truths, inits, ranges, estimates: np.ndarray) -> dict:
    """recovered.json: per seed and parameter truth / estimate / init / errors / range; the mean ± se."""
    seeds = []
    for seed, row in zip(SEEDS, estimates, strict=True):
        params = {}
        for name, truth, init, (low, high), estimate in zip(names, truths, inits, ranges, row, strict=True):
            error = None if truth is None else abs(float(estimate) - truth)
            relative = None if truth is None or truth == 0 else error / abs(truth)
            params[name] = {"truth": truth, "estimate": float(estimate), "init": init, "abs_error": error,
                            "rel_error": relative, "low": low, "high": high}  # fmt: skip
        seeds.append({"seed": seed, "params": params})
    mean = {}
    for j, (name, truth) in enumerate(zip(names, truths, strict=True)):
        m = float(estimates[:, j].mean())
        se = float(estimates[:, j].std(ddof=1) / np.sqrt(len(SEEDS)))
        mean[name] = {"estimate": m, "se": se, "truth": truth, "abs_error": None if truth is None else abs(m - truth)}
    return {"stage": stage, "experiment": experiment, "params": list(names), "seeds": seeds, "mean": mean,
            "note": "synthetic"}  # fmt: skip


def _history(rng: np.random.Generator, inits, estimates: np.ndarray, generations: int) -> np.ndarray:
    """float[S, G, P]: the ES mean moving from the initial value to each seed's estimate, with noise."""
    progress = 1.0 - np.exp(-np.arange(1, generations + 1) / (generations / 4))
    progress = progress / progress[-1]
    path = np.asarray(inits)[None, None] + progress[None, :, None] * (
        estimates[:, None] - np.asarray(inits)[None, None]
    )
    path[:, :-1] += rng.normal(0.0, 0.01, path[:, :-1].shape)
    return path


def _trajectory_csv(names, history: np.ndarray) -> str:
    lines = [",".join(["seed", "generation", *names, "mean_fitness"])]
    for seed, rows in zip(SEEDS, history, strict=True):
        for generation, values in enumerate(rows, start=1):
            fitness = 1.5 * np.exp(-generation / 5) + 0.2
            lines.append(",".join([str(seed), str(generation), *(f"{v:.6g}" for v in values), f"{fitness:.6g}"]))
    return "\n".join(lines) + "\n"


def _recovery_demos(rng: np.random.Generator, goal, obstacle) -> np.ndarray:
    """Paths from random starts to the goal, bent around the obstacle (if any); NaN after each ends."""
    xy = np.full((RECOVERY_DEMOS, RECOVERY_STEPS, 2), np.nan)
    centre = np.zeros(2) if obstacle is None else obstacle[0] * np.array([np.cos(obstacle[1]), np.sin(obstacle[1])])
    radius = 0.0 if obstacle is None else obstacle[2]
    for n in range(RECOVERY_DEMOS):
        steps = int(rng.integers(RECOVERY_STEPS // 2, RECOVERY_STEPS + 1))
        start = rng.uniform(-0.2, 1.0, size=2) * [1.0, -1.0]  # the lower right of the arena: an unvisited rest
        t = np.linspace(0.0, 1.0, steps)[:, None]
        line = (1 - t) * start + t * np.asarray(goal)
        offset = line - centre
        distance = np.linalg.norm(offset, axis=1, keepdims=True)
        line = np.where(distance < radius * 1.1, centre + offset / np.maximum(distance, 1e-6) * radius * 1.1, line)
        xy[n, :steps] = line + rng.normal(0.0, 0.01, line.shape)
    return xy


def _goal_field(grid: np.ndarray, goal) -> np.ndarray:
    gx, gy = np.meshgrid(grid, grid)
    return -np.hypot(gx - goal[0], gy - goal[1])


def _write_pointmass_recovery(folder: Path, rng: np.random.Generator, experiment: str) -> None:
    goal, obstacle = RECOVERY_TRUTH[experiment]
    truths = [*goal, *(obstacle if obstacle is not None else (None, None, 0.0))]
    # A truth-free estimate of the no-obstacle run: a small obstacle where the expert never goes (upper left).
    centre = [*(obstacle if obstacle is not None else (0.8, 2.4, 0.15))]
    target = np.array([*goal, *centre])
    estimates = target + rng.normal(0.0, [0.03, 0.03, 0.04, 0.08, 0.02], size=(len(SEEDS), 5))
    history = _history(rng, POINTMASS_INITS, estimates, RECOVERY_GENERATIONS[experiment])
    doc = _recovered_doc("underspecified", experiment, POINTMASS_PARAMS, truths, POINTMASS_INITS, POINTMASS_RANGES,
                         estimates)  # fmt: skip
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "recovered.json").write_text(json.dumps(doc, indent=1))
    (folder / "trajectory.csv").write_text(_trajectory_csv(POINTMASS_PARAMS, history))
    grid = np.linspace(-1.0, 1.0, ARENA_RESOLUTION)
    learned = np.stack([_goal_field(grid, e[:2]) * 1.1 + 0.05 for e in estimates])
    np.savez_compressed(
        folder / "arena.npz",
        grid_x=grid, grid_y=grid, reward_true=_goal_field(grid, goal), reward_learned=learned,
        seeds=np.asarray(SEEDS, dtype=np.int64), demo_xy=_recovery_demos(rng, goal, obstacle),
        goal_true=np.asarray(goal, dtype=float),
        obstacle_true=np.asarray(obstacle if obstacle is not None else (0.0, 0.0, 0.0), dtype=float),
        estimates=estimates, inits=np.asarray(POINTMASS_INITS, dtype=float), history=history,
    )  # fmt: skip


def _write_gravity_recovery(folder: Path, rng: np.random.Generator) -> None:
    estimates = GRAVITY_TRUTH + rng.normal(-0.2, 0.25, size=(len(SEEDS), 1))
    history = _history(rng, [GRAVITY_INIT], estimates, RECOVERY_GENERATIONS["cartpole"])
    doc = _recovered_doc(
        "gravity", "cartpole", ["gravity"], [GRAVITY_TRUTH], [GRAVITY_INIT], [GRAVITY_RANGE], estimates
    )
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "recovered.json").write_text(json.dumps(doc, indent=1))
    (folder / "trajectory.csv").write_text(_trajectory_csv(["gravity"], history))


def write_recovery_results(root: Path, seed: int = 0) -> Path:
    """underspecified/{obstacle,no-obstacle}/{recovered.json,trajectory.csv,arena.npz} and
    gravity/cartpole/{recovered.json,trajectory.csv}."""
    rng = np.random.default_rng(1000 + seed)  # its own generator: the other synthetic arrays stay as they were
    for experiment in ("obstacle", "no-obstacle"):
        _write_pointmass_recovery(root / "underspecified" / experiment, rng, experiment)
    _write_gravity_recovery(root / "gravity" / "cartpole", rng)
    return root


PROVENANCE = {
    "commit": "0123456789abcdef0123456789abcdef01234567",
    "dirty": False,
    "params_digest": "ab" * 32,
    "dvc_lock_digest": "cd" * 32,
    "date": "2026-01-02T03:04:05+00:00",
    "host": {
        "machine": "x86_64",
        "cpu": "Example CPU 9000",
        "isa": "AVX2",
        "jax": "0.10.2",
        "jaxlib": "0.10.2",
        "xla_flags": None,
    },
}


def write_synthetic_results(root: Path, seed: int = 0, with_val: bool = True, with_recovery: bool = True) -> Path:
    """Write summary.json, claims.json, provenance.json, experts/<env>/{metrics.json,curve_*.csv,trajectories.npz},
    online/<env>-<method>/{curves.csv,reward_maps_seed<s>.npz} and (with_recovery) the environment-recovery
    folders (``write_recovery_results``).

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
    if with_recovery:
        write_recovery_results(root, seed)
    (root / "provenance.json").write_text(json.dumps(PROVENANCE, indent=1))
    # The dynamics families too (every page, the families one included, renders from one complete results folder);
    # without their claims, so the Overview's verdict counts stay those of the claims above.
    from synthetic_family import write_family_results  # it imports this module: imported here

    write_family_results(root, seed, with_claims=False)
    from synthetic_offline import write_offline_results

    write_offline_results(root, seed)
    from synthetic_ablate import write_ablate_results

    write_ablate_results(root, seed, with_val)
    return root
