"""The ``.npz`` archives of ``results/`` (demonstrations, reward maps), read and checked as ``app.data``
describes (loaded with ``allow_pickle=False``)."""

from __future__ import annotations

import zipfile
from collections.abc import Callable
from pathlib import Path

import numpy as np

from app.data import (
    DYNAMICS,
    REPRO_EXPERTS,
    MalformedResult,
    MissingResult,
    _parser,
    _present_dynamics,
    _read,
    experts_dir,
    online_dir,
    repro_online,
)


def _npz_has(arrays: dict) -> Callable[[str], bool]:
    """Whether an archive has any ``<dynamics>_*`` array."""
    return lambda dynamics: any(key.startswith(f"{dynamics}_") for key in arrays)


def _npz(file: Path) -> dict[str, np.ndarray]:
    try:
        with np.load(file, allow_pickle=False) as archive:
            return {key: archive[key] for key in archive.files}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        raise MalformedResult(file, f"not a readable .npz archive ({exc})") from None


def _array(file: Path, arrays: dict, key: str, kind: str, ndim: int, last: int | None = None) -> np.ndarray:
    """Fetch ``key`` and check its dtype kind ('b' bool, 'i' integer, 'f' float), rank and last axis."""
    if key not in arrays:
        raise MalformedResult(file, f"lacks array {key!r} (has: {', '.join(sorted(arrays)) or 'nothing'})")
    array = arrays[key]
    kinds = {"b": "bool", "i": "integer", "f": "float"}
    dtype_ok = array.dtype.kind in ("i", "u") if kind == "i" else array.dtype.kind == kind
    if not dtype_ok:
        raise MalformedResult(file, f"{key} has dtype {array.dtype}, expected {kinds[kind]}")
    if array.ndim != ndim or (last is not None and array.shape[-1] != last):
        expected = f"{ndim} axes" + (f" with last axis {last}" if last is not None else "")
        raise MalformedResult(file, f"{key} has shape {array.shape}, expected {expected}")
    return array


@_parser
def _parse_gridworld_demos(file: Path) -> dict[str, dict[str, np.ndarray]]:
    arrays = _npz(file)
    demos = {}
    for dyn in _present_dynamics(_npz_has(arrays)):
        walls = _array(file, arrays, f"{dyn}_walls", "b", 2)
        agent = _array(file, arrays, f"{dyn}_agent", "i", 3, 2).astype(np.int64)
        goals = _array(file, arrays, f"{dyn}_goals", "i", 3, 2).astype(np.int64)
        if agent.shape[0] == 0 or agent.shape[0] != goals.shape[0]:
            raise MalformedResult(file, f"{dyn}_agent has {agent.shape[0]} episodes and {dyn}_goals {goals.shape[0]}")
        height, width = walls.shape
        for key, cells in ((f"{dyn}_agent", agent), (f"{dyn}_goals", goals)):
            on_grid = (cells[..., 0] < height) & (cells[..., 1] < width) & (cells >= 0).all(axis=-1)
            ended = (cells == -1).all(axis=-1)
            if not (on_grid | ended).all():
                raise MalformedResult(file, f"{key} holds cells outside the {height}x{width} grid")
        demos[dyn] = {"walls": walls, "agent": agent, "goals": goals}
    return demos


def load_gridworld_demos(root: Path | None = None) -> dict[str, dict[str, np.ndarray]]:
    """{"train"|"val"|"test": {"walls", "agent", "goals"}} from ``experts/gridworld/trajectories.npz`` (val only
    where the file has it), in contract order."""
    return _read(_parse_gridworld_demos, experts_dir(root) / "gridworld" / "trajectories.npz", REPRO_EXPERTS)


@_parser
def _parse_pointmass_demos(file: Path) -> dict[str, dict[str, np.ndarray]]:
    arrays = _npz(file)
    demos = {}
    for dyn in _present_dynamics(_npz_has(arrays)):
        xy = _array(file, arrays, f"{dyn}_xy", "f", 3, 2).astype(np.float64)
        goal = _array(file, arrays, f"{dyn}_goal", "f", 2, 2).astype(np.float64)
        obstacle = _array(file, arrays, f"{dyn}_obstacle", "f", 1, 3).astype(np.float64)
        if xy.shape[0] == 0 or xy.shape[0] != goal.shape[0]:
            raise MalformedResult(file, f"{dyn}_xy has {xy.shape[0]} episodes and {dyn}_goal {goal.shape[0]}")
        if np.isinf(xy).any() or not np.isfinite(xy[:, :1]).all():
            raise MalformedResult(file, f"{dyn}_xy must be finite (NaN only after an episode ends)")
        if not (np.isfinite(goal).all() and np.isfinite(obstacle).all()):
            raise MalformedResult(file, f"{dyn}_goal and {dyn}_obstacle must be finite")
        demos[dyn] = {"xy": xy, "goal": goal, "obstacle": obstacle}
    return demos


def load_pointmass_demos(root: Path | None = None) -> dict[str, dict[str, np.ndarray]]:
    """{"train"|"val"|"test": {"xy", "goal", "obstacle"}} from ``experts/pointmass/trajectories.npz`` (val only
    where the file has it), in contract order."""
    return _read(_parse_pointmass_demos, experts_dir(root) / "pointmass" / "trajectories.npz", REPRO_EXPERTS)


def reward_map_seeds(env: str, method: str, root: Path | None = None) -> list[int]:
    """The seeds that have an ``online/<env>-<method>/reward_maps_seed<s>.npz``, ascending."""
    folder = online_dir(root) / f"{env}-{method}"
    seeds = []
    for file in folder.glob("reward_maps_seed*.npz"):
        number = file.stem.removeprefix("reward_maps_seed")
        if number.isdigit():
            seeds.append(int(number))
    if not seeds:
        raise MissingResult(folder / "reward_maps_seed*.npz", repro_online(env, method))
    return sorted(seeds)


def _demo_rewards(file: Path, arrays: dict) -> dict[str, np.ndarray]:
    """The optional ``demo_learned``, ``demo_true`` float[M]: both rewards at the train demos' landing states."""
    if "demo_learned" not in arrays and "demo_true" not in arrays:
        return {}
    pair = {key: _array(file, arrays, key, "f", 1).astype(np.float64) for key in ("demo_learned", "demo_true")}
    if pair["demo_learned"].shape != pair["demo_true"].shape or not all(np.isfinite(a).all() for a in pair.values()):
        raise MalformedResult(file, "demo_learned and demo_true must be finite and of one length")
    return pair


def _float_map(file: Path, arrays: dict, key: str, shape: tuple[int, ...]) -> np.ndarray:
    array = _array(file, arrays, key, "f", len(shape)).astype(np.float64)
    if array.shape != shape:
        raise MalformedResult(file, f"{key} has shape {array.shape}, expected {shape}")
    if np.isinf(array).any() or not np.isfinite(array).any():
        raise MalformedResult(file, f"{key} must hold finite numbers (NaN only where undefined)")
    return array


@_parser
def _parse_gridworld_rewards(file: Path) -> dict[str, np.ndarray]:
    arrays = _npz(file)
    goals = _array(file, arrays, "goals", "i", 2, 2).astype(np.int64)
    present = _present_dynamics(_npz_has(arrays))
    walls = {dyn: _array(file, arrays, f"{dyn}_walls", "b", 2) for dyn in present}
    shape = walls["train"].shape
    for dyn in present:
        if walls[dyn].shape != shape:
            raise MalformedResult(file, f"train_walls has shape {shape} but {dyn}_walls {walls[dyn].shape}")
    if goals.shape[0] != 2 or not ((goals >= 0) & (goals < shape)).all():
        raise MalformedResult(file, f"goals should be two (row, col) cells on the {shape[0]}x{shape[1]} grid")
    maps = {"goals": goals, **{f"{dyn}_walls": walls[dyn] for dyn in present}}
    for prefix in (*present, "true"):
        for stage in (0, 1):
            key = f"{prefix}_stage{stage}"
            maps[key] = _float_map(file, arrays, key, shape)
    return {**maps, **_demo_rewards(file, arrays)}


def load_gridworld_rewards(method: str, seed: int, root: Path | None = None) -> dict[str, np.ndarray]:
    """``online/gridworld-<method>/reward_maps_seed<seed>.npz``: the arrays of the module docstring (the val ones
    only where the file has them; see :func:`reward_map_dynamics`)."""
    path = online_dir(root) / f"gridworld-{method}" / f"reward_maps_seed{seed}.npz"
    return _read(_parse_gridworld_rewards, path, repro_online("gridworld", method))


def reward_map_dynamics(maps: dict[str, np.ndarray]) -> tuple[str, ...]:
    """The dynamics a gridworld reward-map dict has maps for, in contract order."""
    return tuple(d for d in DYNAMICS if f"{d}_walls" in maps)


@_parser
def _parse_reacher_rewards(file: Path) -> dict[str, np.ndarray]:
    arrays = _npz(file)
    x = _array(file, arrays, "x", "f", 1).astype(np.float64)
    y = _array(file, arrays, "y", "f", 1).astype(np.float64)
    goal = _array(file, arrays, "goal", "f", 1, 2).astype(np.float64)
    if not (np.isfinite(x).all() and np.isfinite(y).all() and np.isfinite(goal).all()):
        raise MalformedResult(file, "x, y and goal must be finite")
    shape = (len(y), len(x))
    maps = {key: _float_map(file, arrays, key, shape) for key in ("learned", "true")}
    return {"x": x, "y": y, "goal": goal, **maps, **_demo_rewards(file, arrays)}


def load_reacher_rewards(method: str, seed: int, root: Path | None = None) -> dict[str, np.ndarray]:
    """``online/reacher-<method>/reward_maps_seed<seed>.npz``: x, y, goal, learned, true."""
    path = online_dir(root) / f"reacher-{method}" / f"reward_maps_seed{seed}.npz"
    return _read(_parse_reacher_rewards, path, repro_online("reacher", method))
