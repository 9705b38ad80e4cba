"""The ablation and shaping stages' files (issue 16), read and checked as ``app.data`` reads the others.

``ablate/<setting>/metrics.json`` (``dvc repro ablate@<setting>``), one folder per setting (names are free: the
folders present are the settings)
    a header ``{"setting", "group" (regulariser | schedule | warm_start | reference), "roles": {group: role},
    "reference_roles", "budget" (own | equal), "overrides" [str], "generations", "reference_generations",
    "planned_updates", "reference_updates" (int), "over_budget" (bool), ...}`` and per seed ``"seed<s>": {"train":
    {"return", "normalized_return", "cross_entropy", ...}, "val": {...} (optional), "test": {...}, "env_steps",
    "inner_updates", "wall_s", "final_mean_fitness", "final_true_fitness", "final_null_fitness"}``; a judged number
    may be null (not measured).
``ablate/<setting>/curves.csv`` (``dvc repro ablate@<setting>``)
    header ``seed, step, env_steps, cross_entropy`` and the diagnostics (``true_fitness, null_fitness,
    fitness_std, k, ...``, each optional here), one row per (seed, generation).
``ablate_signal/<env>/metrics.json`` (``dvc repro ablate_signal@<env>``)
    ``{"env", "dim", "sigma", "chance_cosine_sd" (1/sqrt(dim)), "cells": [{"population", "k", "pairs",
    "cosine_mean", "cosine_sd", "cosine_se", "norm_mean", "norm_sd"}]}``; ``signal.csv``: ``population, k, pair,
    cosine, norm_a, norm_b``.
``shaping/<target>/metrics.json`` (``dvc repro shaping@<target>``)
    ``{"threshold", "generations", "population", "num_updates", "measure", "seed<s>": {"train": {"steps_unshaped",
    "steps_shaped", "ratio", "final_unshaped", "final_shaped"} (null: the threshold never reached), "test": {...},
    "search": {"mean_area": [...], "fitness_std": [...]} (per generation)}}``; ``curves.csv``: ``seed, dynamics,
    shaping (none | evolved), env_steps, normalized_return``.
Extra keys are allowed everywhere.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pandas as pd

from app.curve_files import _numeric, _read_csv
from app.data import DYNAMICS, REQUIRED_DYNAMICS, MalformedResult, _parser, _read, _read_json, results_dir
from app.recovery_files import _number, _object

REFERENCE = "reference"  # the setting (and group) every other setting stands beside
GROUPS = ("regulariser", "schedule", "warm_start")
GROUP_TITLES = {"regulariser": "Regulariser", "schedule": "Inner-loop schedule", "warm_start": "Warm start"}
JUDGED = ("normalized_return", "return", "cross_entropy")
SEED_NUMBERS = (
    "env_steps",
    "inner_updates",
    "wall_s",
    "final_mean_fitness",
    "final_true_fitness",
    "final_null_fitness",
)
SIGNAL_ENV = "gridworld"
CELL_KEYS = ("cosine_mean", "cosine_sd", "cosine_se", "norm_mean", "norm_sd")
SHAPING_TARGETS = ("gridworld-evil", "gridworld-airl")
SHAPING_DYNAMICS = ("train", "test")
SHAPING_NUMBERS = ("steps_unshaped", "steps_shaped", "ratio", "final_unshaped", "final_shaped")
SHAPINGS = ("none", "evolved")
SEED_KEY = re.compile(r"^seed(\d+)$")

REPRO_ABLATE = "dvc repro ablate"
REPRO_SHAPING = "dvc repro shaping"
# What writes the ablation and shaping claims into claims.json: their stages, then the report.
REPRO_CLAIMS = "dvc repro ablate ablate_signal shaping report"


def ablate_dir(root: Path | None = None) -> Path:
    return (root or results_dir()) / "ablate"


def ablate_command(setting: str) -> str:
    return f"{REPRO_ABLATE}@{setting}"


def signal_dir(env: str = SIGNAL_ENV, root: Path | None = None) -> Path:
    return (root or results_dir()) / "ablate_signal" / env


def signal_command(env: str = SIGNAL_ENV) -> str:
    return f"dvc repro ablate_signal@{env}"


def shaping_dir(target: str, root: Path | None = None) -> Path:
    return (root or results_dir()) / "shaping" / target


def shaping_command(target: str) -> str:
    return f"{REPRO_SHAPING}@{target}"


def _folders(parent: Path) -> list[str]:
    try:
        return sorted(p.name for p in parent.iterdir() if p.is_dir() and not p.name.startswith("."))
    except (FileNotFoundError, NotADirectoryError):
        return []


def settings(root: Path | None = None) -> list[str]:
    """The setting folders under ``ablate/``: the reference first, then by name."""
    return sorted(_folders(ablate_dir(root)), key=lambda s: (s != REFERENCE, s))


def shaping_targets(root: Path | None = None) -> list[str]:
    """The target folders under ``shaping/``: the known targets in order, then any other by name."""
    rank = {t: i for i, t in enumerate(SHAPING_TARGETS)}
    return sorted(_folders((root or results_dir()) / "shaping"), key=lambda t: (rank.get(t, len(rank)), t))


def _text(file: Path, where: str, value) -> str:
    if not isinstance(value, str) or not value:
        raise MalformedResult(file, f"{where} is {value!r}, expected a non-empty string")
    return value


def _integer(file: Path, where: str, value) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise MalformedResult(file, f"{where} is {value!r}, expected an integer")
    return value


def _nan(value: float | None) -> float:
    return math.nan if value is None else value


def _seeds(file: Path, doc: dict) -> list[tuple[int, dict]]:
    found = sorted((int(m[1]), key) for key in doc if (m := SEED_KEY.match(key)))
    if not found:
        raise MalformedResult(file, 'holds no "seed<s>" entries: the stage wrote no seed')
    return [(seed, _object(file, key, doc[key])) for seed, key in found]


def _dynamics(file: Path, where: str, block: dict, names: tuple[str, ...]) -> tuple[str, ...]:
    """The dynamics of ``block`` to read: the required ones (an error when absent) and each other one present."""
    present = tuple(d for d in names if d in REQUIRED_DYNAMICS or d in block)
    missing = [d for d in present if d not in block]
    if missing:
        raise MalformedResult(file, f'{where} lacks "{missing[0]}"')
    return present


# -------------------------------------------------------------------------------------------------- ablate


@_parser
def _parse_metrics(file: Path, setting: str) -> dict:
    doc = _object(file, "the file", _read_json(file))
    name = doc.get("setting", setting)
    if name != setting:
        raise MalformedResult(file, f'"setting" is {name!r} but the file lies under ablate/{setting}/')
    roles = _object(file, '"roles"', doc.get("roles"))
    header = {
        "setting": setting,
        "group": _text(file, '"group"', doc.get("group")),
        "roles": {k: _text(file, f'"roles.{k}"', v) for k, v in roles.items()},
        "budget": str(doc.get("budget", "own")),
        "overrides": [str(o) for o in doc.get("overrides", []) or []],
        "generations": _integer(file, '"generations"', doc.get("generations")),
        "reference_generations": doc.get("reference_generations"),
        "planned_updates": _integer(file, '"planned_updates"', doc.get("planned_updates")),
        "reference_updates": _integer(file, '"reference_updates"', doc.get("reference_updates")),
        "over_budget": doc.get("over_budget", False),
    }
    if not isinstance(header["over_budget"], bool):
        raise MalformedResult(file, f'"over_budget" is {header["over_budget"]!r}, expected true or false')
    if header["reference_generations"] is not None:
        _integer(file, '"reference_generations"', header["reference_generations"])
    judged, per_seed = [], []
    for seed, block in _seeds(file, doc):
        for dyn in _dynamics(file, f"seed{seed}", block, DYNAMICS):
            numbers = _object(file, f"seed{seed}.{dyn}", block[dyn])
            row = {"seed": seed, "dynamics": dyn}
            for key in JUDGED:
                if key not in numbers and key != "return":
                    raise MalformedResult(file, f'seed{seed}.{dyn} lacks "{key}" (null when not measured)')
                row[key] = _nan(_number(file, f"seed{seed}.{dyn}.{key}", numbers.get(key), nullable=True))
            judged.append(row)
        per_seed.append(
            {"seed": seed, **{k: _nan(_number(file, f"seed{seed}.{k}", block.get(k), True)) for k in SEED_NUMBERS}}
        )
    return {**header, "judged": pd.DataFrame.from_records(judged), "seeds": pd.DataFrame.from_records(per_seed)}


def load_metrics(setting: str, root: Path | None = None) -> dict:
    """``ablate/<setting>/metrics.json``: the header's keys (``setting, group, roles, budget, overrides,
    generations, reference_generations, planned_updates, reference_updates, over_budget``), ``judged`` (DataFrame
    ``seed, dynamics, normalized_return, return, cross_entropy``; NaN: not measured) and ``seeds`` (DataFrame
    ``seed`` and ``SEED_NUMBERS``)."""
    return _read(_parse_metrics, ablate_dir(root) / setting / "metrics.json", ablate_command(setting), setting)


def _integers(file: Path, frame: pd.DataFrame, column: str) -> pd.Series:
    values = _numeric(file, frame, column, allow_nan=False)
    if (values != values.round()).any():
        raise MalformedResult(file, f"column {column} should hold integers")
    return values.astype(np.int64)


@_parser
def _parse_curves(file: Path) -> pd.DataFrame:
    frame = _read_csv(file, ("seed", "step", "env_steps", "cross_entropy"))
    for column in frame.columns:
        if column in ("seed", "step"):
            frame[column] = _integers(file, frame, column)
        else:
            frame[column] = _numeric(file, frame, column, allow_nan=True)
    repeated = frame.duplicated(["seed", "step"])
    if repeated.any():
        seed, step = frame.loc[repeated, ["seed", "step"]].iloc[0]
        raise MalformedResult(file, f"holds seed {seed}, step {step} more than once")
    return frame.sort_values(["seed", "step"], ignore_index=True)


def load_curves(setting: str, root: Path | None = None) -> pd.DataFrame:
    """``ablate/<setting>/curves.csv``, one row per (seed, generation), sorted; every column but seed and step a
    float (NaN where not measured)."""
    return _read(_parse_curves, ablate_dir(root) / setting / "curves.csv", ablate_command(setting))


# -------------------------------------------------------------------------------------------------- signal


@_parser
def _parse_signal(file: Path, env: str) -> dict:
    doc = _object(file, "the file", _read_json(file))
    if doc.get("env", env) != env:
        raise MalformedResult(file, f'"env" is {doc["env"]!r} but the file lies under ablate_signal/{env}/')
    dim = _integer(file, '"dim"', doc.get("dim"))
    chance = _number(file, '"chance_cosine_sd"', doc.get("chance_cosine_sd", 1 / math.sqrt(max(dim, 1))), False)
    if dim < 1 or chance <= 0:
        raise MalformedResult(file, f'"dim" {dim} and "chance_cosine_sd" {chance} should be positive')
    cells = doc.get("cells")
    if not isinstance(cells, list) or not cells:
        raise MalformedResult(file, '"cells" should be a non-empty list of (population, k) cells')
    rows = []
    for i, cell in enumerate(cells):
        cell = _object(file, f"cells[{i}]", cell)
        row = {key: _integer(file, f"cells[{i}].{key}", cell.get(key)) for key in ("population", "k", "pairs")}
        for key in CELL_KEYS:
            row[key] = _nan(_number(file, f"cells[{i}].{key}", cell.get(key), nullable=key != "cosine_mean"))
        if abs(row["cosine_mean"]) > 1 + 1e-6:
            raise MalformedResult(file, f"cells[{i}].cosine_mean is {row['cosine_mean']}, outside [-1, 1]")
        rows.append(row)
    frame = pd.DataFrame.from_records(rows)
    if frame.duplicated(["population", "k"]).any():
        population, k = frame.loc[frame.duplicated(["population", "k"]), ["population", "k"]].iloc[0]
        raise MalformedResult(file, f"holds population {population}, k {k} more than once")
    sigma = doc.get("sigma")
    sigma = None if sigma is None else _number(file, '"sigma"', sigma, nullable=False)
    return {
        "env": env,
        "dim": dim,
        "sigma": sigma,
        "chance_cosine_sd": chance,
        "init_key": doc.get("init_key"),
        "cells": frame.sort_values(["population", "k"], ignore_index=True),
    }


def load_signal(env: str = SIGNAL_ENV, root: Path | None = None) -> dict:
    """``ablate_signal/<env>/metrics.json``: ``dim, sigma, chance_cosine_sd, init_key`` and ``cells`` (DataFrame
    ``population, k, pairs, cosine_mean, cosine_sd, cosine_se, norm_mean, norm_sd``, sorted)."""
    return _read(_parse_signal, signal_dir(env, root) / "metrics.json", signal_command(env), env)


@_parser
def _parse_pairs(file: Path) -> pd.DataFrame:
    frame = _read_csv(file, ("population", "k", "pair", "cosine"))
    for column in frame.columns:
        if column in ("population", "k", "pair"):
            frame[column] = _integers(file, frame, column)
        else:
            frame[column] = _numeric(file, frame, column, allow_nan=column != "cosine")
    if (frame["cosine"].abs() > 1 + 1e-6).any():
        raise MalformedResult(file, "column cosine holds values outside [-1, 1]")
    return frame


def load_pairs(env: str = SIGNAL_ENV, root: Path | None = None) -> pd.DataFrame:
    """``ablate_signal/<env>/signal.csv``: one row per (population, k, pair) with its cosine and norms."""
    return _read(_parse_pairs, signal_dir(env, root) / "signal.csv", signal_command(env))


# ------------------------------------------------------------------------------------------------- shaping


@_parser
def _parse_shaping(file: Path) -> dict:
    doc = _object(file, "the file", _read_json(file))
    threshold = _number(file, '"threshold"', doc.get("threshold"), nullable=False)
    steps, search = [], []
    for seed, block in _seeds(file, doc):
        for dyn in _dynamics(file, f"seed{seed}", block, DYNAMICS):
            numbers = _object(file, f"seed{seed}.{dyn}", block[dyn])
            row = {"seed": seed, "dynamics": dyn}
            for key in SHAPING_NUMBERS:
                row[key] = _nan(_number(file, f"seed{seed}.{dyn}.{key}", numbers.get(key), nullable=True))
            steps.append(row)
        found = block.get("search")
        if found is None:
            continue
        found = _object(file, f"seed{seed}.search", found)
        curves = {}
        for key in ("mean_area", "fitness_std"):
            values = found.get(key, [])
            if not isinstance(values, list):
                raise MalformedResult(file, f"seed{seed}.search.{key} should be a list (one number per generation)")
            curves[key] = [_nan(_number(file, f"seed{seed}.search.{key}[{i}]", v, True)) for i, v in enumerate(values)]
        length = max(len(v) for v in curves.values())
        for g in range(length):
            search.append(
                {"seed": seed, "generation": g + 1, **{k: v[g] if g < len(v) else math.nan for k, v in curves.items()}}
            )
    extra = {k: doc.get(k) for k in ("generations", "population", "num_updates", "measure")}
    return {
        "threshold": threshold,
        **extra,
        "steps": pd.DataFrame.from_records(steps),
        "search": pd.DataFrame.from_records(search, columns=["seed", "generation", "mean_area", "fitness_std"]),
    }


def load_shaping(target: str, root: Path | None = None) -> dict:
    """``shaping/<target>/metrics.json``: ``threshold, generations, population, num_updates, measure``, ``steps``
    (DataFrame ``seed, dynamics`` and ``SHAPING_NUMBERS``; NaN: the threshold never reached) and ``search``
    (DataFrame ``seed, generation, mean_area, fitness_std``)."""
    return _read(_parse_shaping, shaping_dir(target, root) / "metrics.json", shaping_command(target))


@_parser
def _parse_shaping_curves(file: Path) -> pd.DataFrame:
    frame = _read_csv(file, ("seed", "dynamics", "shaping", "env_steps", "normalized_return"))
    frame["seed"] = _integers(file, frame, "seed")
    frame["env_steps"] = _numeric(file, frame, "env_steps", allow_nan=False)
    frame["normalized_return"] = _numeric(file, frame, "normalized_return", allow_nan=True)
    for column, allowed in (("dynamics", DYNAMICS), ("shaping", SHAPINGS)):
        bad = ~frame[column].isin(allowed)
        if bad.any():
            wanted = " or ".join(allowed)
            raise MalformedResult(file, f"column {column} holds {frame[column][bad].iloc[0]!r}, expected {wanted}")
    return frame.sort_values(["dynamics", "shaping", "seed", "env_steps"], ignore_index=True)


def load_shaping_curves(target: str, root: Path | None = None) -> pd.DataFrame:
    """``shaping/<target>/curves.csv``: ``seed, dynamics, shaping, env_steps, normalized_return`` (the mean over
    the judge's agents of that seed), sorted."""
    return _read(_parse_shaping_curves, shaping_dir(target, root) / "curves.csv", shaping_command(target))
