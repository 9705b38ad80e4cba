"""The paper's claims, each judged from the pipeline's own results (`mean_se`: pipeline.claim_kit).

A claim is an id, a sentence, and a judge: `judge(ev) -> (verdict, evidence)` with verdict "holds",
"does not hold" or "not run" (when the stages that produce its evidence have not run). Issues that produce
evidence add their claims to `CLAIMS`.
"""

from __future__ import annotations

import csv
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from evil.contract import FAILS, HOLDS, NOT_RUN
from evil.io import FileFormatError, load_json
from pipeline.claim_kit import mean_se
from pipeline.claims_ablate import ABLATE_CLAIMS
from pipeline.claims_shaping import SHAPING_CLAIMS


@dataclass
class Evidence:
    """What judges read: every summary row, and per-stage metrics files by (stage, target)."""

    rows: list[dict]
    results: Path
    family: list[dict] = field(default_factory=list)  # the family rows (stages family, transfer_family)

    def metrics(self, stage: str, target: str) -> dict | None:
        try:
            return load_json(self.results / stage / target / "metrics.json")
        except FileFormatError:
            return None

    def values(self, key: str, **match) -> np.ndarray:
        vals = [r.get(key) for r in self.rows if all(r.get(k) == v for k, v in match.items())]
        return np.array([np.nan if v is None else v for v in vals], dtype=float)


@dataclass(frozen=True)
class Claim:
    id: str
    text: str
    judge: Callable[[Evidence], tuple[str, str]]


def _expert_vs_oracle(env: str, min_return: float, max_steps: float | None):
    def judge(ev: Evidence):
        m = ev.metrics("experts", env)
        if m is None:
            return NOT_RUN, f"results/experts/{env}/metrics.json is missing: run `dvc repro experts@{env}`"
        ok, parts = True, []
        for dyn in ("train", "val", "test"):
            if dyn not in m:
                ok = False
                parts.append(f"{dyn}: no expert recorded")
                continue
            d = m[dyn]
            r = d["return_over_oracle"]
            ok &= r >= min_return
            part = f"{dyn}: return {d['expert_return']:.3f} vs oracle {d['oracle_return']:.3f} (x{r:.3f})"
            if max_steps is not None:
                s = d["steps_over_oracle"]
                ok &= s <= max_steps
                part += f", steps {d['expert_steps']:.2f} vs {d['oracle_steps']:.2f} (x{s:.3f})"
            parts.append(part)
        return (HOLDS if ok else FAILS), "; ".join(parts) + f" (seed {m.get('seed')})"

    return judge


def _reacher_expert(ev: Evidence):
    m = ev.metrics("experts", "reacher")
    if m is None:
        return NOT_RUN, "results/experts/reacher/metrics.json is missing: run `dvc repro experts@reacher`"
    ok, parts = True, []
    for dyn in ("train", "test"):
        d = m[dyn]
        ratio = d["expert_return"] / max(d["random_return"], 1e-8)
        ok &= ratio >= 3.0
        part = f"{dyn}: expert {d['expert_return']:.1f} vs random {d['random_return']:.1f} (x{ratio:.2f})"
        if "longer_run_return" in d:
            gap = abs(d["longer_run_return"] - d["expert_return"]) / abs(d["longer_run_return"])
            ok &= gap <= 0.10
            part += f", a 2x longer PPO run: {d['longer_run_return']:.1f} (gap {100 * gap:.1f}%)"
        else:
            ok = False
            part += ", no 2x-longer run recorded"
        parts.append(part)
    return (HOLDS if ok else FAILS), "; ".join(parts)


def _gridworld_demos(ev: Evidence):
    m = ev.metrics("experts", "gridworld")
    if m is None:
        return NOT_RUN, "results/experts/gridworld/metrics.json is missing: run `dvc repro experts@gridworld`"
    fr = {d: m[d]["optimal_action_fraction"] for d in ("train", "val", "test") if d in m}
    ent = {d: m[d]["policy_entropy"] for d in fr}
    ok = len(fr) == 3 and all(v >= 0.95 for v in fr.values())
    text = "; ".join(f"{d}: {100 * fr[d]:.1f}% BFS-optimal, mean policy entropy {ent[d]:.3f} nats" for d in fr)
    return (HOLDS if ok else FAILS), text


CLAIMS: list[Claim] = [
    Claim(
        "experts-gridworld-near-optimal",
        "Gridworld PPO experts reach >= 0.97x the BFS oracle's return with <= 1.1x its steps, on the train "
        "(open), validation and test (walls) layouts, over fresh episodes.",
        _expert_vs_oracle("gridworld", 0.97, 1.1),
    ),
    Claim(
        "experts-gridworld-demos-optimal",
        "At least 95% of Gridworld demonstration actions are BFS-optimal (the expert is soft-optimal: "
        "it spreads probability over equally short moves).",
        _gridworld_demos,
    ),
    Claim(
        "experts-pointmass-near-oracle",
        "Pointmass PPO experts reach >= 0.9x the straight-line/detour oracle's return, without and with the obstacle "
        "(test and validation obstacles).",
        _expert_vs_oracle("pointmass", 0.9, None),
    ),
    Claim(
        "experts-reacher",
        "The Reacher expert's return is >= 3x a random policy's and within 10% of a PPO run twice as long.",
        _reacher_expert,
    ),
]


def _stat(ev: Evidence, stage, env, method, dynamics, key="normalized_return"):
    vals = ev.values(key, stage=stage, env=env, method=method, dynamics=dynamics)
    mean, se = mean_se(vals)
    return mean, se, int(np.isfinite(vals).sum())


def _fmt(name, stat) -> str:
    mean, se, n = stat
    return f"{name} {mean:.3f} ± {se:.3f} (n={n})"


def _online_claim(env: str, dynamics: str, needs: tuple[str, ...], test):
    """A claim over methods' results on one env and dynamics: `test(ret, ce) -> bool`, each {method: (mean, se, n)}.
    Not run while any method in `needs` has no rows."""
    stage = "online" if dynamics == "train" else "transfer"

    def judge(ev: Evidence):
        ret = {m: _stat(ev, stage, env, m, dynamics) for m in ("evil", "bc", "airl")}
        ce = {m: _stat(ev, stage, env, m, dynamics, "cross_entropy") for m in ("evil", "bc", "airl")}
        missing = [m for m in needs if ret[m][2] == 0]
        if missing:
            return NOT_RUN, f"no {stage} results for {missing} on {env}: run `dvc repro {stage}`"
        ok = test(ret, ce)
        text = "normalised return: " + ", ".join(_fmt(m, ret[m]) for m in ret if ret[m][2])
        text += "; cross-entropy: " + ", ".join(_fmt(m, ce[m]) for m in ce if ce[m][2])
        return (HOLDS if ok else FAILS), f"{stage} ({dynamics} dynamics) {text}"

    return judge


def _grid_test_return(ret, ce):
    return ret["evil"][0] >= 0.6 and ret["evil"][0] >= ret["bc"][0] + 0.2 and ret["evil"][0] > ret["airl"][0]


def _grid_test_ce(ret, ce):
    return ce["evil"][0] < ce["airl"][0]


def _reacher_test_return(ret, ce):
    return ret["evil"][0] > ret["bc"][0] and ret["evil"][0] >= ret["airl"][0]


def _grid_train_return(ret, ce):
    return ret["evil"][0] >= 0.9


CLAIMS += [
    Claim(
        "online-gridworld-test-return",
        "Gridworld, test dynamics (walls): EvIL's normalised return is >= 0.6, at least 0.2 above BC's, and above "
        "AIRL's (fresh PPO agents trained on each recovered reward; BC's policy directly; mean over seeds).",
        _online_claim("gridworld", "test", ("evil", "bc", "airl"), _grid_test_return),
    ),
    Claim(
        "online-gridworld-test-ce",
        "Gridworld, test dynamics: EvIL's cross-entropy against the test expert is lower than AIRL's.",
        _online_claim("gridworld", "test", ("evil", "airl"), _grid_test_ce),
    ),
    Claim(
        "online-reacher-test-return",
        "Reacher, test dynamics (10x torque): EvIL's normalised return is higher than BC's and not lower than AIRL's.",
        _online_claim("reacher", "test", ("evil", "bc", "airl"), _reacher_test_return),
    ),
    Claim(
        "online-gridworld-train-return",
        "Gridworld, train dynamics: EvIL's normalised return is >= 0.9.",
        _online_claim("gridworld", "train", ("evil",), _grid_train_return),
    ),
]


def _fitness_signal(env: str, last: int = 5, ratio: float = 3.0):
    """Can the fitness tell rewards apart at the k the run reached? Over the last `last` generations of every
    seed: the null reward's (R = 0) fitness minus the true reward's must be >= `ratio` x the members' fitness
    standard deviation, and the true reward's fitness must beat every member's (rewards near the ES mean)."""

    def judge(ev: Evidence):
        path = ev.results / "online" / f"{env}-evil" / "curves.csv"
        try:
            with open(path, newline="") as f:
                rows = list(csv.DictReader(f))
        except OSError:
            return NOT_RUN, f"{path} is missing: run `dvc repro online@{env}-evil`"
        need = ("true_fitness", "null_fitness", "fitness_std", "fitness_min")
        if not rows or any(k not in rows[0] for k in need):
            return NOT_RUN, f"{path} has no {need} columns: rerun `dvc repro online@{env}-evil`"
        parts, ok = [], True
        for seed in sorted({r["seed"] for r in rows}, key=float):
            tail = [r for r in rows if r["seed"] == seed][-last:]
            col = {k: np.array([float(r[k]) for r in tail]) for k in (*need, "k")}
            gap, spread = float(np.mean(col["null_fitness"] - col["true_fitness"])), float(np.mean(col["fitness_std"]))
            beats = float(np.mean(col["fitness_min"] - col["true_fitness"]))
            ok &= gap >= ratio * spread and beats > 0
            parts.append(
                f"seed {int(float(seed))} (k={int(col['k'][-1])}): null - true {gap:.3f} vs members' std {spread:.3f} "
                f"(x{gap / max(spread, 1e-12):.1f}), best member - true {beats:.3f}"
            )
        return (HOLDS if ok else FAILS), f"last {last} generations: " + "; ".join(parts)

    return judge


CLAIMS += [
    Claim(
        "online-reacher-fitness-signal",
        "Reacher, at the inner-loop length EvIL reached: the true reward's fitness leads the null reward's (R = 0) "
        "by >= 3x the members' fitness spread (std) and beats every member's (mean over the last 5 generations, "
        "each seed).",
        _fitness_signal("reacher"),
    ),
]


# --- environment recovery (issue 14): underspecified Pointmass -----------------------------------------------
def _recovered(ev: Evidence, experiment: str):
    """(recovered.json, metrics.json) of underspecified@<experiment>, or None when the stage has not run."""
    try:
        doc = load_json(ev.results / "underspecified" / experiment / "recovered.json")
    except FileFormatError:
        return None
    m = ev.metrics("underspecified", experiment)
    return None if m is None else (doc, m)


def _not_run(experiment: str):
    return NOT_RUN, f"results/underspecified/{experiment}/ is missing: run `dvc repro underspecified@{experiment}`"


def _obstacle_recovered(ev: Evidence):
    got = _recovered(ev, "obstacle")
    if got is None:
        return _not_run("obstacle")
    doc, m = got
    seeds = [k for k in m if k.startswith("seed")]
    per = []
    for k in seeds:
        s, est = m[k], next(d["params"] for d in doc["seeds"] if f"seed{d['seed']}" == k)
        radius = est["obstacle_radius"]
        ok = s["centre_error"] <= 0.1 and radius["rel_error"] <= 0.25 and s["goal_error"] <= 0.1
        per.append(
            (ok, f"{k}: centre {s['centre_error']:.3f}, radius {radius['rel_error']:.0%}, goal {s['goal_error']:.3f}")
        )
    mean = doc["mean"]
    centre = lambda r, t: np.array([r * np.cos(t), r * np.sin(t)])
    c_err = float(
        np.linalg.norm(
            centre(mean["obstacle_r"]["estimate"], mean["obstacle_theta"]["estimate"])
            - centre(mean["obstacle_r"]["truth"], mean["obstacle_theta"]["truth"])
        )
    )
    r_rel = mean["obstacle_radius"]["abs_error"] / mean["obstacle_radius"]["truth"]
    g_err = float(np.hypot(mean["goal_x"]["abs_error"], mean["goal_y"]["abs_error"]))
    mean_ok = c_err <= 0.1 and r_rel <= 0.25 and g_err <= 0.1
    n_ok = sum(ok for ok, _ in per)
    verdict = HOLDS if mean_ok and n_ok >= min(2, len(per)) else FAILS
    text = f"mean over seeds: centre {c_err:.3f}, radius {r_rel:.0%}, goal {g_err:.3f}; {n_ok}/{len(per)} seeds pass; "
    return verdict, text + "; ".join(p for _, p in per)


def _no_obstacle_out_of_way(ev: Evidence):
    got = _recovered(ev, "no-obstacle")
    if got is None:
        return _not_run("no-obstacle")
    _, m = got
    per, ok = [], True
    for k in sorted(x for x in m if x.startswith("seed")):
        s = m[k]
        good = s["demo_positions_inside"] == 0 and (s["radius_over_init"] < 0.25 or s["centre_outside_visited"])
        ok &= good
        per.append(
            f"{k}: {s['demo_positions_inside']} demo positions inside, radius x{s['radius_over_init']:.2f} of its "
            f"initial one, centre {s['centre_min_demo_distance']:.3f} from the nearest demo position"
        )
    return (HOLDS if ok and per else FAILS), "; ".join(per)


def _underspecified_transfer(ev: Evidence):
    got = _recovered(ev, "obstacle")
    if got is None:
        return _not_run("obstacle")
    _, m = got
    vals = np.array([m[k]["transfer"]["normalized_return"] for k in m if k.startswith("seed")], float)
    mu, se = mean_se(vals)
    return (HOLDS if mu >= 0.8 else FAILS), f"normalised return {mu:.3f} ± {se:.3f} over {len(vals)} seeds"


CLAIMS += [
    Claim(
        "underspecified-obstacle-recovered",
        "Underspecified Pointmass, demos with the obstacle: the recovered obstacle centre lies within 0.1 of the "
        "truth, its radius within 25 % and the reward's goal within 0.1, for the mean over seeds and >= 2 of 3 seeds.",
        _obstacle_recovered,
    ),
    Claim(
        "underspecified-no-obstacle-out-of-way",
        "Underspecified Pointmass, demos without an obstacle: in every seed no expert demo position lies inside the "
        "recovered obstacle, and it shrank below a quarter of its initial radius or its centre left the visited "
        "region.",
        _no_obstacle_out_of_way,
    ),
    Claim(
        "underspecified-transfer",
        "Fresh PPO agents trained on the recovered Pointmass reward in an arena with another obstacle reach >= 0.8 "
        "normalised return (against that arena's own expert and a random policy).",
        _underspecified_transfer,
    ),
]


# --- environment recovery (issue 14): CartPole gravity -------------------------------------------------------
GRAVITY_TOLERANCE = 0.15  # the claim: the seeds' mean estimate within 15 % of the truth


def _gravity_recovered(ev: Evidence):
    path = ev.results / "gravity" / "cartpole" / "recovered.json"
    try:
        doc = load_json(path)
    except FileFormatError:
        return NOT_RUN, f"{path} is missing: run `dvc repro gravity@cartpole`"
    m = doc["mean"]["gravity"]
    rel = abs(m["estimate"] - m["truth"]) / abs(m["truth"])
    per_seed = ", ".join(f"{s['params']['gravity']['estimate']:.2f}" for s in doc["seeds"])
    text = (
        f"truth {m['truth']:.2f}, estimate {m['estimate']:.2f} ± {m['se']:.2f} (n={len(doc['seeds'])}; seeds: "
        f"{per_seed}; start {doc['seeds'][0]['params']['gravity']['init']:.2f}), relative error {100 * rel:.1f}% "
        f"(limit {100 * GRAVITY_TOLERANCE:.0f}%); learn_reward={doc.get('learn_reward')}, "
        f"model_weight={doc.get('model_weight')} (0: the cross-entropy alone)"
    )
    return (HOLDS if rel <= GRAVITY_TOLERANCE else FAILS), text


CLAIMS += [
    Claim(
        "gravity-cartpole-recovered",
        "CartPole with the simulator known except gravity: EvIL (genome = a gravity leaf, CartPole's own reward; "
        "fitness = cross-entropy on the demos + model_weight x the simulator's one-step error on the demos' "
        "transitions) recovers the demonstrations' gravity (recovery.cartpole.gravity), the seeds' mean within 15 %.",
        _gravity_recovered,
    ),
]


FAMILY_METHODS = ("evil", "bc", "airl")


def _family_spread(ev: Evidence, env: str, method: str, half: str) -> tuple[float, float, float, int]:
    """(median, q25, q75, members) over a family half's members of `method`'s normalised return, each member's
    value the mean over seeds."""
    per_member: dict[int, list[float]] = {}
    for r in ev.family:
        if (r["stage"], r["env"], r["method"], r["family"]) == ("transfer_family", env, method, half):
            per_member.setdefault(r["member"], []).append(
                np.nan if r["normalized_return"] is None else r["normalized_return"]
            )
    values = np.array([np.nanmean(v) for v in per_member.values()], float)
    values = values[np.isfinite(values)]
    if not len(values):
        return np.nan, np.nan, np.nan, 0
    q25, med, q75 = np.percentile(values, [25, 50, 75])
    return float(med), float(q25), float(q75), len(values)


def _family_claim(env: str):
    def judge(ev: Evidence):
        stats = {m: _family_spread(ev, env, m, "test") for m in FAMILY_METHODS}
        missing = [m for m in FAMILY_METHODS if stats[m][3] == 0]
        if missing:
            return NOT_RUN, f"no test-family results for {missing} on {env}: run `dvc repro transfer_family`"
        evil, bc, airl = (stats[m][0] for m in FAMILY_METHODS)
        ok = evil > bc and evil >= airl
        parts = [f"{m} {med:.3f} [IQR {q25:.3f}, {q75:.3f}] (n={n})" for m, (med, q25, q75, n) in stats.items()]
        val = {m: _family_spread(ev, env, m, "val")[0] for m in FAMILY_METHODS}
        return (HOLDS if ok else FAILS), (
            f"test family, median normalised return over members (each the mean over seeds): {', '.join(parts)}; "
            f"validation family medians: " + ", ".join(f"{m} {v:.3f}" for m, v in val.items())
        )

    return judge


CLAIMS += [
    Claim(
        f"family-{env}",
        f"{env.capitalize()}: over the test family of dynamics (families.{env}), EvIL's median normalised return is "
        "above BC's and not below AIRL's (each member normalised against its own reference and random policy).",
        _family_claim(env),
    )
    for env in ("gridworld", "reacher")
]


def _offline(ev: Evidence, variant: str) -> tuple[float, float, int, int]:
    """(mean, se, seeds with a finite value, rows) of an offline variant's normalised return ("bc": the baseline)."""
    match = {"method": "bc"} if variant == "bc" else {"method": "evil", "variant": variant}
    x = ev.values("normalized_return", stage="offline", **match)
    return (*mean_se(x), int(np.isfinite(x).sum()), len(x))


def _offline_claim(test, needs: tuple[str, ...]):
    def judge(ev: Evidence):
        stats = {v: _offline(ev, v) for v in needs}
        missing = [v for v in needs if stats[v][3] == 0]
        if missing:
            return NOT_RUN, f"no offline results for {missing}: run `dvc repro offline`"
        undefined = [v for v in needs if stats[v][2] == 0]
        if undefined:  # the set's expert scores what a random policy scores: no normalisation exists
            return NOT_RUN, f"offline normalised return undefined for {undefined} (expert no better than random)"
        ok = test({v: m for v, (m, _, _, _) in stats.items()})
        parts = [f"{v} {m:.3f} ± {se:.3f} (n={n})" for v, (m, se, n, _) in stats.items()]
        return (HOLDS if ok else FAILS), "normalised return in the true Pointmass: " + ", ".join(parts)

    return judge


OFFLINE_LEARNED = ("2a", "2b", "2c", "2d", "2e")
CLAIMS += [
    Claim(
        "offline-beats-bc",
        "Offline EvIL (every variant 2a-2e, learned environment, one expert trajectory) reaches a higher normalised "
        "return in the true Pointmass than behavioural cloning on the same trajectory.",
        _offline_claim(lambda m: all(m[v] > m["bc"] for v in OFFLINE_LEARNED), (*OFFLINE_LEARNED, "bc")),
    ),
    Claim(
        "offline-structure-helps",
        "Reward structure helps offline: 2a (reward a function of the agent-goal distance) above 2b (reward MLP).",
        _offline_claim(lambda m: m["2a"] > m["2b"], ("2a", "2b")),
    ),
    Claim(
        "offline-joint-slows",
        "A joint objective slows ES: 2c (+ the model's one-step error in the fitness) below 2b.",
        _offline_claim(lambda m: m["2c"] < m["2b"], ("2b", "2c")),
    ),
]


# Issue 16's claims live beside their stages' evidence (pipeline.claims_ablate, pipeline.claims_shaping).
CLAIMS += [Claim(*claim) for claim in ABLATE_CLAIMS + SHAPING_CLAIMS]


def judge_all(ev: Evidence) -> list[dict]:
    out = []
    for c in CLAIMS:
        verdict, evidence = c.judge(ev)
        out.append({"id": c.id, "text": c.text, "verdict": verdict, "evidence": evidence})
    return out
