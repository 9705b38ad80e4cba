"""Synthetic TEST DATA for the Transfer-over-families page: the dynamics-family files of issue 19
(/work/scratch/fam/FORMAT.md, read by app/family_files.py and app.data.load_family).

Nothing here is a result. Per env a val and a test family of 16 seeded members; every learner (EvIL, BC, AIRL) is
judged with 3 seeds and the true-reward judge with seed 0. Normalised returns fall with how far a member lies from
the train dynamics, BC's fastest; on the gridworld test family EvIL fails outright in the members ``EVIL_WORST``
(so a test knows its 4 worst members). Gridworld layouts are random walls at the member's density, kept connected;
paths go start -> goal 1 -> goal 2 by breadth-first search when the episode succeeds, else wander.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from synthetic_results import GRID, _grid_path

MEMBERS = 16
LEARNERS = ("evil", "bc", "airl")
LEARNER_SEEDS = (0, 1, 2)
JUDGE = "true_reward"
STEPS = 24
# env -> (param, reference, low, high): reacher's torque scale is spread in log space around the train value 1
FAMILY_ENVS = {
    "gridworld": ("wall_density", "oracle", 0.05, 0.45),
    "reacher": ("torque_scale", "true_reward", 0.3, 3.0),
}
# (normalised return at the train dynamics, loss at the family's far end) per method
QUALITY = {"evil": (0.85, 0.2), "bc": (0.6, 0.5), "airl": (0.75, 0.35), JUDGE: (0.97, 0.05)}
EVIL_WORST = (2, 5, 9, 13)  # gridworld test members where EvIL fails (0.8 lower than anywhere else)


def _difficulty(env: str, value: float) -> float:
    _, _, low, high = FAMILY_ENVS[env]
    if env == "reacher":
        return abs(np.log(value)) / np.log(high)
    return (value - low) / (high - low)


def _walls(rng: np.random.Generator, density: float) -> tuple[np.ndarray, list[tuple]]:
    """Random walls at ``density`` with three free cells (start, goal 1, goal 2) joined by paths."""
    while True:
        walls = rng.uniform(size=(GRID, GRID)) < density
        free = [tuple(int(v) for v in c) for c in np.argwhere(~walls)]
        if len(free) < 3:
            continue
        cells = [free[i] for i in rng.choice(len(free), size=3, replace=False)]
        try:
            _grid_path(walls, cells[0], cells[1])
            _grid_path(walls, cells[1], cells[2])
        except KeyError:  # _grid_path found no way through
            continue
        return walls, cells


def _episode(rng: np.random.Generator, walls: np.ndarray, cells: list[tuple], success: bool) -> np.ndarray:
    agent = np.full((STEPS, 2), -1, dtype=np.int32)
    if success:
        path = _grid_path(walls, cells[0], cells[1]) + _grid_path(walls, cells[1], cells[2])[1:]
    else:
        path = [cells[0]]
        for _ in range(STEPS - 1):
            r, c = path[-1]
            moves = [(r + dr, c + dc) for dr, dc in ((1, 0), (-1, 0), (0, 1), (0, -1))]
            moves = [m for m in moves if 0 <= m[0] < GRID and 0 <= m[1] < GRID and not walls[m]] or [(r, c)]
            path.append(moves[rng.integers(len(moves))])
    path = path[:STEPS]
    agent[: len(path)] = path
    return agent


def _members(rng: np.random.Generator, env: str, family: str) -> tuple[list[dict], list]:
    param, _, low, high = FAMILY_ENVS[env]
    members, layouts = [], []
    for i in range(MEMBERS):
        value = float(np.exp(rng.uniform(np.log(low), np.log(high))) if env == "reacher" else rng.uniform(low, high))
        d = _difficulty(env, value)
        member = {"member": i, "seed": (1000 if family == "val" else 2000) + i, "value": value}
        if env == "gridworld":
            walls, cells = _walls(rng, value)
            layouts.append((walls, cells))
            member["params"] = {"walls": ["".join("#" if w else "." for w in row) for row in walls]}
            judge = 0.95 - 0.1 * d
            member |= {"random_return": 0.05 + 0.1 * (1 - d), "oracle_return": 1.0, "true_reward_return": judge}
            member["reference_return"] = 1.0
        else:
            member["params"] = {"torque_scale": value}
            judge = -4.0 - 3.0 * d
            member |= {"random_return": -40.0, "oracle_return": None, "true_reward_return": judge}
            member["reference_return"] = judge
        members.append(member)
    return members, layouts


def _score(rng: np.random.Generator, env: str, family: str, method: str, member: dict) -> float:
    if env == "reacher" and method == JUDGE:
        return 1.0  # the judge is reacher's reference
    start, loss = QUALITY[method]
    score = start - loss * _difficulty(env, member["value"]) + rng.normal(0.0, 0.04)
    if env == "gridworld" and family == "test" and method == "evil" and member["member"] in EVIL_WORST:
        score -= 0.8
    return float(score)


def _row(env: str, family: str, method: str, seed: int, member: dict, normalized: float) -> dict:
    random, reference = member["random_return"], member["reference_return"]
    return {
        "stage": "family" if method == JUDGE else "transfer_family", "env": env, "method": method,
        "family": family, "member": member["member"], "seed": seed, "param": FAMILY_ENVS[env][0],
        "value": member["value"], "normalized_return": normalized,
        "return": random + normalized * (reference - random), "reference_return": reference,
        "random_return": random,
    }  # fmt: skip


def _claim(env: str, rows: list[dict]) -> dict:
    medians = {}
    for method in (*LEARNERS, JUDGE):
        scores = [r["normalized_return"] for r in rows if r["method"] == method and r["family"] == "test"]
        medians[method] = float(np.median(scores))
    holds = medians["evil"] > medians["bc"] and medians["evil"] >= medians["airl"]
    return {
        "id": f"family-{env}",
        "text": f"EvIL's median normalised return over the test family is above BC's and not below AIRL's ({env})",
        "verdict": "holds" if holds else "does not hold",
        "evidence": ", ".join(f"{m} median {v:.3f}" for m, v in medians.items()),
    }


def _save_paths(file: Path, episodes: dict[str, np.ndarray]) -> None:
    file.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(file, **episodes)


def write_family_results(
    root: Path, seed: int = 0, envs: tuple[str, ...] = tuple(FAMILY_ENVS), with_claims: bool = True
) -> Path:
    """Add the family files to ``root``: ``family`` rows in summary.json and (with_claims) the family claims in
    claims.json (both created if absent), ``family/<env>/members.json``, and for gridworld
    ``family/gridworld/paths.npz`` (the judge, seed 0) and ``transfer_family/gridworld-<method>/paths.npz``."""
    rng = np.random.default_rng(3000 + seed)
    root.mkdir(parents=True, exist_ok=True)
    rows, claims = [], []
    paths = {method: {} for method in (*LEARNERS, JUDGE)}
    for env in envs:
        param, reference, _, _ = FAMILY_ENVS[env]
        doc = {"env": env, "param": param, "reference": reference,
               "judge": {"num_updates": 100, "seeds": 1, "episodes": 1000}}  # fmt: skip
        env_rows = []
        for family in ("val", "test"):
            members, layouts = _members(rng, env, family)
            doc[family] = members
            for method in (*LEARNERS, JUDGE):
                for s in (0,) if method == JUDGE else LEARNER_SEEDS:
                    scores = [_score(rng, env, family, method, m) for m in members]
                    env_rows += [_row(env, family, method, s, m, v) for m, v in zip(members, scores, strict=True)]
                    if env != "gridworld":
                        continue
                    agent = [_episode(rng, w, c, rng.uniform() < v) for (w, c), v in zip(layouts, scores, strict=True)]
                    paths[method][f"{family}_seed{s}_agent"] = np.stack(agent)
                    paths[method][f"{family}_seed{s}_goals"] = np.asarray([c[1:] for _, c in layouts], dtype=np.int32)
        folder = root / "family" / env
        folder.mkdir(parents=True, exist_ok=True)
        (folder / "members.json").write_text(json.dumps(doc, indent=1))
        rows += env_rows
        claims.append(_claim(env, env_rows))
    if "gridworld" in envs:
        _save_paths(root / "family" / "gridworld" / "paths.npz", paths[JUDGE])
        for method in LEARNERS:
            _save_paths(root / "transfer_family" / f"gridworld-{method}" / "paths.npz", paths[method])
    summary_file, claims_file = root / "summary.json", root / "claims.json"
    summary = json.loads(summary_file.read_text()) if summary_file.exists() else {"schema": 1, "rows": []}
    summary["family"] = rows
    summary_file.write_text(json.dumps(summary, indent=1))
    if not with_claims:
        return root
    claims_doc = json.loads(claims_file.read_text()) if claims_file.exists() else {"schema": 1, "claims": []}
    claims_doc["claims"] = [c for c in claims_doc["claims"] if not c["id"].startswith("family-")] + claims
    claims_file.write_text(json.dumps(claims_doc, indent=1))
    return root
