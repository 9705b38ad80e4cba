"""The shaping claim (issue 16 item 5; stage `shaping@gridworld-<method>`, results/shaping/<target>/metrics.json).

"Evolved shaping cuts the steps to 0.9": per seed, the ratio of the env steps fresh agents need to reach
`THRESHOLD` normalised true return with the evolved potential to those without it, in the TRAIN dynamics. The
claim holds iff the mean ratio over EvIL's seeds is at most `MAX_RATIO` (a cut of at least 25 %); AIRL's reward
and the test dynamics are reported beside it. A seed whose agents do not reach the threshold in both runs gets
the ratio `seed_ratio` states (`RULE`). Pure Python: `ev` is any object with `.metrics(stage, target)` (the
metrics.json dict, or None), e.g. `pipeline.claims.Evidence`.
"""

from __future__ import annotations

import math

from evil.contract import FAILS, HOLDS, NOT_RUN

CLAIM_ID = "shaping-cuts-steps"
TARGET, OTHERS = "gridworld-evil", ("gridworld-airl",)
MAX_RATIO = 0.75
NO_CUT = 2.0  # the ratio of a seed whose shaped agents never reach the threshold but whose unshaped agents do
RULE = (
    "per seed ratio = steps_shaped / steps_unshaped; only the shaped agents reach 0.9: steps_shaped / the curve's "
    f"budget (an upper bound: the unshaped agents needed more); only the unshaped reach it: {NO_CUT} (no cut); "
    "neither: the seed is left out"
)


def _number(x) -> float:
    return float(x) if isinstance(x, (int, float)) and not isinstance(x, bool) else math.nan


def seed_ratio(entry: dict, budget: float) -> float:
    """One seed's ratio in one dynamics by `RULE`; NaN when neither run reached the threshold."""
    shaped, unshaped = _number(entry.get("steps_shaped")), _number(entry.get("steps_unshaped"))
    if math.isfinite(shaped) and math.isfinite(unshaped) and unshaped > 0:
        return shaped / unshaped
    if math.isfinite(shaped):
        return shaped / budget if budget > 0 else math.nan
    if math.isfinite(unshaped):
        return NO_CUT
    return math.nan


def ratios(m: dict, dynamics: str) -> tuple[list[float], int]:
    """The seeds' ratios (by `RULE`) in `dynamics`, and how many seeds were left out (neither run reached 0.9)."""
    budget = _number(m.get("curve_env_steps"))
    out, left_out = [], 0
    for key in sorted(k for k in m if k.startswith("seed") and isinstance(m[k], dict)):
        r = seed_ratio(m[key].get(dynamics) or {}, budget)
        if math.isfinite(r):
            out.append(r)
        else:
            left_out += 1
    return out, left_out


def _describe(target: str, m: dict | None) -> tuple[float, str]:
    if m is None:
        return math.nan, f"{target}: not run (`dvc repro shaping@{target}`)"
    parts, train_mean = [], math.nan
    for dyn in ("train", "test"):
        rs, left_out = ratios(m, dyn)
        mean = sum(rs) / len(rs) if rs else math.nan
        train_mean = mean if dyn == "train" else train_mean
        seeds = ", ".join(f"{r:.2f}" for r in rs)
        parts.append(f"{dyn} mean ratio {mean:.3f} over {len(rs)} seeds ({seeds}; {left_out} left out)")
    return train_mean, f"{target}: " + "; ".join(parts)


def shaping_cuts_steps(ev) -> tuple[str, str]:
    m = ev.metrics("shaping", TARGET)
    if m is None:
        return NOT_RUN, f"results/shaping/{TARGET}/metrics.json is missing: run `dvc repro shaping@{TARGET}`"
    mean, text = _describe(TARGET, m)
    others = [_describe(t, ev.metrics("shaping", t))[1] for t in OTHERS]
    threshold = m.get("threshold", 0.9)
    evidence = (
        f"env steps to {threshold} normalised true return with / without the evolved shaping. {text}. "
        + " ".join(f"{o}." for o in others)
        + f" Holds iff EvIL's train mean ratio <= {MAX_RATIO}. Rule: {RULE}."
    )
    if not math.isfinite(mean):
        return (
            FAILS,
            f"no seed of {TARGET} reached {threshold} with or without shaping in the train dynamics. " + evidence,
        )
    return (HOLDS if mean <= MAX_RATIO else FAILS), evidence


SHAPING_CLAIMS = [
    (
        CLAIM_ID,
        "An evolved potential-based shaping term cuts the env steps a fresh agent needs to reach 0.9 normalised return "
        "on EvIL's recovered Gridworld reward, in the train dynamics, by at least 25 %",
        shaping_cuts_steps,
    )
]
