"""What an ablation setting is, read from its effective EvIL config, and what it costs (issue 16; paper Fig. 4).

Every ablation is a setting of the one ES loop (`evil.es`): `EvilConfig` values, never forked code. This module
names what a setting *is* from the config it runs (`roles`: never from its name, so a setting cannot be filed
under the wrong role), counts the PPO updates a run spends (`planned_updates`) and finds how many generations a
setting gets at another setting's budget (`generations_for_budget`). Pure Python: no JAX.

Roles, per group:
  regulariser  "distill" (L1 distillation after every ES step), "l1" (fitness = CE + λ‖θ‖₁, no distillation),
               "distill+l1", "neither"
  schedule     "growing" (k = start + g // every, up to max), "fixed" (k = inner.fixed), "full" (inner.fixed at
               least the judge's training length: every member trained as long as the judge trains)
  warm_start   "pi0" (every inner loop from π₀), "previous" (π₀ ← the policy of the previous generation's mean),
               "every_w" (π₀ replaced every W > 1 generations), "bc" (π₀ the BC policy, never replaced)
"""

from __future__ import annotations

from evil.config import EvilConfig

GROUPS = ("regulariser", "schedule", "warm_start")
BUDGETS = ("own", "equal")  # equal: the reference's PPO updates (generations chosen to fit, at least one)


def regulariser(cfg: EvilConfig) -> str:
    if cfg.distill.enabled:
        return "distill+l1" if cfg.l1_lambda > 0 else "distill"
    return "l1" if cfg.l1_lambda > 0 else "neither"


def schedule(cfg: EvilConfig, judge_updates: int) -> str:
    if cfg.inner.fixed <= 0:
        return "growing"
    return "full" if min(cfg.inner.fixed, cfg.inner.max) >= judge_updates else "fixed"


def warm_start(cfg: EvilConfig) -> str:
    if cfg.init_policy == "bc":
        return "bc" if cfg.warm_start_every == 0 else "bc+every_w"
    return {0: "pi0", 1: "previous"}.get(cfg.warm_start_every, "every_w")


def roles(cfg: EvilConfig, judge_updates: int) -> dict[str, str]:
    """The setting's role in every group (`judge_updates`: the judge's PPO updates, which "full" matches)."""
    return {
        "regulariser": regulariser(cfg),
        "schedule": schedule(cfg, judge_updates),
        "warm_start": warm_start(cfg),
    }


def k_at(cfg: EvilConfig, generation: int) -> int:
    """PPO updates per inner loop at `generation` (`evil.es.Evil.inner_updates_at`, in plain Python)."""
    inner = cfg.inner
    if inner.fixed > 0:
        return min(inner.fixed, inner.max)
    return min(inner.start + generation // inner.every, inner.max)


def _run_updates(cfg: EvilConfig, generations: int) -> int:
    total = 0
    for g in range(generations):
        cost = k_at(cfg, g) + cfg.critic_warmup  # rollouts per inner loop
        total += cfg.population * cost
        if cfg.warm_start_every > 0 and (g + 1) % cfg.warm_start_every == 0:
            total += cost  # the warm start trains one more policy on the new mean
    return total


def planned_updates(cfg: EvilConfig, generations: int | None = None) -> int:
    """PPO updates (rollouts of `ppo.steps_per_update` env steps) that train in a run of `generations` (default
    `cfg.generations`): k (+ critic warm-up) per member per generation, every warm start, and every ES restart's
    generations up to selection. The diagnostic agents (ES mean, true and null reward) are not counted: they
    measure, they do not train; BC's fit for `init_policy: bc` uses no environment steps."""
    generations = cfg.generations if generations is None else generations
    total = _run_updates(cfg, generations)
    if cfg.restarts.count > 1:
        total += (cfg.restarts.count - 1) * _run_updates(cfg, min(cfg.restarts.select_at, generations))
    return total


def diagnostic_updates(cfg: EvilConfig, generations: int | None = None) -> int:
    """The three diagnostic agents' updates in the same run (what `inner_updates` adds to `planned_updates`)."""
    generations = cfg.generations if generations is None else generations
    per_run = lambda n: sum(3 * (k_at(cfg, g) + cfg.critic_warmup) for g in range(n))
    extra = (
        (cfg.restarts.count - 1) * per_run(min(cfg.restarts.select_at, generations)) if cfg.restarts.count > 1 else 0
    )
    return per_run(generations) + extra


def generations_for_budget(cfg: EvilConfig, budget: int) -> int:
    """The most generations whose `planned_updates` fit in `budget`; at least one (which may exceed it: the caller
    reports `planned_updates(cfg, 1) > budget` as over budget)."""
    g = 1
    while planned_updates(cfg, g + 1) <= budget:
        g += 1
    return g
