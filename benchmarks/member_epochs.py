"""PPO's epoch phase member by member vs batched over the ES population, side by side (issue 13, item 2).

    python benchmarks/member_epochs.py                       # W1 and the cpu Gridworld generation, 5 repeats
    python benchmarks/member_epochs.py --only W1 --repeats 7
    XLA_FLAGS="--xla_cpu_enable_concurrency_optimized_scheduler=false --xla_cpu_multi_thread_eigen=false \\
        --xla_force_host_platform_device_count=2" python benchmarks/member_epochs.py   # the population on 2 devices

The ES population trains as one `vmap` of PPO, so every minibatch step updates every member's weights and Adam
moments at once: W1's 16 members x 135k parameters are five 8.6 MB arrays per step, out of cache, while one
member's are 0.5 MB. Here each epoch of minibatch steps (where the optimiser traffic is) runs member by member
under the vmap: `jax.custom_batching.custom_vmap` gives it a batching rule that is a `lax.map` over the
members; the rollouts stay batched. An EXPERIMENT, not yet how EvIL runs: it replaces `evil.ppo._update_epoch` in
this process only, because adopting it changes every stage's numbers in the last bits (another XLA program), so it
lands with a whole-pipeline rerun. Both programs are compiled ahead, then timed in alternation (median of
`--repeats` after one warm-up each); the fitness of one generation from the same state is compared.
"""

from __future__ import annotations

# isort: off
import evil  # noqa: F401  (sets the safe XLA flags before jax is imported)
# isort: on

import argparse
import time
from pathlib import Path

import jax
import numpy as np
from es_throughput import W1, Generations, _w1_parts, w1_config
from jax.custom_batching import custom_vmap

import evil.ppo as ppo
from evil.es import make_evil

ROOT = Path(__file__).resolve().parent.parent
BATCHED_EPOCH = ppo._update_epoch


def member_by_member(f):
    """`f` whose vmap is a `lax.map` over the batched axis (unbatched arguments are shared, not broadcast)."""
    g = custom_vmap(f)

    @g.def_vmap
    def rule(axis_size, in_batched, *args):
        leaves, tree = jax.tree.flatten(args)
        mapped = [i for i, b in enumerate(jax.tree.leaves(in_batched)) if b]

        def one(xs):
            full = list(leaves)
            for i, x in zip(mapped, xs, strict=True):
                full[i] = x
            return f(*jax.tree.unflatten(tree, full))

        out = jax.lax.map(one, [leaves[i] for i in mapped])
        return out, jax.tree.map(lambda _: True, out)

    return g


def member_epoch(s, tx, stats, value_only, flat, carry, key):
    """`evil.ppo._update_epoch` (one epoch of minibatch steps) under `member_by_member`; what it does is unchanged."""
    epoch = lambda stats, flat, carry, key: BATCHED_EPOCH(s, tx, stats, value_only, flat, carry, key)
    return member_by_member(epoch)(stats, flat, carry, key)


def w1_evil():
    spec, demos, _ = _w1_parts(W1)
    return lambda: make_evil(w1_config(W1), spec, demos, diagnostics=False), None


def gridworld_evil():
    """The pipeline's own cpu-scale EvIL for online@gridworld-evil (diagnostics and distillation on), at k = max."""
    from evil.envs import make_env_from_config
    from evil.params import load_config
    from pipeline.judge import demos_of

    cfg = load_config(ROOT / "params.yaml")
    e = cfg.evil.gridworld
    spec = make_env_from_config(cfg.envs, "gridworld")
    demos, heldout = demos_of(spec, "train", "demos"), demos_of(spec, "train", "heldout")
    generation = (e.inner.max - e.inner.start) * e.inner.every  # the first generation at k = max
    # A fresh Evil per program (pipeline.methods._evil_for keeps one per config, with its traced generation).
    return lambda: make_evil(e, spec, demos, spec.train_params, heldout=heldout), generation


def compiled(build, epoch) -> Generations:
    ppo._update_epoch = epoch  # read when the generation is traced, i.e. while Generations lowers it
    try:
        return Generations(build())
    finally:
        ppo._update_epoch = BATCHED_EPOCH


def side_by_side(name: str, make, repeats: int, at: int | None = None) -> dict:
    build, generation = make()
    generation = generation if at is None else at
    progs = {"batched": compiled(build, BATCHED_EPOCH), "member": compiled(build, member_epoch)}
    fitness = {}
    for label, g in progs.items():  # one generation from the same state: do the two programs agree?
        g.run(generation)
        fitness[label] = np.asarray(g.row["fitness"])
    times = {label: [] for label in progs}
    for _ in range(repeats):  # alternate, so a drift of the machine's speed hits both alike
        for label, g in progs.items():
            times[label].append(g.run(generation))
    med = {label: float(np.median(ts)) for label, ts in times.items()}
    diff = float(np.max(np.abs(fitness["member"] - fitness["batched"])))
    print(f"\n## {name}: {jax.device_count()} device(s), generation {generation or 0}")
    for label, g in progs.items():
        runs = [round(t, 3) for t in times[label]]
        print(f"{label:8s} compile {g.compile_s:6.2f} s  s/gen {med[label]:.3f}  runs {runs}")
    print(f"member / batched: {med['member'] / med['batched']:.3f}; first generation's fitness, max |diff| {diff:.2e}")
    return dict(median=med, times=times, max_fitness_diff=diff)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--only", nargs="*", default=["W1", "gridworld"], choices=["W1", "gridworld"])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--generation", type=int, help="the generation (so k) to time; default: W1 0, gridworld k = max")
    args = ap.parse_args(argv)
    jax.config.update("jax_enable_compilation_cache", False)  # compile times are cold ones (pipeline/ turns it on)
    t = time.perf_counter()
    for name in args.only:
        side_by_side(name, {"W1": w1_evil, "gridworld": gridworld_evil}[name], args.repeats, args.generation)
    print(f"\n# took {time.perf_counter() - t:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
