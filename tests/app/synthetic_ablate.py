"""Synthetic ablate@<setting>, ablate_signal@gridworld and shaping@<target> files (issue 16) for the dashboard
tests. Made-up, seeded numbers in the pipeline's formats (pipeline/ablate.py, ablate_signal.py, shaping.py)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

SEEDS = (0, 1, 2)
GENERATIONS = 8
STEPS_PER_GENERATION = 4096
# setting -> (group, roles, budget, planned updates, over budget, mean test normalised return)
REFERENCE_ROLES = {"regulariser": "distill", "schedule": "growing", "warm_start": "pi0"}
SETTINGS = {
    "reference": ("reference", {}, "own", 1200, False, 0.80),
    "l1-1e-3": ("regulariser", {"regulariser": "l1"}, "own", 1200, False, 0.55),
    "neither": ("regulariser", {"regulariser": "neither"}, "own", 1200, False, 0.40),
    "fixed-kmax": ("schedule", {"schedule": "fixed"}, "equal", 1180, False, 0.60),
    "full": ("schedule", {"schedule": "full"}, "equal", 3000, True, 0.30),
    "warm-w5": ("warm_start", {"warm_start": "every_w"}, "own", 1240, False, 0.85),
}
SIGNAL_DIM, SIGNAL_POPULATIONS, SIGNAL_KS, SIGNAL_PAIRS = 400, (16, 64), (1, 2, 4, 8), 4
SHAPING_TARGETS = ("gridworld-evil", "gridworld-airl")
THRESHOLD, SHAPING_POINTS, SHAPING_STEP = 0.9, 10, 512
JUDGE_UPDATES = 100


def _judged(rng: np.random.Generator, level: float) -> dict:
    value = float(np.clip(level + rng.normal(0, 0.05), -0.2, 1.1))
    return {"return": 0.1 + 0.9 * value, "normalized_return": value, "cross_entropy": 1.2 - value, "episodes": 64}


def _curves(rng: np.random.Generator, level: float) -> str:
    columns = [
        "seed",
        "step",
        "cross_entropy",
        "heldout_cross_entropy",
        "true_return",
        "env_steps",
        "mean_fitness",
        "fitness_min",
        "fitness_max",
        "fitness_std",
        "true_fitness",
        "null_fitness",
        "true_heldout_ce",
        "null_heldout_ce",
        "mean_true_return",
        "true_reward_return",
        "k",
        "l1_after",
        "inner_updates",
    ]
    lines = [",".join(columns)]
    for s in SEEDS:
        for g in range(1, GENERATIONS + 1):
            ce = 1.3 - 0.5 * level * g / GENERATIONS + rng.normal(0, 0.02)
            null, true = 1.35 + rng.normal(0, 0.01), 0.6 + rng.normal(0, 0.01)
            spread = 0.1 / g
            values = [
                s,
                g,
                ce,
                ce + 0.05,
                0.1 * g,
                g * STEPS_PER_GENERATION,
                ce,
                ce - spread,
                ce + spread,
                spread,
                true,
                null,
                true + 0.05,
                null + 0.05,
                0.1 * g,
                0.9,
                1 + g // 2,
                10.0,
                20 * g,
            ]
            lines.append(",".join(repr(float(v)) if isinstance(v, float) else str(v) for v in values))
    return "\n".join(lines) + "\n"


def ablate_metrics(rng: np.random.Generator, setting: str, with_val: bool = True) -> dict:
    group, changed, budget, planned, over, level = SETTINGS[setting]
    doc = {
        "setting": setting,
        "group": group,
        "roles": {**REFERENCE_ROLES, **changed},
        "reference_roles": REFERENCE_ROLES,
        "budget": budget,
        "overrides": [f"evil.gridworld.{setting}=1"] if setting != "reference" else [],
        "base": ["evil.gridworld.restarts.count=1"],
        "share": 0.5,
        "generations": GENERATIONS,
        "reference_generations": GENERATIONS,
        "planned_updates": planned,
        "diagnostic_updates": 3 * GENERATIONS * 5,
        "reference_updates": 1200,
        "over_budget": over,
        "judge_updates": JUDGE_UPDATES,
    }
    for s in SEEDS:
        block = {"train": _judged(rng, level + 0.1), "test": _judged(rng, level)}
        if with_val:
            block["val"] = _judged(rng, level + 0.05)
        block.update(
            env_steps=GENERATIONS * STEPS_PER_GENERATION,
            inner_updates=160,
            wall_s=12.5,
            final_mean_fitness=0.9,
            final_true_fitness=0.6,
            final_null_fitness=1.35,
        )
        doc[f"seed{s}"] = block
    return doc


def signal_metrics(rng: np.random.Generator) -> tuple[dict, str]:
    cells, lines = [], ["population,k,pair,cosine,norm_a,norm_b"]
    for n in SIGNAL_POPULATIONS:
        for k in SIGNAL_KS:
            cos = np.clip(0.6 / k * math.sqrt(n / 16) + rng.normal(0, 0.05, SIGNAL_PAIRS), -1, 1)
            norms = rng.uniform(1, 2, (SIGNAL_PAIRS, 2))
            lines += [
                f"{n},{k},{p},{float(cos[p])!r},{float(norms[p, 0])!r},{float(norms[p, 1])!r}"
                for p in range(SIGNAL_PAIRS)
            ]
            cells.append(
                {
                    "population": n,
                    "k": k,
                    "pairs": SIGNAL_PAIRS,
                    "cosine_mean": float(cos.mean()),
                    "cosine_sd": float(cos.std(ddof=1)),
                    "cosine_se": float(cos.std(ddof=1) / math.sqrt(SIGNAL_PAIRS)),
                    "norm_mean": float(norms.mean()),
                    "norm_sd": float(norms.std()),
                }
            )
    doc = {
        "env": "gridworld",
        "dim": SIGNAL_DIM,
        "sigma": 0.05,
        "chance_cosine_sd": 1 / math.sqrt(SIGNAL_DIM),
        "init_key": 0,
        "cells": cells,
    }
    return doc, "\n".join(lines) + "\n"


def _steps_to(curve: np.ndarray, steps: np.ndarray) -> float:
    reached = np.flatnonzero(curve >= THRESHOLD)
    return float(steps[reached[0]]) if reached.size else math.nan


def shaping_results(rng: np.random.Generator) -> tuple[dict, str]:
    steps = SHAPING_STEP * np.arange(1, SHAPING_POINTS + 1)
    doc = {
        "threshold": THRESHOLD,
        "generations": 6,
        "population": 8,
        "num_updates": 100,
        "every": 10,
        "measure": "reward",
        "judge_seeds": 2,
        "curve_env_steps": int(steps[-1]),
    }
    lines = ["seed,dynamics,shaping,env_steps,normalized_return"]
    for s in SEEDS:
        entry = {}
        for dyn in ("train", "test"):
            curves = {}
            for shaping, speed in (("none", 0.3), ("evolved", 0.5 if s != 2 else 0.15)):
                curves[shaping] = np.clip(1 - np.exp(-speed * np.arange(1, SHAPING_POINTS + 1)), 0, 1)
                curves[shaping] += rng.normal(0, 0.01, SHAPING_POINTS)
                lines += [f"{s},{dyn},{shaping},{n},{float(v)!r}" for n, v in zip(steps, curves[shaping], strict=True)]
            u, sh = _steps_to(curves["none"], steps), _steps_to(curves["evolved"], steps)
            entry[dyn] = {
                "steps_unshaped": None if math.isnan(u) else u,
                "steps_shaped": None if math.isnan(sh) else sh,
                "ratio": None if math.isnan(u) or math.isnan(sh) else sh / u,
                "final_unshaped": float(curves["none"][-1]),
                "final_shaped": float(curves["evolved"][-1]),
                "steps_per_agent_unshaped": [u, u],
            }
        entry["search"] = {"mean_area": [float(3 - 0.1 * g) for g in range(6)], "fitness_std": [0.2] * 6}
        entry["judge_reward_factor"] = 1.0
        entry["wall_s"] = 30.0
        doc[f"seed{s}"] = entry
    return json.loads(json.dumps(doc).replace("NaN", "null")), "\n".join(lines) + "\n"


def write_ablate_results(root: Path, seed: int = 0, with_val: bool = True) -> Path:
    """results/ablate/<setting>/{metrics.json, curves.csv} for every setting of ``SETTINGS``,
    ablate_signal/gridworld/{metrics.json, signal.csv} and shaping/<target>/{metrics.json, curves.csv}."""
    rng = np.random.default_rng(3000 + seed)
    for setting, spec in SETTINGS.items():
        folder = root / "ablate" / setting
        folder.mkdir(parents=True, exist_ok=True)
        (folder / "metrics.json").write_text(json.dumps(ablate_metrics(rng, setting, with_val), indent=1))
        (folder / "curves.csv").write_text(_curves(rng, spec[-1]))
    folder = root / "ablate_signal" / "gridworld"
    folder.mkdir(parents=True, exist_ok=True)
    doc, csv = signal_metrics(rng)
    (folder / "metrics.json").write_text(json.dumps(doc, indent=1))
    (folder / "signal.csv").write_text(csv)
    for target in SHAPING_TARGETS:
        folder = root / "shaping" / target
        folder.mkdir(parents=True, exist_ok=True)
        doc, csv = shaping_results(rng)
        (folder / "metrics.json").write_text(json.dumps(doc, indent=1))
        (folder / "curves.csv").write_text(csv)
    return root
