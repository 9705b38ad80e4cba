"""The ablation claims (issue 16, paper Fig. 4 and Appendix D.3), judged from results/ablate/<setting>/.

The rules, the same for every claim:
  * a setting's role is what its effective config is (`metrics.json`'s `roles`, `evil.ablations.roles`);
  * where a role has several settings (two L1 weights, two growth rates, two W), the one with the highest mean
    VALIDATION normalised return is the role's; test numbers are only compared, never chosen on;
  * "beats" means the mean difference over seeds is above its Welch standard error; the evidence gives both;
  * an "equal budget" comparison where one side could not be held to the budget (`over_budget`) says so.

`ev` is a `pipeline.claims.Evidence` (only `.results` and `.metrics(stage, target)` are read).
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from evil.contract import FAILS, HOLDS, NOT_RUN
from evil.io import FileFormatError, load_json
from pipeline.claim_kit import mean_se, welch

STAGE = "ablate"
CONVERGED = 0.9  # "converged": the ES mean's agent reaches this share of the reference's final train return
FINAL_WINDOW = 5  # generations averaged for a run's final value


def settings(results: Path) -> dict[str, dict]:
    """Every ablation setting that has run: {name: its metrics.json}."""
    out = {}
    for path in sorted((results / STAGE).glob("*/metrics.json")):
        try:
            doc = load_json(path)
        except FileFormatError:
            continue
        if isinstance(doc, dict) and "roles" in doc:
            out[path.parent.name] = doc
    return out


def per_seed(doc: dict, dynamics: str, key: str = "normalized_return") -> np.ndarray:
    seeds = sorted(k for k in doc if k.startswith("seed"))
    return np.array([doc[s][dynamics][key] if doc[s][dynamics][key] is not None else np.nan for s in seeds], float)


def _members(found: dict, group: str, role: str) -> list[str]:
    """Settings of `group` (and the reference, which belongs to every group) whose role in `group` is `role`."""
    names = [n for n, d in found.items() if d["group"] in (group, "reference") and d["roles"][group] == role]
    return sorted(names)


def chosen(found: dict, names: list[str]) -> str:
    """Of settings sharing a role, the one with the highest mean validation normalised return."""
    return max(names, key=lambda n: mean_se(per_seed(found[n], "val"))[0])


def _fmt(found: dict, name: str, dynamics: str = "test") -> str:
    m, se = mean_se(per_seed(found[name], dynamics))
    return f"{name} {m:.3f} ± {se:.3f}"


def _compare(group: str, winner: str, loser: str, verb: str):
    """Claim: role `winner` beats role `loser` in `group` on test normalised return."""

    def judge(ev):
        found = settings(ev.results)
        a, b = _members(found, group, winner), _members(found, group, loser)
        if not a or not b:
            return NOT_RUN, f"no {STAGE} settings with {group} '{winner}' and '{loser}': run `dvc repro {STAGE}`"
        wa, wb = chosen(found, a), chosen(found, b)
        diff, se = welch(per_seed(found[wa], "test"), per_seed(found[wb], "test"))
        vals = lambda names: ", ".join(_fmt(found, n, "val") for n in names)
        chosen_on = f"{winner}: {vals(a)}; {loser}: {vals(b)}"
        text = (
            f"test normalised return (mean ± se over seeds): {_fmt(found, wa)} vs {_fmt(found, wb)}; difference "
            f"{diff:.3f} ± {se:.3f} (Welch). Chosen on validation: {chosen_on}"
        )
        for name in (wa, wb):
            d = found[name]
            text += f". {name}: {d['generations']} generations, {d['planned_updates']} PPO updates"
            if d.get("budget") == "equal":
                text += f" (budget: the reference's {d['reference_updates']}"
                text += ", OVER it: one generation already costs more)" if d.get("over_budget") else ")"
        return (HOLDS if diff > se else FAILS), f"{winner} {verb} {loser}: {text}"

    return judge


def curve(results: Path, name: str) -> dict[str, dict[str, np.ndarray]]:
    """results/ablate/<name>/curves.csv by seed: {seed: {column: values}}."""
    with open(results / STAGE / name / "curves.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    out: dict[str, dict[str, list]] = {}
    for row in rows:
        seed = out.setdefault(row["seed"], {})
        for k, v in row.items():
            seed.setdefault(k, []).append(float(v) if v not in ("", "nan") else np.nan)
    return {s: {k: np.asarray(v) for k, v in cols.items()} for s, cols in out.items()}


def steps_to_converge(results: Path, name: str, target: float) -> np.ndarray:
    """Per seed, the env steps at which the ES mean's agent's train return first reaches `target` (censored at the
    run's total env steps when it never does: an under-estimate for that seed)."""
    out = []
    for cols in curve(results, name).values():
        reached = np.flatnonzero(cols["true_return"] >= target)
        out.append(cols["env_steps"][reached[0]] if len(reached) else cols["env_steps"][-1])
    return np.asarray(out, float)


def final_return(results: Path, name: str) -> np.ndarray:
    return np.array([np.nanmean(c["true_return"][-FINAL_WINDOW:]) for c in curve(results, name).values()])


def _warm_start_faster(ev):
    found = settings(ev.results)
    every, pi0 = _members(found, "warm_start", "every_w"), _members(found, "warm_start", "pi0")
    if not every or not pi0:
        return NOT_RUN, f"no {STAGE} settings with warm starts every W and always pi0: run `dvc repro {STAGE}`"
    w, ref = chosen(found, every), chosen(found, pi0)
    final = final_return(ev.results, ref)
    target = CONVERGED * float(np.mean(final))
    sw, sr = steps_to_converge(ev.results, w, target), steps_to_converge(ev.results, ref, target)
    diff, se = welch(sr, sw)
    (mw, ew), (mr, er) = mean_se(sw), mean_se(sr)
    spread = {n: float(np.std(final_return(ev.results, n), ddof=1)) for n in (w, ref)}
    text = (
        f"env steps until the ES mean's agent reaches {CONVERGED} x {ref}'s final train return ({target:.3f}; "
        f"censored at the run's end): {w} {mw:.3g} ± {ew:.3g} vs {ref} {mr:.3g} ± {er:.3g}, saving {diff:.3g} ± "
        f"{se:.3g} (Welch). Stability, sd over seeds of the final train return: {w} {spread[w]:.3f}, {ref} "
        f"{spread[ref]:.3f}. W chosen on validation: {', '.join(_fmt(found, n, 'val') for n in every)}"
    )
    return (HOLDS if diff > se else FAILS), text


ABLATE_CLAIMS = [
    (
        "ablate-distill-beats-l1",
        "Ablation (Gridworld, cpu scale): L1 distillation after every ES step beats an L1 term in the fitness (no "
        "distillation) on test normalised return (L1 weight chosen on validation; beats = difference > its se).",
        _compare("regulariser", "distill", "l1", "beats"),
    ),
    (
        "ablate-growing-beats-full",
        "Ablation: a growing inner loop beats full training (every member trained as long as the judge trains) at "
        "equal environment-step budget, on test normalised return (growth rate chosen on validation).",
        _compare("schedule", "growing", "full", "beats"),
    ),
    (
        "ablate-warm-start-faster",
        "Ablation: warm-starting pi0 every W generations converges faster than always starting from pi0 (env steps "
        "until the ES mean's agent reaches 0.9 x the always-pi0 run's final train return; W chosen on validation).",
        _warm_start_faster,
    ),
]
