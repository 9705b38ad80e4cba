"""PPO throughput per environment: compile time, env-steps/s, raw env stepping, FLOP/s vs a dense matmul.

Usage::

    python benchmarks/ppo_throughput.py [--envs gridworld,cartpole] [--updates 20] [--repeats 3] [--json out.json]

Fixed, documented config: each env is built from the ``envs`` section of ``params.yaml`` and trained with
``experts.<env>.ppo`` from ``params.yaml`` (printed in the header), on the environment's true reward
(``reward_fn=None``), for ``--updates`` PPO updates with ``max_updates == num_updates`` (the fori_loop bound is a
traced argument, exactly as the pipeline calls it).

Columns (one row per env; the three timed programs -- PPO, raw stepping, matmul -- run back to back in every
repeat, so load drift on a shared machine hits them alike; times are medians over ``--repeats`` timed calls, after
``--warmup`` untimed ones; the program is compiled ahead, so the first timed call does no tracing or compiling):

* ``lower_s`` / ``compile_s``: ``jax.jit(train).lower(...)`` and ``.compile()`` of that call, timed separately.
* ``ppo_sps``: env steps per second of the compiled train call, env steps = updates * num_envs * num_steps.
* ``raw_sps``: a jitted ``lax.scan`` of ``jax.vmap(env.step)`` with uniformly random actions, same num_envs and
  same total env steps (auto-reset included, as in PPO).
* ``ppo/raw``: median over repeats of the per-repeat ratio raw time / PPO time (= ppo_sps / raw_sps).
* ``GFLOP``: FLOPs of the whole train call (see below); ``GFLOP/s`` = GFLOP / median PPO time.
* ``xla_raw_GF``: the ``flops`` entry of ``compiled.cost_analysis()`` of the timed program, as XLA reports it.
* ``dense%``: analytic dense-layer FLOPs (``dense_layer_flops``) as a share of ``GFLOP``: a cross-check.
* ``mm_GF/s``: f32 ``MATMUL_N x MATMUL_N`` matmul, 2 n^3 FLOPs per call, ``MATMUL_CALLS`` calls per repeat.
* ``%peak``: median over repeats of (PPO FLOP/s) / (matmul FLOP/s), both from the same repeat.

How the FLOPs are counted. XLA's ``HloCostAnalysis`` visits a while-loop body once, whatever its trip count. So
``xla_raw_GF`` is the same for 1, 2 or 4 updates (checked: 15554772 vs 15554773 vs 15554773 FLOPs on cartpole),
and inside one update each ``lax.scan`` (num_steps env steps, the GAE scan, update_epochs epochs of
num_minibatches minibatches) counts as a single iteration: ~16x fewer FLOPs than one update really does, and
U times fewer than that for U updates. Instead the benchmark traces the same ``train`` for ONE update with every
``jax.lax.scan`` fully unrolled and the update ``fori_loop`` replaced by a one-trip Python loop (``unrolled_loops``
patches ``jax.lax`` while tracing, then restores it; the library is unchanged and the timed program is the
normal rolled one). That module has no while loop left outside the threefry RNG (checked, else it raises), and
``flops`` of its ``Lowered.cost_analysis()`` is ``F1 = F_init + F_update``; ``F_init`` (fresh agent, optimiser and
env reset) is ``train.init_state`` lowered alone. The total for U updates is ``F_init + U * F_update``: every
update runs the same program (checked: a fully unrolled 2-update trace gives F(2) - F(1) = F(1) - F_init to
1e-5 on reacher and cartpole).

Caveats: (1) the count is of the unoptimised HLO (``Lowered``): compiling the unrolled program took > 20 minutes
and > 10 GB, so it is not done; for the rolled program compiled and lowered counts differ by 0.7%. JAX's own
dead-code elimination has run, so e.g. the actor head on the final observation (only its value is used) is not
counted. (2) threefry's rolled 5-trip loop still counts once (integer ops, well under 1% here).
(3) Transcendentals (exp, tanh, log) are a separate XLA entry and not in ``flops``; gathers, sorts (the minibatch
permutation) and copies count ~0. (4) The dense layers (forward 2*in*out per sample and layer;
backward the weight gradient plus the input gradient of all but the first layer) are > 90% of the count (the
``dense%`` column), so the FLOP/s is essentially MLP matmul throughput at batch num_envs (acting) and the
minibatch size (learning), far from the large-matmul reference.
"""

from __future__ import annotations

# isort: off
import evil  # noqa: F401  (sets the safe XLA flags before jax is imported)
# isort: on

import argparse
import contextlib
import json
import os
import platform
import re
import statistics
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp

from evil.envs import ENV_NAMES, make_env_from_config
from evil.params import load_config
from evil.ppo import make_train

MATMUL_N = 1024
MATMUL_CALLS = 4  # matmuls per timed repeat (one ~2 GFLOP call is only a few ms)
ROOT = Path(__file__).resolve().parents[1]


def _flops(cost) -> float:
    """The 'flops' entry of a cost analysis (jax 0.10: a dict, older versions: a list with one dict per module)."""
    if cost is None:
        return float("nan")
    if isinstance(cost, dict):
        cost = [cost]
    return float(sum(c.get("flops", 0.0) for c in cost))


@contextlib.contextmanager
def unrolled_loops(fori_trips: int):
    """While tracing inside this block every `jax.lax.scan` is fully unrolled and every `jax.lax.fori_loop` becomes
    a Python loop over `fori_trips` iterations starting at 0 (its bounds are tracers, so the count is given).
    Both are restored on exit. Only for counting FLOPs of `train`, whose one fori_loop runs updates 0..U-1."""
    scan0, fori0 = jax.lax.scan, jax.lax.fori_loop

    def scan(f, init, xs=None, length=None, reverse=False, unroll=1, _split_transpose=False):
        return scan0(f, init, xs, length=length, reverse=reverse, unroll=True)

    def fori_loop(lower, upper, body, init, unroll=None):
        for i in range(fori_trips):
            init = body(i, init)
        return init

    jax.lax.scan, jax.lax.fori_loop = scan, fori_loop
    try:
        yield
    finally:
        jax.lax.scan, jax.lax.fori_loop = scan0, fori0


def _loops_outside_rng(mlir: str) -> list[str]:
    """Functions of a lowered (StableHLO) module that hold a while loop, other than the threefry RNG's."""
    found, fn = [], ""
    for line in mlir.splitlines():
        m = re.match(r"\s*func\.func\s+(?:\w+\s+)?@([\w.$-]+)", line)
        if m:
            fn = m.group(1)
        elif "stablehlo.while" in line and not fn.startswith("threefry"):
            found.append(fn)
    return found


def count_train_flops(cfg, spec, updates: int) -> dict:
    """FLOPs of a `updates`-update train call: XLA cost analysis of an unrolled single update (module docstring)."""
    key = jax.random.PRNGKey(0)
    train1 = make_train(cfg, spec.env, None, max_updates=1)
    with unrolled_loops(fori_trips=1):
        lowered = jax.jit(lambda k: train1(k, None, spec.train_params, 1)).lower(key)
    left = _loops_outside_rng(lowered.as_text())
    if left:
        raise RuntimeError(f"while loops left in the unrolled train program (in {left}): FLOPs would be undercounted")
    f1 = _flops(lowered.cost_analysis())
    f_init = _flops(jax.jit(lambda k: train1.init_state(k, spec.train_params)).lower(key).cost_analysis())
    per_update = f1 - f_init
    return dict(init=f_init, per_update=per_update, total=f_init + updates * per_update)


def dense_layer_flops(cfg, spec, updates: int) -> float:
    """Matmul FLOPs of the actor and critic MLPs (see `evil.networks.ActorCritic`) in `updates` PPO updates."""

    def layers(out_dim):
        dims = [spec.obs_dim] + [cfg.hidden] * cfg.layers + [out_dim]
        return [2 * a * b for a, b in zip(dims[:-1], dims[1:], strict=False)]

    actor, critic = layers(spec.action_dim), layers(1)
    fwd_a, fwd_c = sum(actor), sum(critic)
    bwd = 2 * (fwd_a + fwd_c) - actor[0] - critic[0]  # weight grads everywhere, input grads past the first layer
    n = cfg.num_envs * cfg.num_steps
    acting = n * (fwd_a + fwd_c) + n * fwd_c + cfg.num_envs * fwd_c  # step, V(final obs), V(last obs)
    learning = cfg.update_epochs * n * (fwd_a + fwd_c + bwd)
    return float(updates * (acting + learning))


def make_raw_stepper(spec, num_envs: int, length: int):
    """Jitted `length` steps of `vmap(env.step)` over `num_envs` envs with random actions; returns a scalar."""
    env, params = spec.env, spec.train_params

    def run(key):
        key, k_reset = jax.random.split(key)
        _, state = jax.vmap(env.reset, in_axes=(0, None))(jax.random.split(k_reset, num_envs), params)

        def body(carry, _):
            state, key, total = carry
            key, k_act, k_step = jax.random.split(key, 3)
            if spec.discrete:
                action = jax.random.randint(k_act, (num_envs,), 0, spec.action_dim)
            else:
                action = jax.random.uniform(k_act, (num_envs, spec.action_dim), minval=-1.0, maxval=1.0)
            out = jax.vmap(env.step, in_axes=(0, 0, 0, None))(jax.random.split(k_step, num_envs), state, action, params)
            return (out[1], key, total + out[2].sum()), None

        (_, _, total), _ = jax.lax.scan(body, (state, key, jnp.zeros(())), None, length)
        return total  # the summed reward keeps the whole rollout live

    return jax.jit(run)


def _timed(fn, *args) -> float:
    t = time.perf_counter()
    jax.block_until_ready(fn(*args))
    return time.perf_counter() - t


def bench_env(name: str, config, updates: int, repeats: int, warmup: int) -> dict:
    cfg = getattr(config.experts, name).ppo
    spec = make_env_from_config(config.envs, name)
    key = jax.random.PRNGKey(0)
    env_steps = updates * cfg.num_envs * cfg.num_steps

    train = make_train(cfg, spec.env, None, max_updates=updates)
    t = time.perf_counter()
    lowered = jax.jit(train).lower(key, None, spec.train_params, updates)
    lower_s = time.perf_counter() - t
    t = time.perf_counter()
    compiled = lowered.compile()
    compile_s = time.perf_counter() - t
    xla_raw = _flops(compiled.cost_analysis())

    t = time.perf_counter()
    flops = count_train_flops(cfg, spec, updates)
    flop_count_s = time.perf_counter() - t

    raw = make_raw_stepper(spec, cfg.num_envs, updates * cfg.num_steps)
    a = jax.random.normal(jax.random.PRNGKey(1), (MATMUL_N, MATMUL_N), jnp.float32)
    b = jax.random.normal(jax.random.PRNGKey(2), (MATMUL_N, MATMUL_N), jnp.float32)
    matmul = jax.jit(lambda a, b: [a @ (b + i) for i in range(MATMUL_CALLS)])
    jax.block_until_ready((raw(key), matmul(a, b)))  # compile both (not timed)

    for _ in range(warmup):
        jax.block_until_ready(compiled(key, None, spec.train_params, updates))
    t_ppo, t_raw, t_mm = [], [], []
    for r in range(repeats):
        k = jax.random.PRNGKey(100 + r)
        t_ppo.append(_timed(compiled, k, None, spec.train_params, updates))
        t_raw.append(_timed(raw, k))
        t_mm.append(_timed(matmul, a, b))

    ppo_s, raw_s, mm_s = (statistics.median(x) for x in (t_ppo, t_raw, t_mm))
    mm_flops = 2.0 * MATMUL_N**3 * MATMUL_CALLS
    ppo_flops_s = flops["total"] / ppo_s
    mm_flops_s = mm_flops / mm_s
    # Ratios: the median of per-repeat ratios, each of two programs timed back to back (robust to load drift).
    over_raw = statistics.median(r / p for p, r in zip(t_ppo, t_raw, strict=True))
    of_peak = statistics.median((flops["total"] / p) / (mm_flops / m) for p, m in zip(t_ppo, t_mm, strict=True))
    return dict(
        env=name,
        config=cfg.__dict__,
        updates=updates,
        env_steps=env_steps,
        lower_s=lower_s,
        compile_s=compile_s,
        flop_count_s=flop_count_s,
        ppo_times_s=t_ppo,
        raw_times_s=t_raw,
        matmul_times_s=t_mm,
        ppo_steps_per_s=env_steps / ppo_s,
        raw_steps_per_s=env_steps / raw_s,
        ppo_over_raw=over_raw,
        flops_total=flops["total"],
        flops_per_update=flops["per_update"],
        flops_init=flops["init"],
        dense_fraction=dense_layer_flops(cfg, spec, updates) / flops["total"],
        xla_raw_flops=xla_raw,
        ppo_flops_per_s=ppo_flops_s,
        matmul_flops_per_s=mm_flops_s,
        fraction_of_matmul=of_peak,
    )


def _header(args) -> dict:
    return dict(
        date=time.strftime("%Y-%m-%d %H:%M:%S"),
        host=platform.node(),
        cpus=os.cpu_count(),
        loadavg_start=os.getloadavg(),
        python=sys.version.split()[0],
        jax=jax.__version__,
        backend=jax.default_backend(),
        devices=[str(d) for d in jax.devices()],
        xla_flags=os.environ.get("XLA_FLAGS", ""),
        params=str(args.params),
        updates=args.updates,
        repeats=args.repeats,
        warmup=args.warmup,
        matmul=f"f32 {MATMUL_N}x{MATMUL_N} @ {MATMUL_N}x{MATMUL_N}, {MATMUL_CALLS} per repeat",
    )


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--envs", default=",".join(ENV_NAMES), help="comma-separated env names")
    parser.add_argument("--updates", type=int, default=20, help="PPO updates per timed train call")
    parser.add_argument("--repeats", type=int, default=3, help="timed repeats (the median is reported)")
    parser.add_argument("--warmup", type=int, default=0, help="untimed train calls before the timed ones")
    parser.add_argument("--params", type=Path, default=ROOT / "params.yaml", help="params.yaml (its cpu scale)")
    parser.add_argument("--json", type=Path, default=None, help="also write all numbers to this JSON file")
    args = parser.parse_args(argv)
    envs = [e.strip() for e in args.envs.split(",") if e.strip()]
    unknown = sorted(set(envs) - set(ENV_NAMES))
    if unknown or args.updates < 1 or args.repeats < 1:
        parser.error(f"need --updates >= 1, --repeats >= 1 and envs from {list(ENV_NAMES)} (unknown: {unknown})")

    config = load_config(args.params)
    header = _header(args)
    print("# PPO throughput benchmark")
    for k, v in header.items():
        print(f"#   {k}: {v}")
    print("# PPO config per env (params.yaml experts.<env>.ppo; true reward):")
    for name in envs:
        c = getattr(config.experts, name).ppo
        print(f"#   {name}: {c}")
    print(flush=True)

    rows = []
    for name in envs:
        rows.append(bench_env(name, config, args.updates, args.repeats, args.warmup))
        print(f"# {name} done, loadavg {os.getloadavg()[0]:.2f}", file=sys.stderr, flush=True)

    cols = (
        ("env", "{:<10}", "env"),
        ("steps", "{:>7}", "env_steps"),
        ("lower_s", "{:>7.2f}", "lower_s"),
        ("compile_s", "{:>9.2f}", "compile_s"),
        ("ppo_sps", "{:>9.0f}", "ppo_steps_per_s"),
        ("raw_sps", "{:>10.0f}", "raw_steps_per_s"),
        ("ppo/raw", "{:>8.4f}", "ppo_over_raw"),
        ("GFLOP", "{:>7.2f}", "flops_total"),
        ("xla_raw_GF", "{:>10.3f}", "xla_raw_flops"),
        ("dense%", "{:>6.1f}", "dense_fraction"),
        ("GFLOP/s", "{:>7.2f}", "ppo_flops_per_s"),
        ("mm_GF/s", "{:>7.1f}", "matmul_flops_per_s"),
        ("%peak", "{:>6.1f}", "fraction_of_matmul"),
    )
    scale = {
        "flops_total": 1e-9,
        "xla_raw_flops": 1e-9,
        "ppo_flops_per_s": 1e-9,
        "matmul_flops_per_s": 1e-9,
        "fraction_of_matmul": 100.0,
        "dense_fraction": 100.0,
    }
    widths = [len(fmt.format(0 if i else "")) for i, (_, fmt, _) in enumerate(cols)]
    print("  ".join(h.rjust(w) if i else h.ljust(w) for i, ((h, _, _), w) in enumerate(zip(cols, widths, strict=True))))
    for row in rows:
        cells = [fmt.format(row[k] * scale.get(k, 1) if i else row[k]) for i, (_, fmt, k) in enumerate(cols)]
        print("  ".join(cells))
    print()
    print("# per update: " + ", ".join(f"{r['env']} {r['flops_per_update'] / 1e6:.1f} MFLOP" for r in rows))
    print(
        "# xla_raw = compiled.cost_analysis()['flops'] of the timed (rolled) program: loop bodies counted once; "
        "GFLOP = unrolled count (see docstring)"
    )
    header["loadavg_end"] = os.getloadavg()
    print(f"#   loadavg_end: {header['loadavg_end']}")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(dict(header=header, rows=rows), indent=2, default=str))
        print(f"# wrote {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
