import os
import sys
from pathlib import Path

# One persistent XLA compilation cache for the whole suite and every process it starts (stage subprocesses, `dvc
# exp` runs, CLIs, both xdist workers): the repository's own `.jax_cache/` (git-ignored; `pipeline/__init__.py`
# uses it for the stages too). Most of the suite's time on a CPU is compiling; a program is keyed by its HLO,
# flags and jax version, so any change to the code compiles afresh and what runs is the same executable either
# way. A JAX_COMPILATION_CACHE_DIR of the caller's own wins (an empty folder measures a cold run).
_CALLER_FLAGS = "XLA_FLAGS" in os.environ  # a caller's own XLA_FLAGS win
os.environ.setdefault("JAX_COMPILATION_CACHE_DIR", str(Path(__file__).resolve().parent.parent / ".jax_cache"))
os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0.2")

import evil  # noqa: E402, F401, I001  (sets the safe XLA flags before jax is imported)
import pytest  # noqa: E402

# On top of evil/_xla.py's safe flags the suite compiles with LLVM at -O0 (the same HLO, less backend optimisation):
# on this 2-core CPU the suite mostly compiles small programs, and -O0 took tests/test_es.py from 132 to 105 s and
# tests/test_ppo.py + tests/test_airl.py from 166 to 146 s (cold cache, one process each). Every process the suite
# starts (stages, CLIs, `dvc exp` runs) inherits it; the pipeline itself compiles at the default level.
if not _CALLER_FLAGS:
    os.environ["XLA_FLAGS"] += " --xla_backend_optimization_level=0"

if "jax" in sys.modules:  # a plugin imported jax before the environment was set: it read its config already
    jax = sys.modules["jax"]
    jax.config.update("jax_compilation_cache_dir", os.environ["JAX_COMPILATION_CACHE_DIR"])
    jax.config.update(
        "jax_persistent_cache_min_compile_time_secs", float(os.environ["JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS"])
    )

# The files that take longest (pytest --durations=0 on the 2-core CPU, cold compilation cache), heaviest first:
# `--dist loadfile` keeps a file on one worker, and xdist's own order (most tests first) started the smoke pipeline
# last, alone, for minutes.
HEAVIEST_FIRST = (
    "tests/test_pipeline.py",
    "tests/app/test_app_sweeps.py",
    "tests/app/test_app_pages.py",
    "tests/test_es.py",
    "tests/test_ppo.py",
    "tests/test_stage_resume.py",
    "tests/test_transfer.py",
    "tests/test_recovery.py",
    "tests/test_airl.py",
    "tests/test_learned_env.py",
    "tests/test_sharding.py",
    "tests/test_pipeline_common.py",
    "tests/test_gravity.py",
    "tests/test_families.py",
    "tests/test_shaping.py",
    "tests/app/test_app_family.py",
    "tests/app/test_app_overview.py",
    "tests/app/test_app_provenance.py",
    "tests/browser/test_screenshot.py",
    "tests/test_bc.py",
    "tests/test_es_signal.py",
    "tests/test_shaping_stage.py",
    "tests/test_stage_faults.py",
    "tests/test_ppo_pieces.py",
)


def pytest_collection_modifyitems(config, items):
    rank = {name: i for i, name in enumerate(HEAVIEST_FIRST)}
    items.sort(key=lambda item: rank.get(item.nodeid.split("::")[0], len(rank)))  # stable: files stay whole


@pytest.fixture(scope="session")
def gridworld_oracle_demos():
    """`demos(spec, key, n)`: n trajectories of the BFS oracle on Gridworld `spec`'s train layout, one compiled
    rollout (shared by the BC and AIRL tests)."""
    import jax

    from evil import oracles
    from evil.demos import rollout

    def demos(spec, key, n):
        params = spec.train_params
        dist = jax.jit(oracles.bfs_distances)(params.walls)  # eager BFS dispatches op by op: ~10x slower

        def act(k, obs, state):
            return oracles.gridworld_oracle_action(state, params, k, dist)

        return jax.jit(lambda k: rollout(spec.env, params, act, k, n))(key)

    return demos
