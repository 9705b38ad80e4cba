"""Synthetic TEST DATA for the Sweeps page: a minimal git + DVC project laid out like this repository
(``params.yaml`` with ``scale``, ``seeds`` and a swept knob; one stage writing the contract's per-seed rows to
``results/online/gridworld-evil/summary_rows.json`` and a DVC metrics file beside it, ``cache: false`` as in
``dvc.yaml``), with experiments made by the real ``dvc exp run``. Nothing here is a result: the "normalized
return" is a made-up function of sigma and the seed, so a test can recompute every point the page draws.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

GIT = ["git", "-c", "user.email=ci@example.invalid", "-c", "user.name=ci"]

PARAMS = """scale: smoke
seeds: [0, 1, 2]
evil:
  gridworld:
    sigma: 0.1
    population: 4
"""

STAGE = '''"""Write made-up contract rows from params.yaml (test data, not a result)."""
import json
from pathlib import Path

import yaml

params = yaml.safe_load(Path("params.yaml").read_text())
knob = params["evil"]["gridworld"]
out = Path("results/online/gridworld-evil")
out.mkdir(parents=True, exist_ok=True)
rows = []
for seed in params["seeds"]:
    for dynamics in ("train", "test"):
        value = knob["sigma"] * 2 + 0.01 * seed + (0.1 if dynamics == "train" else 0.0)
        rows.append({"stage": "online", "env": "gridworld", "method": "evil", "variant": "", "seed": seed,
                     "dynamics": dynamics, "normalized_return": value, "return": 10 * value,
                     "cross_entropy": 2.0 - value, "env_steps": 1000 * knob["population"], "wall_s": 1.0})
(out / "summary_rows.json").write_text(json.dumps({"schema": 1, "rows": rows}))
mean = sum(r["normalized_return"] for r in rows if r["dynamics"] == "test") / len(params["seeds"])
(out / "metrics.json").write_text(json.dumps({"test": {"normalized_return": mean}, "seeds": len(params["seeds"])}))
'''

DVC_YAML = """stages:
  online:
    cmd: python make_results.py
    deps: [make_results.py]
    params: [scale, seeds, evil.gridworld]
    outs:
      - results/online/gridworld-evil/summary_rows.json:
          cache: false
    metrics:
      - results/online/gridworld-evil/metrics.json:
          cache: false
"""


def sh(cmd: list[str], cwd: Path, timeout: float = 300) -> str:
    out = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=timeout)
    if out.returncode != 0:
        raise AssertionError(f"{' '.join(cmd)} failed ({out.returncode}):\n{out.stdout[-2000:]}\n{out.stderr[-2000:]}")
    return out.stdout


def dvc(*args: str) -> list[str]:
    # The dvc of this interpreter's environment (the one the dashboard imports).
    return [sys.executable, "-m", "dvc", *args]


def init_project(repo: Path) -> Path:
    """The project with one commit (the baseline), no experiments; its results not produced yet."""
    repo.mkdir(parents=True)
    (repo / "params.yaml").write_text(PARAMS)
    (repo / "make_results.py").write_text(STAGE)
    (repo / "dvc.yaml").write_text(DVC_YAML)
    sh(["git", "init", "-q"], repo)
    sh(dvc("init", "-q"), repo)
    sh(dvc("config", "core.analytics", "false"), repo)
    sh([*GIT, "add", "-A"], repo)
    sh([*GIT, "commit", "-qm", "baseline"], repo)
    return repo


def write_synthetic_sweep(repo: Path, sigmas: tuple[float, ...] = (0.03, 0.3)) -> Path:
    """The project with its results committed (as this repository commits them: the baseline has rows too) and one
    ``dvc exp run -S evil.gridworld.sigma=<s>`` experiment per sigma, named sigma-<s>."""
    init_project(repo)
    sh(dvc("repro", "-q"), repo)
    sh([*GIT, "add", "-A"], repo)
    sh([*GIT, "commit", "-qm", "results"], repo)
    for sigma in sigmas:
        sh(dvc("exp", "run", "-q", "-n", f"sigma-{sigma}", "-S", f"evil.gridworld.sigma={sigma}"), repo)
    return repo


def expected_value(sigma: float, seed: int, dynamics: str = "test") -> float:
    """The made-up normalized return the stage writes."""
    return sigma * 2 + 0.01 * seed + (0.1 if dynamics == "train" else 0.0)
