"""benchmarks/recovery_arena.py's copy: only the one default changes, and the copy's env really ends on the goal."""

import subprocess
import sys

from benchmark_script import load_benchmark

from evil.envs.registry import make_env

PROBE = "from evil.envs.registry import make_env; print(make_env('pointmass').train_params.terminate_on_goal)"


def test_the_terminate_copy_differs_from_the_checkout_in_the_one_default(tmp_path):
    arena = load_benchmark("recovery_arena")
    arena.copy_checkout(tmp_path, terminate=True)
    assert not (tmp_path / "results").exists() and not (tmp_path / "data").exists()
    for rel in ("params.yaml", "evil/envs/registry.py", "pipeline/underspecified.py"):
        assert (tmp_path / rel).read_bytes() == (arena.REPO / rel).read_bytes()
    assert arena.TERMINATE_LINE in (tmp_path / "evil/envs/pointmass.py").read_text()
    # The copy's own modules are the ones its stages import (the checkout may be installed editable) ...
    out = subprocess.run(
        [sys.executable, "-c", PROBE], cwd=tmp_path, env={"PYTHONPATH": str(tmp_path)}, capture_output=True, text=True
    )
    assert out.returncode == 0 and out.stdout.split()[-1] == "True", out.stderr[-2000:]
    # ... while the checkout's arena still re-draws the agent.
    assert not make_env("pointmass").train_params.terminate_on_goal
