"""The environment-recovery stages' files (issue 14), read and checked as ``app.data`` reads the others.

Folders: ``underspecified/obstacle`` (``dvc repro underspecified@obstacle``), ``underspecified/no-obstacle``
(``dvc repro underspecified@no-obstacle``), ``gravity/cartpole`` (``dvc repro gravity@cartpole``). Each holds:

``recovered.json``
    ``{"stage", "experiment", "params": [names], "seeds": [{"seed", "params": {name: {"truth" (number|null),
    "estimate", "init", "abs_error" (number|null), "rel_error" (number|null), "low", "high"}}}],
    "mean": {name: {"estimate", "se", "truth" (number|null), "abs_error" (number|null)}}}``; extra keys allowed.
``trajectory.csv``
    header ``seed, generation, <every param name>, mean_fitness``: one row per seed and generation, the ES mean's
    value of each parameter after that generation (env units).
``arena.npz`` (Point mass only)
    ``grid_x`` float[W], ``grid_y`` float[H], ``reward_true`` float[H, W], ``reward_learned`` float[S, H, W],
    ``seeds`` int[S], ``demo_xy`` float[N, T, 2] (NaN after an episode ends), ``goal_true`` float[2],
    ``obstacle_true`` float[3] (r, theta, radius; all 0: the demos had no obstacle), ``estimates`` float[S, 5],
    ``inits`` float[5], ``history`` float[S, G, 5] (the five in ``POINTMASS_PARAMS`` order).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from app.array_files import _array, _npz
from app.curve_files import _numeric, _read_csv
from app.data import MalformedResult, _parser, _read, _read_json, results_dir

# experiment -> (folder under results/, stage target, title)
EXPERIMENTS = {
    "obstacle": ("underspecified/obstacle", "underspecified@obstacle", "Point mass: obstacle"),
    "no-obstacle": ("underspecified/no-obstacle", "underspecified@no-obstacle", "Point mass: no obstacle"),
    "cartpole": ("gravity/cartpole", "gravity@cartpole", "CartPole: gravity"),
}
POINTMASS_PARAMS = ("goal_x", "goal_y", "obstacle_r", "obstacle_theta", "obstacle_radius")
SEED_KEYS = ("truth", "estimate", "init", "abs_error", "rel_error", "low", "high")
NULLABLE = ("truth", "abs_error", "rel_error")
MEAN_KEYS = ("estimate", "se", "truth", "abs_error")


def folder(experiment: str, root: Path | None = None) -> Path:
    return (root or results_dir()) / EXPERIMENTS[experiment][0]


def command(experiment: str) -> str:
    return f"dvc repro {EXPERIMENTS[experiment][1]}"


def repro_all() -> str:
    return "dvc repro " + " ".join(target for _, target, _ in EXPERIMENTS.values())


def any_run(root: Path | None = None) -> bool:
    """Whether any recovery folder exists (none: the stages were not run on these results)."""
    return any(folder(e, root).is_dir() for e in EXPERIMENTS)


def _number(file: Path, where: str, value, nullable: bool) -> float | None:
    if value is None and nullable:
        return None
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        wanted = "a finite number or null" if nullable else "a finite number"
        raise MalformedResult(file, f"{where} is {value!r}, expected {wanted}")
    return float(value)


def _object(file: Path, where: str, value) -> dict:
    if not isinstance(value, dict):
        raise MalformedResult(file, f"{where} should be an object, found {type(value).__name__}")
    return value


@_parser
def _parse_recovered(file: Path) -> dict:
    doc = _object(file, "the file", _read_json(file))
    params = doc.get("params")
    if not isinstance(params, list) or not params or not all(isinstance(p, str) for p in params):
        raise MalformedResult(file, '"params" should be a non-empty list of parameter names')
    seeds = doc.get("seeds")
    if not isinstance(seeds, list) or not seeds:
        raise MalformedResult(file, '"seeds" should be a non-empty list')
    rows = []
    for i, entry in enumerate(seeds):
        entry = _object(file, f"seeds[{i}]", entry)
        seed = entry.get("seed")
        if isinstance(seed, bool) or not isinstance(seed, int):
            raise MalformedResult(file, f"seeds[{i}].seed is {seed!r}, expected an integer")
        values = _object(file, f"seeds[{i}].params", entry.get("params"))
        for name in params:
            block = _object(file, f"seeds[{i}].params.{name}", values.get(name))
            row = {"seed": seed, "param": name}
            for key in SEED_KEYS:
                row[key] = _number(file, f"seeds[{i}].params.{name}.{key}", block.get(key), key in NULLABLE)
            rows.append(row)
    mean = _object(file, '"mean"', doc.get("mean"))
    means = []
    for name in params:
        block = _object(file, f"mean.{name}", mean.get(name))
        means.append(
            {"param": name}
            | {k: _number(file, f"mean.{name}.{k}", block.get(k), k in ("truth", "abs_error", "se")) for k in MEAN_KEYS}
        )
    return {
        "stage": doc.get("stage"),
        "experiment": doc.get("experiment"),
        "params": list(params),
        "seeds": pd.DataFrame.from_records(rows),
        "mean": pd.DataFrame.from_records(means),
    }


def load_recovered(experiment: str, root: Path | None = None) -> dict:
    """``recovered.json``: {"params": [...], "seeds": DataFrame (seed, param, truth, estimate, init, abs_error,
    rel_error, low, high), "mean": DataFrame (param, estimate, se, truth, abs_error)}."""
    return _read(_parse_recovered, folder(experiment, root) / "recovered.json", command(experiment))


@_parser
def _parse_trajectory(file: Path) -> pd.DataFrame:
    frame = _read_csv(file, ("seed", "generation"))
    params = [c for c in frame.columns if c not in ("seed", "generation", "mean_fitness")]
    if not params:
        raise MalformedResult(file, "header names no parameter column besides seed, generation, mean_fitness")
    for column in ("seed", "generation"):
        values = _numeric(file, frame, column, allow_nan=False)
        if (values != values.round()).any():
            raise MalformedResult(file, f"column {column} should hold integers")
        frame[column] = values.astype(np.int64)
    for column in params:
        frame[column] = _numeric(file, frame, column, allow_nan=False)
    if "mean_fitness" in frame.columns:
        frame["mean_fitness"] = _numeric(file, frame, "mean_fitness", allow_nan=True)
    repeated = frame.duplicated(["seed", "generation"])
    if repeated.any():
        seed, generation = frame.loc[repeated, ["seed", "generation"]].iloc[0]
        raise MalformedResult(file, f"holds seed {seed}, generation {generation} more than once")
    return frame.sort_values(["seed", "generation"], ignore_index=True)


def load_trajectory(experiment: str, root: Path | None = None) -> pd.DataFrame:
    """``trajectory.csv``: one row per (seed, generation), sorted; a column per parameter."""
    return _read(_parse_trajectory, folder(experiment, root) / "trajectory.csv", command(experiment))


@_parser
def _parse_arena(file: Path) -> dict[str, np.ndarray]:
    arrays = _npz(file)
    out = {key: _array(file, arrays, key, "f", 1).astype(np.float64) for key in ("grid_x", "grid_y")}
    shape = (len(out["grid_y"]), len(out["grid_x"]))
    out["seeds"] = _array(file, arrays, "seeds", "i", 1).astype(np.int64)
    n = len(out["seeds"])
    expected = {
        "reward_true": shape,
        "reward_learned": (n, *shape),
        "goal_true": (2,),
        "obstacle_true": (3,),
        "estimates": (n, len(POINTMASS_PARAMS)),
        "inits": (len(POINTMASS_PARAMS),),
    }
    for key, want in expected.items():
        out[key] = _array(file, arrays, key, "f", len(want)).astype(np.float64)
        if out[key].shape != want:
            raise MalformedResult(file, f"{key} has shape {out[key].shape}, expected {want}")
    out["history"] = _array(file, arrays, "history", "f", 3, len(POINTMASS_PARAMS)).astype(np.float64)
    if out["history"].shape[0] != n or out["history"].shape[1] == 0:
        raise MalformedResult(file, f"history has shape {out['history'].shape}, expected ({n}, generations, 5)")
    out["demo_xy"] = _array(file, arrays, "demo_xy", "f", 3, 2).astype(np.float64)
    if n == 0 or len(out["demo_xy"]) == 0:
        raise MalformedResult(file, "holds no seeds or no demonstrations")
    for key, value in out.items():
        if key == "demo_xy":
            if np.isinf(value).any() or not np.isfinite(value[:, :1]).all():
                raise MalformedResult(file, "demo_xy must be finite (NaN only after an episode ends)")
        elif not np.isfinite(value).all():
            raise MalformedResult(file, f"{key} holds values that are not finite numbers")
    return out


def load_arena(experiment: str, root: Path | None = None) -> dict[str, np.ndarray]:
    """``arena.npz`` of a Point-mass experiment: the arrays of the module docstring."""
    return _read(_parse_arena, folder(experiment, root) / "arena.npz", command(experiment))


def obstacle_centre(r: float, theta: float) -> tuple[float, float]:
    """The obstacle centre from its polar (r, theta) about the arena's centre (evil/envs/pointmass.py)."""
    return r * math.cos(theta), r * math.sin(theta)


def fraction_inside(xy: np.ndarray, r: float, theta: float, radius: float) -> float:
    """The share of the demonstrations' recorded positions that lie inside an obstacle (NaN steps left out)."""
    points = xy.reshape(-1, 2)
    points = points[np.isfinite(points).all(axis=1)]
    cx, cy = obstacle_centre(r, theta)
    if radius <= 0 or len(points) == 0:
        return 0.0
    return float((np.hypot(points[:, 0] - cx, points[:, 1] - cy) < radius).mean())
