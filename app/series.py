"""What each training-curve column of each method is, and helpers for honest curves: smoothing, and a caption
that counts the seeds present at each point. Pure: no Streamlit, no file I/O."""

from __future__ import annotations

import pandas as pd

# The native step of each method's curves.csv ("step" column).
NATIVE_STEP = {"evil": "generation", "bc": "epoch", "airl": "iteration"}
# What each method's `cross_entropy` column holds: not the same quantity across methods (pipeline/methods.py).
CE_MEANING = {
    "evil": "fitness: cross-entropy of the ES mean's k-step agent on the TRAINING demos",
    "bc": "validation loss: cross-entropy on held-out demos",
    "airl": "cross-entropy on the demos",
}
# Where a method also records its curve's agent on the held-out demos (a `heldout_cross_entropy` column).
HELDOUT_MEANING = {"evil": "the same agent's cross-entropy on held-out demos"}
CE_UNITS = (
    "Cross-entropy in nats per action, lower is better; discrete actions: ≥ 0 (a uniform policy scores log |A|); "
    "continuous actions: a Gaussian negative log-likelihood (a density), which can be negative. "
    "EvIL's solid curve is its search signal on the training demonstrations, its dashed one the same k-step agent "
    "on the held-out demonstrations; BC's is a held-out validation loss of a policy fitted to the actions directly: "
    "different agents, so each has its own chart; the judged cross-entropy of every method (a fresh agent trained "
    "to the judge's length) is on the Overview."
)


def smooth(stats: pd.DataFrame, window: int) -> pd.DataFrame:
    """A centred rolling mean of ``mean`` and ``se`` over ``window`` consecutive points (1: unchanged)."""
    if window <= 1 or stats.empty:
        return stats
    rolled = stats[["mean", "se"]].rolling(window, center=True, min_periods=1).mean()
    return stats.assign(mean=rolled["mean"], se=rolled["se"])


def seed_coverage(frame: pd.DataFrame, metric: str, step_name: str) -> str:
    """'3 seeds (0, 1, 2) at every generation' or, where some seeds stop early or miss points,
    '3 seeds (0, 1, 2); only 2 at 10 of 40 generations, from 31 (seed 2 stops at 30)'."""
    kept = frame[frame[metric].notna()]
    if kept.empty:
        return "no values"
    seeds = sorted(int(s) for s in kept["seed"].unique())
    names = f"{len(seeds)} seed{'s' if len(seeds) != 1 else ''} ({', '.join(map(str, seeds))})"
    per_step = kept.groupby("step")["seed"].nunique()
    if per_step.min() == len(seeds):
        return f"{names} at every {step_name}"
    fewer = per_step[per_step < len(seeds)]
    last = kept.groupby("seed")["step"].max()
    stops = [f"seed {s} stops at {int(last[s])}" for s in seeds if last[s] < per_step.index.max()]
    detail = f" ({', '.join(stops)})" if stops else ""
    low, high = int(fewer.min()), int(fewer.max())
    count = str(low) if low == high else f"{low}–{high}"
    first = int(fewer.index.min())
    return f"{names}; only {count} at {len(fewer)} of {len(per_step)} {step_name}s, from {first}{detail}"
