"""EvIL (OpenES around PPO) throughput: W1 side by side, W2 paper-shaped Gridworld, scaling, and a seed's profile.

Usage (run it as a file, from anywhere; it imports `ppo_throughput.py` beside it)::

    python benchmarks/es_throughput.py [--only W1|W2|scaling|profile ...] [--repeats 3] [--warmup 1] [--json out.json]
    python benchmarks/es_throughput.py --quick        # every workload shrunk: a smoke test of the script, not numbers

Every time is the median of ``--repeats`` timed calls after ``--warmup`` untimed ones. Generation programs are
compiled ahead (``Evil._generation_jit.lower(...).compile()``, as ``es_generation.py`` does), so no timed call
traces or compiles; the persistent compilation cache is switched off, so compile times are cold ones.

Sections (``--only`` takes any of them, repeated or comma-separated; default all):

* ``W1``: the side-by-side workload, a fixed shape (not tuned): gymnax ``CartPole-v1`` (``evil.envs`` cartpole,
  gravity 9.8), OpenES (Adam, antithetic) population 16, 10 inner PPO updates per member, 4 envs x 10 steps per
  update, 4 epochs x 4 minibatches, actor and critic MLPs 256x256 tanh (``evil.networks.ActorCritic`` has separate
  actor and critic MLPs; the script checks the parameter tree and says so), reward MLP 64x64 tanh of the state,
  cross-entropy fitness on 1000 expert (s, a) pairs, no diagnostics, no distillation. The pairs come from a
  hand-coded balancing rule on the true state (push right iff theta + 0.5 theta' + 0.01 x + 0.1 x' > 0; it holds the
  pole for the whole horizon), rolled out once with ``evil.demos.rollout`` before any timing: 10 trajectories x 100
  steps, every step valid. Figures: trace+lower and compile seconds (AOT), seconds per generation, env steps per
  second = population x updates x envs x steps / (s per generation). Then W1 again in each layout of
  ``LAYOUTS["W1"]`` (host CPU devices x members per vmapped step, ``evil.sharding``'s
  ``--xla_force_host_platform_device_count`` and ``EVIL_MEMBER_BATCH``), each in a fresh process, with the largest
  gap of its fitnesses to the first layout's after the same generations.
* ``W2``: paper-shaped Gridworld: ``params.yaml``'s paper profile of ``evil.gridworld`` (actor-critic 2x128 relu,
  reward 2x256 tanh) with population 32, 64 envs x 30 steps, 8 epochs x 4 minibatches, k = 1 and k = 4 inner updates
  (one compiled program: k is traced), no diagnostics, no distillation. Seconds per generation, its FLOPs counted
  as ``ppo_throughput.py`` counts them (XLA cost analysis of the generation traced with every ``lax.scan`` unrolled
  and the update ``fori_loop`` as a Python loop: F(k) = F(1) + (k - 1) (F(2) - F(1))), achieved FLOP/s, a f32
  1024x1024 matmul's FLOP/s (one product per device, on every device at once) timed back to back with it in every
  repeat, and utilisation = the median per-repeat ratio of the two; then the same in each of ``LAYOUTS["W2"]``.
  ``ppo_dense%``: the PPO actor-critic's analytic dense-layer FLOPs (population x
  ``ppo_throughput.dense_layer_flops``) as a share of the count, a cross-check (the rest is mostly the reward MLP).
* ``scaling`` (W1's shape): seconds per generation against population 8, 16, 32, 64, each population in a fresh
  subprocess that also reports its peak resident memory up to the end of compiling and, the peak reset after
  compiling (/proc/self/clear_refs), while running (VmHWM: ``ru_maxrss``'s peak, without the parent's resident size
  that a fork + exec child's ``ru_maxrss`` inherits); and against k = 1, 2, 4, 8 (one program: ``inner.max`` 8,
  ``k = 1 + generation``, the generation counter set to k - 1). numpy polyfit slopes and R^2 of each, and the slope
  of peak RSS against population (memory per member).
* ``profile``: where one cpu-scale ``online@gridworld-evil`` seed's time goes, from the library with params.yaml
  (cpu scale, ``evil.params.load_config``): the seed's generation schedule (every ES start to ``restarts.select_at``,
  then the kept one to ``generations``) and its k per generation; per-generation time of four compiled programs
  at the schedule's smallest and largest k (linear in k between): A = no diagnostics, no distillation (the
  population's vmapped training, fitness and ES ask/tell), B = A + diagnostics (the mean, true and null agents),
  C = B + distillation, D = the pipeline's own (C + every agent's cross-entropy on the held-out demos); the host
  runner (``evil.runner.train_evil``, checkpoints in a temporary directory) on a one-generation run, first call
  (compiling the chunk program) and steady, minus its two chunk calls
  (``Evil.run_chunk``) timed alone; the judge (``evil.transfer.train_on_reward`` with ``transfer.gridworld``, then
  ``evaluate_agents`` over ``evaluation.episodes``), first call and steady. Demonstrations: the experts stage's
  ``data/experts/gridworld/train_demos`` (and ``train_heldout``) if present, else a stand-in of the same size from
  the BFS oracle (``evil.oracles.gridworld_oracle_action``) -- the output says which (time does not depend on it).

``--quick`` shrinks every workload (tiny networks, populations, rollouts; params.yaml overrides for the profile) so
the script runs end to end in a few minutes on 2 cores; its numbers mean nothing, and the output says so.
"""

from __future__ import annotations

# isort: off
import evil  # noqa: F401  (sets the safe XLA flags before jax is imported)
# isort: on

import argparse
import contextlib
import dataclasses
import json
import math
import os
import platform
import re
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
from jax.flatten_util import ravel_pytree
from jax.sharding import Mesh, NamedSharding
from jax.sharding import PartitionSpec as P
from ppo_throughput import MATMUL_CALLS, MATMUL_N, _flops, _loops_outside_rng, dense_layer_flops, unrolled_loops

from evil import sharding
from evil.config import DistillConfig, EvilConfig, InnerLoopConfig, RewardNetConfig
from evil.demos import Demonstrations, load_demos, rollout
from evil.distill import distill
from evil.envs import make_env, make_env_from_config
from evil.es import make_evil
from evil.io import save_json
from evil.oracles import bfs_distances, gridworld_oracle_action
from evil.params import load_config
from evil.ppo import PPOConfig, init_agent
from evil.runner import train_evil
from evil.transfer import evaluate_agents, train_on_reward

ROOT = Path(__file__).resolve().parents[1]
SECTIONS = ("W1", "W2", "scaling", "profile")
CHILD_TAG = "@@es_throughput-child "
# W1's and W2's layouts on the hardware, (host devices, members per vmapped step; 0 = all at once): (1, 0) is how
# every stage runs. Both are evil.sharding's environment settings (how the members are laid out, not what they
# compute). The groups: the best of a sweep of each workload (benchmarks/NOTES.md, "Member batches").
LAYOUTS = {"W1": ((1, 0), (1, 2), (2, 0), (2, 2)), "W2": ((1, 0), (1, 8), (2, 0), (2, 8))}

# W1: the fixed side-by-side shape (do not tune). `quick` shrinks every number, for a smoke test only.
W1 = dict(
    population=16, updates=10, num_envs=4, num_steps=10, epochs=4, minibatches=4, hidden=256, reward=64, pairs=1000
)
W1_QUICK = dict(
    population=4, updates=2, num_envs=2, num_steps=4, epochs=1, minibatches=2, hidden=16, reward=8, pairs=100
)
W2 = dict(population=32, num_envs=64, num_steps=30, epochs=8, minibatches=4, reward_hidden=256, ks=(1, 4))
W2_QUICK = dict(population=4, num_envs=4, num_steps=5, epochs=2, minibatches=2, reward_hidden=16, ks=(1, 2), hidden=16)
POPULATIONS, POPULATIONS_QUICK = (8, 16, 32, 64), (2, 4, 6)
KS, KS_QUICK = (1, 2, 4, 8), (1, 2, 3)
# The profile's --quick: the cpu config made tiny through load_config's overrides (so it is still validated).
PROFILE_QUICK_OVERRIDES = [
    "evil.gridworld.population=4",
    "evil.gridworld.generations=3",
    "evil.gridworld.chunk=2",
    "evil.gridworld.inner.start=1",
    "evil.gridworld.inner.every=1",
    "evil.gridworld.inner.max=2",
    "evil.gridworld.restarts.select_at=2",
    "evil.gridworld.restarts.window=1",
    "evil.gridworld.distill.steps=2",
    "evil.gridworld.ppo.num_envs=4",
    "evil.gridworld.ppo.num_steps=8",
    "evil.gridworld.ppo.num_minibatches=2",
    "evil.gridworld.ppo.update_epochs=1",
    "evil.gridworld.ppo.hidden=16",
    "transfer.gridworld.num_updates=2",
    "transfer.gridworld.seeds=1",
    "transfer.gridworld.ppo.num_envs=4",
    "transfer.gridworld.ppo.num_steps=8",
    "transfer.gridworld.ppo.hidden=16",
    "evaluation.episodes=8",
    "experts.gridworld.demos=4",
    "experts.gridworld.heldout=4",
]


# ------------------------------------------------------------------------------------------------ helpers


def _median(xs) -> float:
    return float(statistics.median(xs))


def _sync_time(fn, *args):
    """(seconds, result) of one call, blocking until every output is ready."""
    t = time.perf_counter()
    out = jax.block_until_ready(fn(*args))
    return time.perf_counter() - t, out


def _fit(x, y) -> dict:
    """Least-squares line y = intercept + slope x (numpy polyfit) and its R^2."""
    x, y = np.asarray(x, np.float64), np.asarray(y, np.float64)
    slope, intercept = np.polyfit(x, y, 1)
    ss_res = float(((y - (intercept + slope * x)) ** 2).sum())
    ss_tot = float(((y - y.mean()) ** 2).sum())
    return dict(slope=float(slope), intercept=float(intercept), r2=1.0 - ss_res / ss_tot if ss_tot > 0 else 1.0)


def _proc_status_mib(field: str) -> float | None:
    """A memory line of /proc/self/status (VmHWM: peak resident, VmRSS: resident now) in MiB; None if absent."""
    try:
        with open("/proc/self/status") as fh:
            return next(int(ln.split()[1]) / 1024.0 for ln in fh if ln.startswith(field + ":"))
    except (OSError, StopIteration, ValueError):
        return None


def _peak_rss_mib() -> float:
    """This process's peak resident memory so far. VmHWM where there is one: `ru_maxrss` is the same peak, but in a
    process started by fork + exec it also keeps the forked copy's (the parent's) resident size from before the
    exec, so a child of a big parent would report the parent's size."""
    hwm = _proc_status_mib("VmHWM")
    return hwm if hwm is not None else resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _current_rss_mib() -> float | None:
    return _proc_status_mib("VmRSS")


def _reset_peak_rss() -> bool:
    """Reset the peak (VmHWM) to the current RSS (Linux >= 4.0: clear_refs 5), so a later
    `_peak_rss_mib()` is the peak since now. False where that is not possible."""
    try:
        with open("/proc/self/clear_refs", "w") as fh:
            fh.write("5")
        return True
    except OSError:
        return False


def _table(columns: list[tuple[str, str]], rows: list[dict]) -> None:
    """Print `rows` under `columns` = [(header, format)]; each row's cells in column order under key header."""
    cells = [[fmt.format(r[h]) if r.get(h) is not None else "-" for h, fmt in columns] for r in rows]
    widths = [max(len(h), *(len(c[i]) for c in cells)) for i, (h, _) in enumerate(columns)]
    # Text columns (the first one, and any whose values are all strings) left-aligned, numbers right-aligned.
    left = [i == 0 or all(isinstance(r.get(h), str) for r in rows) for i, (h, _) in enumerate(columns)]
    for vals in [[h for h, _ in columns], *cells]:
        print("  ".join(v.ljust(w) if lf else v.rjust(w) for v, w, lf in zip(vals, widths, left, strict=True)))


def _quick_tag(result: dict) -> str:
    return "  [--quick: shrunk, not this shape]" if result.get("quick") else ""


def _note(text: str) -> None:
    print(f"# {text}", flush=True)


class Generations:
    """One `Evil`'s generation program, compiled ahead of time; `run()` times one call and threads the state on.

    `run(generation=g)` first sets the generation counter to g, which picks the inner-loop length
    `inner_updates_at(g)` (a traced value: every k runs the same program)."""

    def __init__(self, ev, seed: int = 0):
        self.ev = ev
        self.key = jax.random.PRNGKey(seed + 1)
        self.state = jax.block_until_ready(ev.init(jax.random.PRNGKey(seed)))
        t = time.perf_counter()
        lowered = ev._generation_jit.lower(self.state, self.key, ev._data)
        self.lower_s = time.perf_counter() - t
        t = time.perf_counter()
        self.compiled = lowered.compile()
        self.compile_s = time.perf_counter() - t
        self.row = None

    def run(self, generation: int | None = None) -> float:
        state = self.state
        if generation is not None:
            state = state.replace(generation=jnp.asarray(generation, jnp.int32))
        dt, (self.state, self.row) = _sync_time(self.compiled, state, self.key, self.ev._data)
        return dt

    def times(self, repeats: int, warmup: int, generation: int | None = None) -> list[float]:
        for _ in range(warmup):
            self.run(generation)
        return [self.run(generation) for _ in range(repeats)]


@contextlib.contextmanager
def _members_all_at_once():
    """EVIL_MEMBER_BATCH unset while tracing inside (`evil.sharding` reads it then), restored after."""
    group = os.environ.pop(sharding.MEMBER_BATCH, None)
    try:
        yield
    finally:
        if group is not None:
            os.environ[sharding.MEMBER_BATCH] = group


def generation_flops(ev, state, key, k: int) -> dict:
    """FLOPs of one generation with k inner updates: `ppo_throughput`'s unrolled count (its module docstring),
    here of `Evil._step` (ask, vmapped PPO + fitness, tell) at 1 and 2 updates: F(k) = F(1) + (k - 1)(F(2) - F(1))."""
    counts = {}
    for trips in (1, 2):
        # Members in groups are the same arithmetic in a loop the count cannot unroll: count them all at once.
        with unrolled_loops(fori_trips=trips), _members_all_at_once():  # a fresh jit: no cached (rolled) trace
            lowered = jax.jit(lambda s, kk, d: ev._step(s, kk, d)).lower(state, key, ev._data)
        left = _loops_outside_rng(lowered.as_text())
        if left:
            raise RuntimeError(f"while loops left in the unrolled generation (in {left}): FLOPs would be undercounted")
        counts[trips] = _flops(lowered.cost_analysis())
    per_update = counts[2] - counts[1]
    return dict(fixed=counts[1] - per_update, per_update=per_update, total=counts[1] + (k - 1) * per_update)


def _actor_critic_layout(ppo: PPOConfig, spec) -> dict:
    """Whether `evil.networks.ActorCritic` (as PPO builds it) has separate actor and critic MLPs."""
    agent = init_agent(ppo, jax.random.PRNGKey(0), spec.obs_dim, spec.action_dim, spec.discrete)
    tops = agent.params["params"]
    layers = {name: [tuple(v["kernel"].shape) for v in tops[name].values()] for name in tops if name != "log_std"}
    separate = "actor" in tops and "critic" in tops  # two MLP modules; a shared torso would be a third one
    return dict(separate=bool(separate), modules=layers)


def _size(tree) -> int:
    return int(ravel_pytree(tree)[0].size)


# ------------------------------------------------------------------------------------------ demonstrations


def cartpole_demos(spec, pairs: int, horizon: int = 100) -> Demonstrations:
    """`pairs` expert (s, a) pairs on CartPole from a hand-coded balancing rule on the true state, as
    `pairs // horizon` full trajectories (every step valid). The rule holds the pole for the whole horizon."""
    horizon = min(horizon, pairs)
    if pairs % horizon:
        raise ValueError(f"pairs={pairs} must be a multiple of the horizon {horizon}")

    def act(key, obs, state):
        return (obs[2] + 0.5 * obs[3] + 0.01 * obs[0] + 0.1 * obs[1] > 0).astype(jnp.int32)

    episodes = pairs // horizon + 2  # spares, should an episode end early
    d = jax.jit(lambda k: rollout(spec.env, spec.train_params, act, k, episodes, horizon))(jax.random.PRNGKey(7))
    m = np.asarray(d.mask).reshape(-1)
    if m.sum() < pairs:
        raise RuntimeError(f"the balancing rule gave {int(m.sum())} valid CartPole steps, fewer than {pairs}")
    take = lambda x: np.asarray(x).reshape((-1,) + x.shape[2:])[m][:pairs].reshape((-1, horizon) + x.shape[2:])
    arrays = {k: take(getattr(d, k)) for k in ("obs", "actions", "next_obs", "rewards")}
    arrays["mask"] = np.ones(arrays["actions"].shape[:2], bool)
    return Demonstrations.create({"env": "cartpole", "source": "balancing heuristic"}, **arrays)


def gridworld_demos(cfg, spec) -> tuple[Demonstrations, Demonstrations, str]:
    """(train demos, held-out demos, where they came from): the experts stage's files, else BFS-oracle rollouts of
    the same count (experts.gridworld.demos / heldout) on the train layout."""
    base = ROOT / "data" / "experts" / "gridworld"
    if (base / "train_demos.npz").is_file() and (base / "train_heldout.npz").is_file():
        demos = load_demos(base / "train_demos", env="gridworld")
        heldout = load_demos(base / "train_heldout", env="gridworld")
        return demos, heldout, f"the experts stage's {base.relative_to(ROOT)}/train_{{demos,heldout}}"
    params = spec.train_params
    distances = bfs_distances(params.walls)
    act = lambda key, obs, state: gridworld_oracle_action(state, params, key, distances)
    ecfg = cfg.experts.gridworld
    run = lambda n, seed: jax.jit(lambda k: rollout(spec.env, params, act, k, n))(jax.random.PRNGKey(seed))
    source = (
        f"STAND-IN: no data/experts/gridworld/train_demos.npz here, so {ecfg.demos} + {ecfg.heldout} BFS-oracle "
        "trajectories (evil.oracles) on the train layout"
    )
    return run(ecfg.demos, 11), run(ecfg.heldout, 12), source


# ---------------------------------------------------------------------------------------------------- W1


def w1_config(shape: dict, population: int | None = None, inner: InnerLoopConfig | None = None) -> EvilConfig:
    k = shape["updates"]
    return EvilConfig(
        strategy="open_es",
        population=population or shape["population"],
        warm_start_every=0,
        inner=inner or InnerLoopConfig(start=k, every=1, fixed=k, max=k),
        distill=DistillConfig(enabled=False),
        reward=RewardNetConfig(hidden=shape["reward"], layers=2, activation="tanh", state_action=False),
        ppo=PPOConfig(
            num_envs=shape["num_envs"],
            num_steps=shape["num_steps"],
            update_epochs=shape["epochs"],
            num_minibatches=shape["minibatches"],
            hidden=shape["hidden"],
            layers=2,
            activation="tanh",
        ),
    )


def _w1_parts(shape: dict):
    spec = make_env("cartpole")
    t = time.perf_counter()
    demos = cartpole_demos(spec, shape["pairs"])
    return spec, demos, time.perf_counter() - t


def bench_w1(shape: dict, repeats: int, warmup: int) -> dict:
    spec, demos, demo_s = _w1_parts(shape)
    cfg = w1_config(shape)
    ev = make_evil(cfg, spec, demos, diagnostics=False)
    gens = Generations(ev)
    times = gens.times(repeats, warmup)
    s = _median(times)
    steps = cfg.population * shape["updates"] * cfg.ppo.steps_per_update
    layout = _actor_critic_layout(cfg.ppo, spec)
    return dict(
        shape=shape,
        config=dataclasses.asdict(cfg),
        actor_critic=layout,
        agent_params=_size(gens.state.pi0.params),
        reward_params=_size(ev.mean_genome(gens.state)["reward"]),
        demo_pairs=int(np.asarray(demos.mask).sum()),
        demo_source="hand-coded balancing rule on the true state (evil.demos.rollout), built before timing",
        demo_build_s=demo_s,
        lower_s=gens.lower_s,
        compile_s=gens.compile_s,
        times_s=times,
        s_per_generation=s,
        env_steps_per_generation=steps,
        env_steps_per_s=steps / s,
        devices=jax.device_count(),
        member_batch=sharding.member_batch(),
        fitness=np.asarray(gens.row["fitness"]).tolist(),  # after warmup + repeats generations from seed 0
    )


def run_child(flags: list[str], env, what: str) -> dict:
    """This script in a fresh process with `flags` (a `--_child-*` mode) and `env`: its CHILD_TAG line's JSON."""
    cmd = [sys.executable, str(Path(__file__).resolve()), *flags]
    out = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, env=env)
    lines = [ln for ln in out.stdout.splitlines() if ln.startswith(CHILD_TAG)]
    if out.returncode != 0 or not lines:
        raise RuntimeError(f"{what}: subprocess failed (exit {out.returncode}):\n{out.stderr[-3000:]}")
    return json.loads(lines[-1][len(CHILD_TAG) :])


def layout_env(environ, devices: int, group: int) -> dict:
    """`environ` for a child process with `devices` host devices and EVIL_MEMBER_BATCH=`group`: the parent's XLA
    flags (the safe ones, or the user's) kept, any device count of theirs replaced."""
    flags = re.sub(r"\s*--xla_force_host_platform_device_count=\d+", "", environ.get("XLA_FLAGS", ""))
    flags += f" --xla_force_host_platform_device_count={devices}" if devices > 1 else ""
    return {**environ, "XLA_FLAGS": flags.strip(), sharding.MEMBER_BATCH: str(group)}


def in_layouts(section: str, args) -> list[dict]:
    """`section` (W1 or W2) in each of LAYOUTS[section], each in a fresh process (the device count is read once,
    when JAX starts), as that process's own section result. W1's rows add the largest gap of the fitnesses to the
    first layout's after the same generations (float32 rounding that PPO's sampled actions can amplify)."""
    flags = ["--_child-layout", section, "--params", str(args.params), "--repeats", str(args.repeats)]
    flags += ["--warmup", str(args.warmup), *(["--quick"] if args.quick else [])]
    rows = []
    for devices, group in LAYOUTS[section]:
        row = run_child(flags, layout_env(os.environ, devices, group), f"{section} in {devices} x {group}")
        rows.append(row | {"loadavg": os.getloadavg()[0]})
    if section == "W1":
        ref = np.asarray(rows[0]["fitness"])
        for r in rows:
            r["max_fitness_diff"] = float(np.max(np.abs(np.asarray(r["fitness"]) - ref)))
    return rows


def run_section(name: str, args) -> dict:
    """One section's figures in this process (its devices, its EVIL_MEMBER_BATCH)."""
    quick_overrides = PROFILE_QUICK_OVERRIDES if args.quick else []
    if name == "W1":
        return bench_w1(W1_QUICK if args.quick else W1, args.repeats, args.warmup)
    if name == "W2":
        shape = W2_QUICK if args.quick else W2
        return bench_w2(args.params, quick_overrides, shape, args.repeats, args.warmup)
    if name == "scaling":
        return bench_scaling(args.quick, args.repeats, args.warmup)
    return bench_profile(args.params, quick_overrides, args.repeats, args.warmup)


def print_w1(r: dict) -> None:
    sh = r["shape"]
    print("\n## W1: side by side (CartPole-v1, fixed shape)" + _quick_tag(r))
    _note(
        f"OpenES+Adam pop {sh['population']}, {sh['updates']} PPO updates/member, {sh['num_envs']} envs x "
        f"{sh['num_steps']} steps, {sh['epochs']} epochs x {sh['minibatches']} minibatches, actor/critic "
        f"{sh['hidden']}x{sh['hidden']} tanh, reward {sh['reward']}x{sh['reward']} tanh, CE on {r['demo_pairs']} "
        "pairs, no diagnostics, no distillation"
    )
    lay = r["actor_critic"]
    torso = "separate actor and critic MLPs (no shared torso)" if lay["separate"] else "NOT separate (shared torso?)"
    _note(f"evil.networks.ActorCritic: {torso}; kernels {lay['modules']}")
    _note(
        f"parameters: agent {r['agent_params']}, reward genome {r['reward_params']}; expert pairs: {r['demo_source']} "
        f"({r['demo_build_s']:.1f} s)"
    )
    _table(
        [
            ("workload", "{}"),
            ("lower_s", "{:.2f}"),
            ("compile_s", "{:.2f}"),
            ("s/gen", "{:.3f}"),
            ("env_steps/s", "{:.0f}"),
        ],
        [
            {
                "workload": "W1",
                "lower_s": r["lower_s"],
                "compile_s": r["compile_s"],
                "s/gen": r["s_per_generation"],
                "env_steps/s": r["env_steps_per_s"],
            }
        ],
    )
    _note(f"env steps per generation {r['env_steps_per_generation']}; times {[round(t, 3) for t in r['times_s']]}")
    if r.get("layouts"):
        print("\n## W1 on the hardware: devices x members per step (each in a fresh process; 0 = all at once)")
        _note("devices: host CPU devices (--xla_force_host_platform_device_count); members per step: EVIL_MEMBER_BATCH")
        _table(
            [
                ("layout", "{}"),
                ("compile_s", "{:.2f}"),
                ("s/gen", "{:.3f}"),
                ("env_steps/s", "{:.0f}"),
                ("fitness_diff", "{:.1e}"),
                ("loadavg", "{:.2f}"),
            ],
            [
                {
                    "layout": f"{x['devices']} x {x['member_batch']}",
                    "compile_s": x["compile_s"],
                    "s/gen": x["s_per_generation"],
                    "env_steps/s": x["env_steps_per_s"],
                    "fitness_diff": x["max_fitness_diff"],
                    "loadavg": x["loadavg"],
                }
                for x in r["layouts"]
            ],
        )
        for x in r["layouts"]:
            _note(f"{x['devices']} x {x['member_batch']}: times {[round(t, 3) for t in x['times_s']]}")


# ---------------------------------------------------------------------------------------------------- W2


def _matmul_reference():
    """The dense reference: MATMUL_CALLS f32 N x N products on every device at once (one per device), and their
    FLOPs. With several devices the generation keeps them all busy, so must this; on one device it is the plain
    2-D product that W2 was always measured against."""
    devices = jax.device_count()
    key_a, key_b = jax.random.PRNGKey(1), jax.random.PRNGKey(2)
    if devices == 1:
        a = jax.random.normal(key_a, (MATMUL_N, MATMUL_N), jnp.float32)
        b = jax.random.normal(key_b, (MATMUL_N, MATMUL_N), jnp.float32)
        matmul = jax.jit(lambda a, b: [a @ (b + i) for i in range(MATMUL_CALLS)])
    else:
        where = NamedSharding(Mesh(np.asarray(jax.devices()), ("d",)), P("d"))
        shape = (devices, MATMUL_N, MATMUL_N)
        a = jax.device_put(jax.random.normal(key_a, shape, jnp.float32), where)
        b = jax.device_put(jax.random.normal(key_b, shape, jnp.float32), where)
        matmul = jax.jit(lambda a, b: [jnp.einsum("dij,djk->dik", a, b + i) for i in range(MATMUL_CALLS)])
    jax.block_until_ready(matmul(a, b))
    return matmul, a, b, devices * 2.0 * MATMUL_N**3 * MATMUL_CALLS


def bench_w2(params: Path, overrides: list[str], shape: dict, repeats: int, warmup: int) -> dict:
    base = load_config(params, ["scale=paper", *overrides])
    spec = make_env_from_config(base.envs, "gridworld")
    demos, _, source = gridworld_demos(base, spec)
    e = base.evil.gridworld
    ks = tuple(shape["ks"])
    ppo = dataclasses.replace(
        e.ppo,
        num_envs=shape["num_envs"],
        num_steps=shape["num_steps"],
        update_epochs=shape["epochs"],
        num_minibatches=shape["minibatches"],
        **({"hidden": shape["hidden"]} if "hidden" in shape else {}),
    )
    cfg = dataclasses.replace(
        e,
        population=shape["population"],
        warm_start_every=0,
        inner=InnerLoopConfig(start=1, every=1, fixed=0, max=max(ks)),  # k = 1 + generation: set per call
        distill=dataclasses.replace(e.distill, enabled=False),
        reward=dataclasses.replace(e.reward, hidden=shape["reward_hidden"], layers=2),
        ppo=ppo,
    )
    ev = make_evil(cfg, spec, demos, spec.train_params, diagnostics=False)
    gens = Generations(ev)
    matmul, a, b, mm_flops = _matmul_reference()
    t = time.perf_counter()
    counted = generation_flops(ev, gens.state, gens.key, 1)
    count_s = time.perf_counter() - t
    rows = []
    for k in ks:
        flops = dict(counted, total=counted["fixed"] + k * counted["per_update"])
        for _ in range(warmup):
            gens.run(generation=k - 1)
        t_gen, t_mm = [], []
        for _ in range(repeats):  # back to back in every repeat: load drift hits both alike
            t_gen.append(gens.run(generation=k - 1))
            t_mm.append(_sync_time(matmul, a, b)[0])
        s = _median(t_gen)
        dense = cfg.population * dense_layer_flops(ppo, spec, k)
        rows.append(
            dict(
                k=k,
                times_s=t_gen,
                matmul_times_s=t_mm,
                s_per_generation=s,
                env_steps_per_s=cfg.population * k * ppo.steps_per_update / s,
                flops=flops["total"],
                flops_per_update=flops["per_update"],
                flops_fixed=flops["fixed"],
                flop_count_s=count_s,
                flops_per_s=flops["total"] / s,
                matmul_flops_per_s=mm_flops / _median(t_mm),
                utilisation=_median((flops["total"] / g) / (mm_flops / m) for g, m in zip(t_gen, t_mm, strict=True)),
                ppo_dense_fraction=dense / flops["total"],
            )
        )
    return dict(
        shape={**shape, "ks": list(ks)},
        config=dataclasses.asdict(cfg),
        demo_source=source,
        lower_s=gens.lower_s,
        compile_s=gens.compile_s,
        matmul=f"f32 {MATMUL_N}x{MATMUL_N} @ {MATMUL_N}x{MATMUL_N}, {MATMUL_CALLS} per repeat on each of "
        f"{jax.device_count()} device(s)",
        devices=jax.device_count(),
        member_batch=sharding.member_batch(),
        rows=rows,
    )


def print_w2(r: dict) -> None:
    sh, c = r["shape"], r["config"]
    print("\n## W2: paper-shaped Gridworld" + _quick_tag(r))
    _note(
        f"pop {sh['population']}, {sh['num_envs']} envs x {sh['num_steps']} steps, {sh['epochs']} epochs x "
        f"{sh['minibatches']} minibatches, actor/critic {c['ppo']['layers']}x{c['ppo']['hidden']} "
        f"{c['ppo']['activation']}, reward {c['reward']['layers']}x{c['reward']['hidden']} {c['reward']['activation']},"
        f" no diagnostics, no distillation; lower {r['lower_s']:.2f} s, compile {r['compile_s']:.2f} s (one program)"
    )
    _note(f"demos: {r['demo_source']}; reference: {r['matmul']}")
    _table(
        [
            ("k", "{}"),
            ("s/gen", "{:.3f}"),
            ("env_steps/s", "{:.0f}"),
            ("GFLOP", "{:.2f}"),
            ("GFLOP/s", "{:.2f}"),
            ("mm_GFLOP/s", "{:.1f}"),
            ("util%", "{:.2f}"),
            ("ppo_dense%", "{:.1f}"),
        ],
        [
            {
                "k": x["k"],
                "s/gen": x["s_per_generation"],
                "env_steps/s": x["env_steps_per_s"],
                "GFLOP": x["flops"] * 1e-9,
                "GFLOP/s": x["flops_per_s"] * 1e-9,
                "mm_GFLOP/s": x["matmul_flops_per_s"] * 1e-9,
                "util%": 100 * x["utilisation"],
                "ppo_dense%": 100 * x["ppo_dense_fraction"],
            }
            for x in r["rows"]
        ],
    )
    x = r["rows"][0]
    _note(
        f"FLOPs per generation = {x['flops_fixed'] * 1e-9:.3f} G (ask, fitness, tell, init) + k x "
        f"{x['flops_per_update'] * 1e-9:.3f} G per update of the whole population (unrolled-trace count, "
        f"{x['flop_count_s']:.0f} s to count)"
    )
    if r.get("layouts"):
        print("\n## W2 on the hardware: devices x members per step (each in a fresh process; 0 = all at once)")
        _note("the reference matmul runs on every device of that process at once, as the generation does")
        _table(
            [
                ("layout", "{}"),
                ("k", "{}"),
                ("s/gen", "{:.3f}"),
                ("GFLOP/s", "{:.2f}"),
                ("mm_GFLOP/s", "{:.1f}"),
                ("util%", "{:.2f}"),
                ("loadavg", "{:.2f}"),
            ],
            [
                {
                    "layout": f"{lay['devices']} x {lay['member_batch']}",
                    "k": x["k"],
                    "s/gen": x["s_per_generation"],
                    "GFLOP/s": x["flops_per_s"] * 1e-9,
                    "mm_GFLOP/s": x["matmul_flops_per_s"] * 1e-9,
                    "util%": 100 * x["utilisation"],
                    "loadavg": lay["loadavg"],
                }
                for lay in r["layouts"]
                for x in lay["rows"]
            ],
        )


# ----------------------------------------------------------------------------------------------- scaling


def child_population(population: int, quick: bool, repeats: int, warmup: int) -> dict:
    """One population size of W1's shape in this (fresh) process: s/gen, and peak RSS (`_peak_rss_mib`) up to the end of
    compiling and, with the peak reset after compiling, while running the generations."""
    shape = W1_QUICK if quick else W1
    rss_start = _peak_rss_mib()
    spec, demos, _ = _w1_parts(shape)
    ev = make_evil(w1_config(shape, population=population), spec, demos, diagnostics=False)
    gens = Generations(ev)
    rss_compile_peak, rss_before_run = _peak_rss_mib(), _current_rss_mib()
    reset = _reset_peak_rss()
    times = gens.times(repeats, warmup)
    rss_end_peak = _peak_rss_mib()
    return dict(
        population=population,
        times_s=times,
        s_per_generation=_median(times),
        env_steps_per_s=population * shape["updates"] * ev.ppo.steps_per_update / _median(times),
        compile_s=gens.lower_s + gens.compile_s,
        rss_start_mib=rss_start,
        rss_compile_peak_mib=rss_compile_peak,
        rss_before_run_mib=rss_before_run,
        peak_reset=reset,
        rss_run_peak_mib=rss_end_peak if reset else None,  # peak while running (None: could not reset the peak)
        rss_peak_mib=max(rss_compile_peak, rss_end_peak),  # the whole process's peak
    )


def bench_scaling(quick: bool, repeats: int, warmup: int) -> dict:
    shape = W1_QUICK if quick else W1
    pops, ks = (POPULATIONS_QUICK, KS_QUICK) if quick else (POPULATIONS, KS)
    pop_rows = []
    for p in pops:
        flags = ["--_child-population", str(p), "--repeats", str(repeats), "--warmup", str(warmup)]
        pop_rows.append(run_child([*flags, *(["--quick"] if quick else [])], os.environ, f"population {p}"))
        _note(f"population {p}: {pop_rows[-1]['s_per_generation']:.3f} s/gen, loadavg {os.getloadavg()[0]:.2f}")

    spec, demos, _ = _w1_parts(shape)
    cfg = w1_config(shape, inner=InnerLoopConfig(start=1, every=1, fixed=0, max=max(ks)))
    gens = Generations(make_evil(cfg, spec, demos, diagnostics=False))
    k_rows = []
    for k in ks:
        times = gens.times(repeats, warmup, generation=k - 1)  # k = 1 + generation
        s = _median(times)
        steps_per_s = cfg.population * k * cfg.ppo.steps_per_update / s
        k_rows.append(dict(k=k, times_s=times, s_per_generation=s, env_steps_per_s=steps_per_s))
    p = [r["population"] for r in pop_rows]
    return dict(
        shape=shape,
        population=pop_rows,
        population_fit=_fit(p, [r["s_per_generation"] for r in pop_rows]),
        rss_peak_fit=_fit(p, [r["rss_peak_mib"] for r in pop_rows]),
        rss_run_peak_fit=(
            _fit(p, [r["rss_run_peak_mib"] for r in pop_rows]) if all(r["peak_reset"] for r in pop_rows) else None
        ),
        k=k_rows,
        k_fit=_fit([r["k"] for r in k_rows], [r["s_per_generation"] for r in k_rows]),
        k_compile_s=gens.lower_s + gens.compile_s,
    )


def print_scaling(r: dict) -> None:
    print("\n## scaling (W1's shape)" + _quick_tag(r))
    _note("seconds per generation against population (each in a fresh subprocess: compile + peak RSS there)")
    _table(
        [
            ("population", "{}"),
            ("s/gen", "{:.3f}"),
            ("env_steps/s", "{:.0f}"),
            ("compile_s", "{:.1f}"),
            ("peak_RSS_MiB", "{:.0f}"),
            ("RSS_after_compile_MiB", "{:.0f}"),
            ("run_peak_RSS_MiB", "{:.0f}"),
        ],
        [
            {
                "population": x["population"],
                "s/gen": x["s_per_generation"],
                "env_steps/s": x["env_steps_per_s"],
                "compile_s": x["compile_s"],
                "peak_RSS_MiB": x["rss_peak_mib"],
                "RSS_after_compile_MiB": x["rss_before_run_mib"],
                "run_peak_RSS_MiB": x["rss_run_peak_mib"],
            }
            for x in r["population"]
        ],
    )
    f, m, mr = r["population_fit"], r["rss_peak_fit"], r["rss_run_peak_fit"]
    _note(f"fit s/gen = {f['intercept']:.4f} + {f['slope']:.5f} x population   (R^2 {f['r2']:.4f})")
    _note(
        f"fit peak RSS (whole process, compiling included) = {m['intercept']:.0f} MiB + {m['slope']:.2f} "
        f"MiB x population   (R^2 {m['r2']:.4f})"
    )
    if mr is None:
        _note("run peak RSS: the peak could not be reset after compiling here (/proc/self/clear_refs)")
    else:
        _note(
            f"fit run peak RSS (peak reset after compiling) = {mr['intercept']:.0f} MiB + {mr['slope']:.2f} MiB x "
            f"population   (R^2 {mr['r2']:.4f}): memory per population member"
        )
    _note(
        f"seconds per generation against k (population {r['shape']['population']}; one program, compile "
        f"{r['k_compile_s']:.1f} s)"
    )
    _table(
        [("k", "{}"), ("s/gen", "{:.3f}"), ("env_steps/s", "{:.0f}")],
        [{"k": x["k"], "s/gen": x["s_per_generation"], "env_steps/s": x["env_steps_per_s"]} for x in r["k"]],
    )
    f = r["k_fit"]
    _note(f"fit s/gen = {f['intercept']:.4f} + {f['slope']:.5f} x k   (R^2 {f['r2']:.4f})")


# ----------------------------------------------------------------------------------------------- profile


def seed_schedule(ecfg: EvilConfig) -> tuple[list[int], int]:
    """(generation index of every generation one seed runs, number of chunk calls), as `evil.runner.train_evil`
    runs them: with R > 1 restarts every start runs to `select_at`, then the kept start goes on to `generations`."""
    g, chunk, r = ecfg.generations, ecfg.chunk, ecfg.restarts
    if r.count == 1:
        return list(range(g)), math.ceil(g / chunk)
    sel = min(r.select_at, g)
    generations = list(range(sel)) * r.count + list(range(sel, g))
    return generations, r.count * math.ceil(sel / chunk) + math.ceil((g - sel) / chunk)


def bench_profile(params: Path, overrides: list[str], repeats: int, warmup: int) -> dict:
    cfg = load_config(params, overrides)
    ecfg, tcfg = cfg.evil.gridworld, cfg.transfer.gridworld
    spec = make_env_from_config(cfg.envs, "gridworld")
    demos, heldout, source = gridworld_demos(cfg, spec)
    gens_run, chunks = seed_schedule(ecfg)
    no_distill = dataclasses.replace(ecfg, distill=dataclasses.replace(ecfg.distill, enabled=False))
    pipeline_evil = make_evil(ecfg, spec, demos, spec.train_params, heldout=heldout)  # what pipeline.methods builds
    ks = [int(pipeline_evil.inner_updates_at(g)) for g in gens_run]
    k_lo, k_hi = min(ks), max(ks)
    g_at = {k: next(g for g, kg in zip(gens_run, ks, strict=True) if kg == k) for k in (k_lo, k_hi)}

    # 0. The pipeline's init program (first call compiles it).
    t_init_first, _ = _sync_time(pipeline_evil.init, jax.random.PRNGKey(5))
    t_init = _median(_sync_time(pipeline_evil.init, jax.random.PRNGKey(5))[0] for _ in range(repeats))

    # 1. Per-generation cost of A (population), B (+ diagnostics), C (+ distillation), D (+ held-out CE: the
    # pipeline's program).
    variants = {
        "A": make_evil(no_distill, spec, demos, spec.train_params, diagnostics=False),
        "B": make_evil(no_distill, spec, demos, spec.train_params, diagnostics=True),
        "C": make_evil(ecfg, spec, demos, spec.train_params),
        "D": pipeline_evil,
    }
    progs = {name: Generations(ev) for name, ev in variants.items()}
    per_k = {}
    for k in sorted({k_lo, k_hi}):
        for p in progs.values():
            for _ in range(warmup):
                p.run(generation=g_at[k])
        t = {name: [] for name in progs}
        for _ in range(repeats):  # A, B, C, D back to back in every repeat
            for name, p in progs.items():
                t[name].append(p.run(generation=g_at[k]))
        per_k[k] = dict(
            A=_median(t["A"]),
            B=_median(t["B"]),
            C=_median(t["C"]),
            D=_median(t["D"]),
            diag=_median(b - a for a, b in zip(t["A"], t["B"], strict=True)),
            distill=_median(c - b for b, c in zip(t["B"], t["C"], strict=True)),
            heldout=_median(d - c for c, d in zip(t["C"], t["D"], strict=True)),
            times_s=t,
        )

    def over_seed(what: str) -> float:
        lo, hi = per_k[k_lo][what], per_k[k_hi][what]
        at = lambda k: lo if k_hi == k_lo else lo + (hi - lo) * (k - k_lo) / (k_hi - k_lo)
        return float(sum(at(k) for k in ks))

    # Distillation alone (the same call as Evil._distill_mean), a cross-check of C - B.
    d = ecfg.distill
    data = pipeline_evil._data
    reward_params = pipeline_evil.mean_genome(progs["C"].state)["reward"]
    distill_jit = jax.jit(
        lambda p: distill(
            pipeline_evil.reward, p, p, data["features"], d.steps, d.lr, d.l1, weights=data["feature_weights"]
        )
    )
    jax.block_until_ready(distill_jit(reward_params))
    t_distill_alone = _median(_sync_time(distill_jit, reward_params)[0] for _ in range(repeats))

    # 2. The host runner: a one-generation train_evil (every start runs one live generation of a chunk call, start
    # selection, checkpoints in a temporary directory), first call (compiles the chunk program) and steady; and the
    # chunk call alone. Host work = train_evil's wall time minus its chunk calls.
    starts = ecfg.restarts.count
    state0 = pipeline_evil.init(jax.random.PRNGKey(0))
    run_key = jax.random.split(jax.random.PRNGKey(0))[1]
    with tempfile.TemporaryDirectory(prefix="es_throughput-") as tmp:
        runs = iter(range(10**6))

        def one_train_evil() -> float:
            ckpt = Path(tmp) / f"run{next(runs)}"  # a fresh path: an existing checkpoint would be resumed
            t = time.perf_counter()
            train_evil(ecfg, spec, demos, jax.random.PRNGKey(0), 1, evil=pipeline_evil, checkpoint=ckpt)
            return time.perf_counter() - t

        t_te_first = one_train_evil()
        t_te, t_chunk = [], []
        for _ in range(repeats):
            t_te.append(one_train_evil())
            t_chunk.append(_sync_time(lambda: pipeline_evil.run_chunk(state0, run_key, ecfg.chunk, stop=1))[0])
    host_per_call = _median(te - starts * c for te, c in zip(t_te, t_chunk, strict=True))
    host_per_chunk = host_per_call / starts  # one chunk per start in the one-generation run
    chunk_live1 = _median(t_chunk)
    gen_c_lo = per_k[k_lo]["D"]

    # 3. The judge: fresh PPO agents on the reward (transfer.gridworld), then their evaluation.
    jppo = tcfg.ppo
    k_judge = jax.random.PRNGKey(1000)
    judge = lambda: train_on_reward(
        spec, spec.train_params, pipeline_evil.reward, reward_params, jppo, tcfg.num_updates, k_judge, tcfg.seeds
    )
    t_judge_first, (agents, _) = _sync_time(judge)
    t_judge = [_sync_time(judge)[0] for _ in range(repeats)]
    evaluate = lambda: evaluate_agents(spec, spec.train_params, jppo, agents, k_judge, cfg.evaluation.episodes, heldout)
    t_eval_first = _sync_time(evaluate)[0]
    t_eval = [_sync_time(evaluate)[0] for _ in range(repeats)]

    n_gen = len(gens_run)
    compile_parts = {
        "EvIL chunk program (train_evil first call - steady)": t_te_first - _median(t_te),
        "EvIL init program (first call - steady)": t_init_first - t_init,
        "judge PPO program (first call - steady)": t_judge_first - _median(t_judge),
        "judge evaluator program (first call - steady)": t_eval_first - _median(t_eval),
    }
    rows = [
        ("population: vmapped PPO + fitness + ES ask/tell (A)", over_seed("A"), "A(k) summed over the schedule"),
        ("diagnostic agents: mean, true, null (B - A)", over_seed("diag"), "B(k) - A(k), median per repeat, summed"),
        ("distillation (C - B)", over_seed("distill"), "C(k) - B(k), median per repeat, summed"),
        ("held-out cross-entropy of the diagnostics (D - C)", over_seed("heldout"), "D(k) - C(k), median, summed"),
        ("compilation (cold, once per process)", sum(compile_parts.values()), "first call - steady, see below"),
        ("host work between chunks", host_per_chunk * chunks, f"{host_per_chunk:.3f} s/chunk x {chunks} chunks"),
        ("judge: fresh PPO agents (training)", _median(t_judge), f"{tcfg.seeds} seeds x {tcfg.num_updates} updates"),
        ("judge: evaluation", _median(t_eval), f"{tcfg.seeds} agents x {cfg.evaluation.episodes} episodes + CE"),
    ]
    total = sum(s for _, s, _ in rows)
    recorded = None
    metrics_file = ROOT / "results" / "online" / "gridworld-evil" / "metrics.json"
    if metrics_file.is_file() and not overrides:
        try:
            recorded = {k: v.get("wall_s") for k, v in json.loads(metrics_file.read_text()).items()}
        except (ValueError, AttributeError):
            recorded = None
    return dict(
        config=dataclasses.asdict(ecfg),
        transfer=dataclasses.asdict(tcfg),
        evaluation_episodes=cfg.evaluation.episodes,
        overrides=overrides,
        demo_source=source,
        generations_per_seed=n_gen,
        chunks_per_seed=chunks,
        k_schedule=ks,
        k_measured=sorted({k_lo, k_hi}),
        generation_at_k={str(k): g for k, g in g_at.items()},
        per_k={str(k): v for k, v in per_k.items()},
        compile_generation_programs_s={n: p.lower_s + p.compile_s for n, p in progs.items()},
        distill_alone_s=t_distill_alone,
        train_evil_first_s=t_te_first,
        train_evil_times_s=t_te,
        chunk_one_live_generation_times_s=t_chunk,
        host_per_chunk_s=host_per_chunk,
        chunk_vs_generation_s=chunk_live1 - gen_c_lo,
        judge_train_times_s=t_judge,
        judge_eval_times_s=t_eval,
        compile_parts_s=compile_parts,
        rows=[dict(component=n, seconds=s, share=s / total, how=h) for n, s, h in rows],
        total_s=total,
        train_evil_estimate_s=sum(s for n, s, _ in rows if not n.startswith("judge")),
        recorded_train_evil_wall_s=recorded,
    )


def print_profile(r: dict) -> None:
    c = r["config"]
    print("\n## profile: one online@gridworld-evil seed (params.yaml cpu scale)" + _quick_tag(r))
    if r["overrides"]:
        _note(f"config overrides: {' '.join(r['overrides'])}")
    _note(
        f"population {c['population']}, {r['generations_per_seed']} generations per seed ({c['restarts']['count']} "
        f"starts to {c['restarts']['select_at']}, then to {c['generations']}), chunk {c['chunk']} -> "
        f"{r['chunks_per_seed']} chunk calls, k from {min(r['k_schedule'])} to {max(r['k_schedule'])}"
    )
    _note(f"demos: {r['demo_source']}")
    _note(
        "per-generation time measured at k = "
        + ", ".join(
            f"{k} (A {v['A']:.3f}, B {v['B']:.3f}, C {v['C']:.3f}, D {v['D']:.3f} s)" for k, v in r["per_k"].items()
        )
        + "; linear in k between"
    )
    _table(
        [("component", "{}"), ("seconds", "{:.1f}"), ("share%", "{:.1f}"), ("how", "{}")],
        [
            {"component": x["component"], "seconds": x["seconds"], "share%": 100 * x["share"], "how": x["how"]}
            for x in r["rows"]
        ],
    )
    print(f"{'total (estimated, one seed)':<52}  {r['total_s']:.1f} s")
    _note("compilation: " + "; ".join(f"{k} {v:.1f} s" for k, v in r["compile_parts_s"].items()))
    _note(
        f"distillation alone (jitted distill, the same call): {r['distill_alone_s'] * 1e3:.2f} ms per generation "
        "(cross-check of C - B)"
    )
    _note(
        f"a chunk call with one live generation minus a generation call at k = {min(r['k_schedule'])}: "
        f"{r['chunk_vs_generation_s']:+.3f} s (the chunk program's own overhead; not in the total)"
    )
    _note(
        "not part of a pipeline seed: the four generation programs' AOT compiles "
        + ", ".join(f"{n} {s:.1f} s" for n, s in r["compile_generation_programs_s"].items())
    )
    if r["recorded_train_evil_wall_s"]:
        _note(
            f"estimate for train_evil alone (all rows but the judge): {r['train_evil_estimate_s']:.1f} s; the last "
            f"pipeline run recorded wall_s {r['recorded_train_evil_wall_s']} (results/online/gridworld-evil, other "
            "load; compile was shared between seeds there)"
        )


# -------------------------------------------------------------------------------------------------- main


def _header(args, sections) -> dict:
    return dict(
        date=time.strftime("%Y-%m-%d %H:%M:%S"),
        host=platform.node(),
        cpus=os.cpu_count(),
        loadavg_start=os.getloadavg(),
        nice=os.nice(0),
        python=sys.version.split()[0],
        jax=jax.__version__,
        backend=jax.default_backend(),
        devices=[str(d) for d in jax.devices()],
        xla_flags=os.environ.get("XLA_FLAGS", ""),
        compilation_cache="off (cold compiles)",
        params=str(args.params),
        sections=list(sections),
        quick=args.quick,
        repeats=args.repeats,
        warmup=args.warmup,
    )


def _sections(values) -> list[str]:
    if not values:
        return list(SECTIONS)
    lookup = {s.lower(): s for s in SECTIONS}
    chosen = []
    for v in values:
        for name in (x.strip() for x in v.split(",")):
            if not name:
                continue
            if name.lower() not in lookup:
                raise SystemExit(f"error: --only {name!r}: expected one of {list(SECTIONS)}")
            if lookup[name.lower()] not in chosen:
                chosen.append(lookup[name.lower()])
    return [s for s in SECTIONS if s in chosen]


PRINTERS = {"W1": print_w1, "W2": print_w2, "scaling": print_scaling, "profile": print_profile}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--only", action="append", help=f"sections to run, any of {list(SECTIONS)} (repeatable)")
    parser.add_argument("--repeats", type=int, default=3, help="timed runs per figure (the median is reported)")
    parser.add_argument("--warmup", type=int, default=1, help="untimed runs before the timed ones")
    parser.add_argument("--quick", action="store_true", help="tiny workloads: a smoke test, the numbers mean nothing")
    parser.add_argument("--params", type=Path, default=ROOT / "params.yaml", help="params.yaml (W2, profile)")
    parser.add_argument("--json", type=Path, default=None, help="also write every figure to this JSON file")
    parser.add_argument("--_child-population", type=int, default=None, help=argparse.SUPPRESS)
    parser.add_argument("--_child-layout", choices=tuple(LAYOUTS), default=None, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.repeats < 1 or args.warmup < 0:
        parser.error("need --repeats >= 1 and --warmup >= 0")
    jax.config.update("jax_enable_compilation_cache", False)

    if args._child_population is not None:  # scaling: one population size in this fresh process
        result = child_population(args._child_population, args.quick, args.repeats, args.warmup)
        print(CHILD_TAG + json.dumps(result), flush=True)
        return 0

    if args._child_layout:  # one section in this process's layout (its devices and EVIL_MEMBER_BATCH)
        result = run_section(args._child_layout, args)
        print(CHILD_TAG + json.dumps(result), flush=True)
        return 0

    sections = _sections(args.only)
    header = _header(args, sections)
    print("# EvIL ES throughput benchmark")
    if args.quick:
        print("# QUICK MODE: every workload shrunk to a smoke test of this script; these numbers measure nothing")
    for k, v in header.items():
        print(f"#   {k}: {v}")
    sys.stdout.flush()
    out: dict = {"header": header}
    t_all = time.perf_counter()
    for name in sections:
        t = time.perf_counter()
        out[name] = run_section(name, args)
        if name in LAYOUTS:
            out[name]["layouts"] = in_layouts(name, args)
        out[name]["quick"] = args.quick
        PRINTERS[name](out[name])
        out[name]["section_wall_s"] = time.perf_counter() - t
        _note(f"{name} took {out[name]['section_wall_s']:.0f} s, loadavg {os.getloadavg()[0]:.2f}")
    header["loadavg_end"] = os.getloadavg()
    header["wall_s"] = time.perf_counter() - t_all
    print(f"\n#   loadavg_end: {header['loadavg_end']}; wall {header['wall_s']:.0f} s")
    if args.quick:
        print("# QUICK MODE: smoke test only")
    if args.json:
        save_json(args.json, out)
        print(f"# wrote {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
