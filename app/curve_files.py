"""The CSV files of ``results/`` (expert and training curves), read and checked as ``app.data`` describes; and
the mean ± standard error of a training curve over seeds."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pandas as pd

from app.data import (
    CURVE_COLUMNS,
    EVIL_DIAGNOSTICS,
    REPRO_EXPERTS,
    TRAINING_COLUMNS,
    MalformedResult,
    _parser,
    _present_dynamics,
    _read,
    experts_dir,
    online_dir,
    repro_online,
)


def _ends_mid_row(file: Path) -> bool:
    """Whether a non-empty CSV's last byte is not a line break: the pipeline ends every row with one, so the file
    was cut off (a copy or a write that stopped) and its last row is incomplete."""
    with file.open("rb") as handle:
        head = handle.read(1 << 16)
        if b"\n" not in head.rstrip(b"\r\n"):
            return False  # a header alone (or nothing): reported as such by the reader
        handle.seek(-1, os.SEEK_END)
        return handle.read(1) not in (b"\n", b"\r")


def _read_csv(file: Path, columns: tuple[str, ...]) -> pd.DataFrame:
    try:
        if _ends_mid_row(file):
            raise MalformedResult(file, "ends in the middle of a row: the file looks truncated (re-run its stage)")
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
