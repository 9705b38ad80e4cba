"""Synthetic offline@<variant> files (issue 15) for the dashboard tests: curves.csv and rollouts.npz per variant."""

from __future__ import annotations

from pathlib import Path

import numpy as np

VARIANTS = ("2a", "2b", "2c", "2d", "2e", "2f", "bc")
SEEDS = (0, 1, 2)
ROLLOUTS, T = 4, 20


def _curves(rng: np.random.Generator, variant: str) -> str:
    if variant == "bc":
        lines = ["seed,step,train_loss"]
        lines += [f"{s},{e},{2.0 / e + rng.uniform(0, 0.05):.5f}" for s in SEEDS for e in range(1, 11)]
        return "\n".join(lines) + "\n"
    lines = ["seed,step,k,fitness_mean,mean_fitness,model_demo_mse"]
    for s in SEEDS:
        for g in range(1, 11):
            mse = f"{0.05 / g + rng.uniform(0, 0.01):.5f}" if variant in ("2a", "2b", "2c") else "nan"
            fit = 3.0 - 0.1 * g + rng.normal(0, 0.05)
            lines.append(f"{s},{g},10,{fit:.5f},{fit + 0.02:.5f},{mse}")
    return "\n".join(lines) + "\n"


def write_offline_results(root: Path, seed: int = 0) -> Path:
    rng = np.random.default_rng(2000 + seed)
    starts = rng.uniform(-0.9, 0.9, (ROLLOUTS, 2))
    steps = np.cumsum(np.full((ROLLOUTS, T, 2), 0.05), axis=1)
    real = np.concatenate([starts[:, None], starts[:, None] + steps], axis=1)
    real = np.concatenate([real, np.broadcast_to([0.75, 0.75], real.shape)], axis=-1).astype(np.float32)
    for variant in VARIANTS:
        folder = root / "offline" / variant
        folder.mkdir(parents=True, exist_ok=True)
        (folder / "curves.csv").write_text(_curves(rng, variant))
        has_model = variant not in ("2f", "bc")
        believed = np.stack([real + rng.normal(0, 0.05, real.shape) for _ in SEEDS]) if has_model else None
        np.savez(
            folder / "rollouts.npz",
            real=real,
            believed=(believed if has_model else np.zeros((0, *real.shape))).astype(np.float32),
            seeds=np.array(SEEDS if has_model else (), np.int32),
        )
    return root
