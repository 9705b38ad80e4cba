"""Stage offline@<variant>'s files (issue 15), read and checked as ``app.data`` reads the others.

Folders ``offline/<variant>`` (``dvc repro offline@<variant>``), variants 2a-2f and bc. Each holds, beside the
summary rows that reach ``summary.json``:

``curves.csv``
    header ``seed, step`` and, for 2a-2f, ``k, fitness_mean, mean_fitness, model_demo_mse`` (per generation: the
    members' mean fitness, the ES mean's, the evolved model's one-step error on the trajectory, NaN where there is
    none); for bc ``train_loss`` per epoch.
``rollouts.npz``
    ``real`` float[R, T+1, obs] (held-out expert trajectories, NaN after an episode), ``believed`` float[S, R, T+1,
    obs] (each seed's final model replaying their actions open loop from their real start; S = 0 without a model:
    2f and bc), ``seeds`` int[S].
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from app.array_files import _array, _npz
from app.curve_files import _numeric, _read_csv
from app.data import MalformedResult, _parser, _read, results_dir
from evil.contract import OFFLINE_VARIANTS

VARIANTS = (*OFFLINE_VARIANTS, "bc")
TITLES = {
    "2a": "2a evolved model, known reward structure",
    "2b": "2b evolved model, reward MLP",
    "2c": "2c as 2b + model error in the fitness",
    "2d": "2d fitted model (frozen)",
    "2e": "2e fitted on 20 % of the transitions",
    "2f": "2f true environment (online reference)",
    "bc": "BC on the same trajectory",
}


def folder(variant: str, root: Path | None = None) -> Path:
    return (root or results_dir()) / "offline" / variant


def command(variant: str) -> str:
    return f"dvc repro offline@{variant}"


def present(root: Path | None = None) -> list[str]:
    """The variants whose folder exists, in contract order."""
    return [v for v in VARIANTS if folder(v, root).is_dir()]


@_parser
def _parse_curves(file: Path) -> pd.DataFrame:
    frame = _read_csv(file, ("seed", "step"))
    for column in frame.columns:
        frame[column] = _numeric(file, frame, column, allow_nan=column not in ("seed", "step"))
    return frame


def load_curves(variant: str, root: Path | None = None) -> pd.DataFrame:
    return _read(_parse_curves, folder(variant, root) / "curves.csv", command(variant))


@_parser
def _parse_rollouts(file: Path) -> dict[str, np.ndarray]:
    arrays = _npz(file)
    real = _array(file, arrays, "real", "f", 3)
    believed = _array(file, arrays, "believed", "f", 4, real.shape[-1])
    seeds = _array(file, arrays, "seeds", "i", 1)
    if believed.shape[0] != seeds.shape[0] or believed.shape[1:] != real.shape:
        raise MalformedResult(
            file, f"believed {believed.shape} does not match seeds {seeds.shape} and real {real.shape}"
        )
    return {"real": real, "believed": believed, "seeds": seeds.astype(int)}


def load_rollouts(variant: str, root: Path | None = None) -> dict[str, np.ndarray]:
    return _read(_parse_rollouts, folder(variant, root) / "rollouts.npz", command(variant))
