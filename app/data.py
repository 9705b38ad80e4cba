"""Read and validate the files the pipeline writes under ``results/``; the dashboard reads nothing else.

The results directory is ``$EVIL_RESULTS`` (a relative value is taken from the repository root), default
``results``. Files read, and what is checked (extra keys are allowed everywhere; the contract only grows):

Dynamics: ``train`` (the demonstrations come from it), ``val`` (validation: where every hyperparameter choice is
made) and ``test`` (reported only). Every file below must hold ``train`` and ``test``; ``val`` is optional, so
results written before validation existed still read, but a file that has any ``val`` entry must hold all of them,
well formed (``{train,val,test}`` below: val optional).

``summary.json`` (``dvc repro``)
    ``{"schema": 1, "rows": [...], "recovery": [...]}``. A row per (stage, env, method, variant, seed,
    dynamics) with at least ``stage, env, method, variant`` (str; variant may be null), ``seed`` (int),
    ``dynamics`` ("train" | "val" | "test"), ``normalized_return, return, cross_entropy, env_steps, wall_s``
    (number, or null/NaN when not measured). A recovery row: ``stage, experiment, param`` (str), ``seed``
    (int), ``truth, estimate, abs_error, rel_error`` (number or null).
``claims.json`` (``dvc repro``)
    ``{"schema": 1, "claims": [{"id", "text", "verdict", "evidence"}]}`` with verdict one of "holds",
    "does not hold", "not run"; evidence is a string (any other JSON value is shown as JSON).
``experts/<env>/metrics.json`` (``dvc repro experts``), env in gridworld, reacher, pointmass, cartpole
    ``{"env": <env>, "train": {...}, "val": {...}, "test": {...}}`` ("val" optional); every numeric key of a
    dynamics' block is shown (``expert_return``, ``random_return``, optional ``oracle_return``, ...).
``experts/<env>/curve_train.csv``, ``curve_val.csv`` (optional), ``curve_test.csv`` (``dvc repro experts``)
    CSV with header ``update, env_steps, true_return`` (the PPO expert's training curve on each dynamics).
``experts/<env>/trajectories.npz`` (``dvc repro experts``), loaded with ``allow_pickle=False``
    gridworld: ``{train,val,test}_walls`` bool[H, W], ``{train,val,test}_agent`` int[N, T, 2] ((row, col) per
    step, -1 after the episode ends), ``{train,val,test}_goals`` int[N, G, 2].
    pointmass: ``{train,val,test}_xy`` float[N, T, 2] (NaN after the episode ends), ``{train,val,test}_goal``
    float[N, 2], ``{train,val,test}_obstacle`` float[3] (centre x, centre y, radius; radius <= 0: no obstacle).

``online/<env>-<method>/curves.csv`` (``dvc repro online@<env>-<method>``), env in gridworld, reacher,
method in evil, bc, airl
    CSV with at least ``seed, step, env_steps, cross_entropy, true_return``, one row per (seed, step): step is
    the generation (EvIL), epoch (BC) or iteration (AIRL). seed and step are integers; every other column is a
    number or empty/NaN (BC has no env steps and no return during training). EvIL adds diagnostics, each
    optional here: ``true_fitness`` (the cross-entropy the true reward reaches at the same inner-loop length),
    ``null_fitness`` (the same for the null reward R = 0), ``true_reward_return, k, fitness_min, fitness_max,
    l1_after``.
``online/gridworld-<method>/reward_maps_seed<s>.npz`` (``dvc repro online@gridworld-<method>``), method in
evil, airl
    ``goals`` int[2, 2] ((row, col) of goal 1 and goal 2), ``{train,val,test}_walls`` bool[H, W],
    ``{train,val,test}_stage{0,1}`` float[H, W] (learned r(s') of landing on each cell; stage 0: both goals present,
    stage 1: goal 1 found; NaN on walls), ``true_stage0, true_stage1`` float[H, W].
``online/reacher-<method>/reward_maps_seed<s>.npz`` (``dvc repro online@reacher-<method>``)
    ``x`` float[W], ``y`` float[H], ``goal`` float[2], ``learned, true`` float[H, W] (NaN outside the reachable
    disc).

Every loader caches on (path, mtime) and raises ``MissingResult`` (with the command that produces the file)
or ``MalformedResult`` (naming the file and what is wrong); ``show_problems`` turns both into messages.
"""

from __future__ import annotations

import json
import math
import os
import zipfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pandas as pd
import streamlit as st

from evil import contract

REPO_ROOT = Path(__file__).resolve().parent.parent
RESULTS_ENV_VAR = "EVIL_RESULTS"

REPRO_ALL = "dvc repro"
REPRO_EXPERTS = "dvc repro experts"
REPRO_ONLINE = "dvc repro online"

# The contract's names (`evil.contract`), in display order; names outside these lists sort after them.
SCHEMA, DYNAMICS, STAGES, ENVS, METHODS, VERDICTS = (
    contract.SCHEMA,
    contract.DYNAMICS,
    contract.STAGES,
    contract.ENVS,
    contract.METHODS,
    contract.VERDICTS,
)
# Every results file holds these; the others (validation) may be absent from results written before they existed.
REQUIRED_DYNAMICS = ("train", "test")
OPTIONAL_DYNAMICS = tuple(d for d in DYNAMICS if d not in REQUIRED_DYNAMICS)
DYNAMICS_TITLES = {"train": "train", "val": "validation", "test": "test"}
DYNAMICS_ROLES = {
    "train": "the demonstrations come from here",
    "val": "every hyperparameter choice is made here",
    "test": "reported only, never used to choose",
}
DYNAMICS_NOTE = (
    "Dynamics: train, where the demonstrations come from; validation (`val`), where every hyperparameter choice "
    "is made; test, reported only."
)
METHOD_TITLES = {"evil": "EvIL", "bc": "BC", "airl": "AIRL", "expert": "expert", "random": "random"}
ONLINE_ENVS = contract.ONLINE_ENVS
ONLINE_METHODS = ("evil", "bc", "airl")
REWARD_METHODS = ("evil", "airl")  # BC recovers no reward
REFERENCE_METHODS = ("expert", "random")
ENV_TITLES = {
    "gridworld": "Gridworld",
    "reacher": "Reacher",
    "pointmass": "Point mass",
    "cartpole": "CartPole",
}

GROUP_KEYS = list(contract.GROUP_KEYS)
TABLE_METRICS = ("normalized_return", "return", "cross_entropy", "env_steps")
CURVE_COLUMNS = ("update", "env_steps", "true_return")
TRAINING_COLUMNS = ("seed", "step", "env_steps", "cross_entropy", "true_return")
EVIL_DIAGNOSTICS = (
    "true_fitness",
    "null_fitness",
    "true_reward_return",
    "k",
    "fitness_min",
    "fitness_max",
    "l1_after",
)


class ResultsProblem(Exception):
    """A results file the dashboard needs is missing or unreadable."""

    def __init__(self, path: Path, message: str):
        super().__init__(message)
        self.path = path
        self.message = message


class MissingResult(ResultsProblem):
    def __init__(self, path: Path, command: str):
        super().__init__(path, f"`{path}` is missing. Produce it with `{command}`.")
        self.command = command


class MalformedResult(ResultsProblem):
    def __init__(self, path: Path, reason: str):
        super().__init__(path, f"Cannot read `{path}`: {reason}")


@contextmanager
def show_problems() -> Iterator[None]:
    """Run a page section: a missing input becomes an info box, a malformed one an error (no traceback)."""
    try:
        yield
    except MissingResult as exc:
        st.info(exc.message, icon=":material/hourglass_empty:")
    except MalformedResult as exc:
        st.error(exc.message, icon=":material/error:")


def results_dir() -> Path:
    path = Path(os.environ.get(RESULTS_ENV_VAR) or "results").expanduser()
    return path if path.is_absolute() else REPO_ROOT / path


def experts_dir(root: Path | None = None) -> Path:
    return (root or results_dir()) / "experts"


def online_dir(root: Path | None = None) -> Path:
    return (root or results_dir()) / "online"


def repro_online(env: str, method: str) -> str:
    return f"{REPRO_ONLINE}@{env}-{method}"


def dynamics_title(dynamics: str) -> str:
    """'validation' for val; other names as they are."""
    return DYNAMICS_TITLES.get(dynamics, dynamics)


def _present_dynamics(has: Callable[[str], bool]) -> tuple[str, ...]:
    """The dynamics a file is read for, in contract order: the required ones, and each optional one it has
    (``has(dynamics)``); what is read is then checked as strictly as a required dynamics."""
    return tuple(d for d in DYNAMICS if d in REQUIRED_DYNAMICS or has(d))


def _npz_has(arrays: dict) -> Callable[[str], bool]:
    """Whether an archive has any ``<dynamics>_*`` array."""
    return lambda dynamics: any(key.startswith(f"{dynamics}_") for key in arrays)


def _mtime_ns(path: Path, command: str) -> int:
    try:
        return path.stat().st_mtime_ns
    except FileNotFoundError:
        raise MissingResult(path, command) from None


# Every loader is a parser `parse(file: Path, *args)` read through `_read`, which caches on (parser, path, mtime,
# args): a rewritten file has a new mtime, so it is re-read without a restart. 128 entries per parser.
_PARSERS: dict[str, Callable] = {}


def _parser(parse: Callable) -> Callable:
    _PARSERS[parse.__name__] = parse
    return parse


@st.cache_data(max_entries=128 * 8, show_spinner=False)
def _cached(parser: str, path: str, mtime_ns: int, *args):
    return _PARSERS[parser](Path(path), *args)


def _read(parse: Callable, path: Path, command: str, *args):
    """``parse(path, *args)``, cached; a missing file raises ``MissingResult`` naming ``command``."""
    return _cached(parse.__name__, str(path), _mtime_ns(path, command), *args)


def order_key(values: pd.Series, order: tuple[str, ...]) -> pd.Series:
    """Sort key putting known names in contract order, then the rest alphabetically."""
    rank = {name: i for i, name in enumerate(order)}
    return values.map(lambda v: (rank.get(v, len(order)), str(v)))


def sorted_names(values: pd.Series, order: tuple[str, ...]) -> list[str]:
    unique = pd.Series(values.unique())
    return [unique[i] for i in order_key(unique, order).sort_values().index]


# ---------------------------------------------------------------------------------------------------- JSON


def _read_json(path: Path) -> object:
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as exc:
        raise MalformedResult(path, str(exc)) from None
    except json.JSONDecodeError as exc:
        raise MalformedResult(path, f"not valid JSON ({exc})") from None


def _frame(records: list[dict], columns: dict) -> pd.DataFrame:
    return pd.DataFrame.from_records(records) if records else pd.DataFrame(columns=list(columns))


@_parser
def _parse_summary(file: Path) -> tuple[pd.DataFrame, pd.DataFrame]:
    try:
        rows, recovery = contract.read_summary(_read_json(file), file)
    except contract.ContractError as exc:
        raise MalformedResult(file, exc.reason) from None
    return _frame(rows, contract.SUMMARY_COLUMNS), _frame(recovery, contract.RECOVERY_COLUMNS)


def load_summary(root: Path | None = None) -> tuple[pd.DataFrame, pd.DataFrame]:
    """(rows, recovery) of ``summary.json`` as DataFrames."""
    return _read(_parse_summary, (root or results_dir()) / "summary.json", REPRO_ALL)


@_parser
def _parse_claims(file: Path) -> list[dict]:
    try:
        claims = contract.read_claims(_read_json(file), file)
    except contract.ContractError as exc:
        raise MalformedResult(file, exc.reason) from None
    return [{key: claim[key] for key in contract.CLAIM_KEYS} for claim in claims]


def load_claims(root: Path | None = None) -> list[dict]:
    return _read(_parse_claims, (root or results_dir()) / "claims.json", REPRO_ALL)


@_parser
def _parse_expert_metrics(file: Path, env: str) -> pd.DataFrame:
    doc = _read_json(file)
    if not isinstance(doc, dict):
        raise MalformedResult(file, f"expected a JSON object, found {type(doc).__name__}")
    if doc.get("env", env) != env:
        raise MalformedResult(file, f'"env" is {doc["env"]!r} but the file lies under experts/{env}/')
    records = []
    for dynamics in _present_dynamics(lambda d: d in doc):
        block = doc.get(dynamics)
        if not isinstance(block, dict):
            raise MalformedResult(file, f'expected "{dynamics}" to be an object, found {type(block).__name__}')
        # Show whatever numbers are there; strings/lists are metadata, not metrics.
        numbers = {k: float(v) for k, v in block.items() if isinstance(v, int | float) and not isinstance(v, bool)}
        records.append({"env": env, "dynamics": dynamics, **numbers})
    return pd.DataFrame.from_records(records)


def load_expert_metrics(env: str, root: Path | None = None) -> pd.DataFrame:
    """One row per dynamics (train, val if present, test) with every numeric key of ``experts/<env>/metrics.json``."""
    return _read(_parse_expert_metrics, experts_dir(root) / env / "metrics.json", REPRO_EXPERTS, env)


# ----------------------------------------------------------------------------------------------------- CSV


def _read_csv(file: Path, columns: tuple[str, ...]) -> pd.DataFrame:
    try:
        frame = pd.read_csv(file)
    except (OSError, UnicodeDecodeError, pd.errors.ParserError, pd.errors.EmptyDataError) as exc:
        raise MalformedResult(file, f"not a readable CSV ({exc})") from None
    missing = [c for c in columns if c not in frame.columns]
    if missing:
        found = ", ".join(map(str, frame.columns))
        raise MalformedResult(file, f"header lacks {', '.join(missing)} (found: {found})")
    if frame.empty:
        raise MalformedResult(file, "has a header but no rows")
    return frame


def _numeric(file: Path, frame: pd.DataFrame, column: str, allow_nan: bool) -> pd.Series:
    """``column`` as floats; text is an error, inf always, an empty cell or NaN unless ``allow_nan``."""
    values = pd.to_numeric(frame[column], errors="coerce")
    text = values.isna() & frame[column].notna()
    if text.any():
        raise MalformedResult(file, f"column {column} holds {frame[column][text].iloc[0]!r}, not a number")
    array = values.to_numpy(dtype=float)
    if np.isinf(array).any() or (not allow_nan and np.isnan(array).any()):
        raise MalformedResult(file, f"column {column} holds values that are not finite numbers")
    return values.astype(float)


@_parser
def _parse_expert_curve(file: Path) -> pd.DataFrame:
    frame = _read_csv(file, CURVE_COLUMNS)
    for column in CURVE_COLUMNS:
        # An update in which no episode finished has no return to report (NaN); the counters are always set.
        frame[column] = _numeric(file, frame, column, allow_nan=column == "true_return")
    return frame


def expert_curve_file(env: str, dynamics: str, root: Path | None = None) -> Path:
    return experts_dir(root) / env / f"curve_{dynamics}.csv"


def load_expert_curve(env: str, dynamics: str, root: Path | None = None) -> pd.DataFrame:
    return _read(_parse_expert_curve, expert_curve_file(env, dynamics, root), REPRO_EXPERTS)


def expert_curve_dynamics(env: str, root: Path | None = None) -> tuple[str, ...]:
    """The dynamics to draw an expert curve for: the required ones (missing: reported by the loader) and each
    optional one whose ``curve_<dynamics>.csv`` exists."""
    return _present_dynamics(lambda d: expert_curve_file(env, d, root).exists())


@_parser
def _parse_training_curves(file: Path) -> pd.DataFrame:
    frame = _read_csv(file, TRAINING_COLUMNS)
    for column in ("seed", "step"):
        values = _numeric(file, frame, column, allow_nan=False)
        if (values != values.round()).any():
            raise MalformedResult(file, f"column {column} should hold integers")
        frame[column] = values.astype(np.int64)
    for column in TRAINING_COLUMNS[2:] + EVIL_DIAGNOSTICS:
        if column in frame.columns:
            frame[column] = _numeric(file, frame, column, allow_nan=True)
    repeated = frame.duplicated(["seed", "step"])
    if repeated.any():
        seed, step = frame.loc[repeated, ["seed", "step"]].iloc[0]
        raise MalformedResult(file, f"holds seed {seed}, step {step} more than once")
    return frame.sort_values(["seed", "step"], ignore_index=True)


def load_training_curves(env: str, method: str, root: Path | None = None) -> pd.DataFrame:
    """``online/<env>-<method>/curves.csv``: one row per (seed, step), sorted; see the module docstring."""
    path = online_dir(root) / f"{env}-{method}" / "curves.csv"
    return _read(_parse_training_curves, path, repro_online(env, method))


def curve_stats(frame: pd.DataFrame, metric: str, x: str = "step") -> pd.DataFrame:
    """Mean and standard error over seeds of ``metric`` at each step, against ``x``.

    Columns ``x`` (for ``x="env_steps"``: the mean over seeds at that step), ``mean``, ``se`` (NaN with one seed)
    and ``seeds``, one row per step, in step order. Rows where ``metric`` or ``x`` is NaN are left out first.
    """
    kept = frame[frame[metric].notna() & frame[x].notna()]
    grouped = kept.groupby("step", sort=True)
    stats = grouped.agg(mean=(metric, "mean"), se=(metric, "sem"), seeds=("seed", "nunique"))
    stats.insert(0, "x", stats.index.to_numpy(dtype=float) if x == "step" else grouped[x].mean())
    return stats.reset_index(drop=True)


# ----------------------------------------------------------------------------------------------------- NPZ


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
    return maps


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
    return {"x": x, "y": y, "goal": goal, **{key: _float_map(file, arrays, key, shape) for key in ("learned", "true")}}


def load_reacher_rewards(method: str, seed: int, root: Path | None = None) -> dict[str, np.ndarray]:
    """``online/reacher-<method>/reward_maps_seed<seed>.npz``: x, y, goal, learned, true."""
    path = online_dir(root) / f"reacher-{method}" / f"reward_maps_seed{seed}.npz"
    return _read(_parse_reacher_rewards, path, repro_online("reacher", method))


# ------------------------------------------------------------------------------------------------ Tables


def mean_se_table(rows: pd.DataFrame) -> pd.DataFrame:
    """Mean and standard error over seeds of the table metrics, one row per stage/env/method/variant/dynamics.

    Columns: the group keys, ``seeds``, and ``<metric>_mean`` / ``<metric>_se`` (se is NaN with one seed).
    """
    aggregations = {"seeds": ("seed", "nunique")}
    for metric in TABLE_METRICS:
        aggregations[f"{metric}_mean"] = (metric, "mean")
        aggregations[f"{metric}_se"] = (metric, "sem")
    table = rows.groupby(GROUP_KEYS, dropna=False, sort=False).agg(**aggregations).reset_index()
    keys = pd.DataFrame(
        {
            "stage": order_key(table["stage"], STAGES),
            "env": order_key(table["env"], ENVS),
            "method": order_key(table["method"], METHODS),
            "variant": table["variant"].astype(str),
            "dynamics": order_key(table["dynamics"], DYNAMICS),
        }
    )
    order = sorted(range(len(table)), key=lambda i: tuple(keys.iloc[i]))
    return table.iloc[order].reset_index(drop=True)


def format_mean_se(mean: float, se: float) -> str:
    """'0.8123 ± 0.012'; large counts with thousands separators; just the mean when se is unknown."""
    if mean is None or math.isnan(mean):
        return "—"
    if abs(mean) >= 1e4:
        text = f"{mean:,.0f}"
        return text if math.isnan(se) else f"{text} ± {se:,.0f}"
    text = f"{mean:.4g}"
    return text if math.isnan(se) else f"{text} ± {se:.2g}"


def final_numbers(rows: pd.DataFrame, env: str) -> pd.DataFrame:
    """The end-of-training rows of ``env`` as :func:`mean_se_table`, ordered by method, then dynamics (train, val,
    test).

    Train dynamics: stage "online"; validation and test dynamics: stage "transfer" (methods evil, bc, airl);
    references: stage "experts" (methods expert, random, every dynamics).
    """
    learners = rows["method"].isin(ONLINE_METHODS) & (
        ((rows["stage"] == "online") & (rows["dynamics"] == "train"))
        | ((rows["stage"] == "transfer") & rows["dynamics"].isin(("val", "test")))
    )
    references = rows["method"].isin(REFERENCE_METHODS) & (rows["stage"] == "experts")
    table = mean_se_table(rows[(rows["env"] == env) & (learners | references)])
    methods, dynamics = order_key(table["method"], METHODS), order_key(table["dynamics"], DYNAMICS)
    order = sorted(range(len(table)), key=lambda i: (methods[i], dynamics[i]))
    return table.iloc[order].reset_index(drop=True)
