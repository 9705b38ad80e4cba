"""The EvIL algorithm (Algorithm 1), pure: ES over a genome pytree, PPO as the black box, cross-entropy as fitness.
Its host runner (chunks, restarts, checkpoints, resume, progress) is `evil.runner`. One generation, one compiled call:

    ask → vmapped PPO (every member from the SAME training key and the SAME initial policy π₀, for `num_inner`
        updates) → fitness per member → tell → L1 distillation of the new mean → distilled reward becomes the ES
        mean → every `warm_start_every` generations, π₀ ← the policy trained on the current mean reward.

* The genome is `{"reward": reward_params}`; extra entries (`"env"`, `"dynamics"`) may be added through
  `init_genome`, and reach the inner loop through `genome_to_env_params(genome, base_env_params)` (identity by
  default). Distillation and the L1 fitness only touch `genome["reward"]`.
* The inner-loop length (PPO updates per member; the metric `k`) is `inner.fixed` if > 0, else
  `min(inner.start + generation // inner.every, inner.max)`; it is traced, so a growing inner loop never recompiles.
* Randomness depends only on (run key, generation index): generation g uses `fold_in(key, g)`. Pass the same run
  key to every call.
* Options (`EvilConfig`): `init_policy` "random" | "bc" (π₀ a BC fit on the training demos, `make_bc(cfg.bc, ...)`,
  key from the init key); `critic_warmup` N (each inner loop first runs N value-only PPO updates on its reward);
  `fitness` "cross_entropy" | "cross_entropy_fixed_std" | "action_mse" (`evil.fitness.select_fitness`, π₀'s log-std
  reaches it as `data["log_std"]`); `obs_stats` "running" | "demos" (π₀'s statistics from the demos, then frozen).
* Diagnostics per generation (same training key, inner-loop length and π₀ as the population): the fitness of the
  ES mean's reward and of the TRUE reward (the bound on what that many PPO updates can reach), and their agents'
  true return; the fitness of the null reward R = 0: can the fitness tell the true reward from no reward at this
  length at all? (On Reacher at cpu scale it hardly can: `benchmarks/inner_loop_bound.py --rivals`.)

Metrics row per generation: `generation`, `k`, `fitness` (per member; a non-finite one is ranked last:
`evil.fitness_health`), `nonfinite_members`, `fitness_mean/min/max`, `l1_before` / `l1_after` (‖θ_reward‖₁ of the new
mean before / after distillation), `distill_mse`, `inner_updates` (cumulative rollouts of `ppo.steps_per_update` env
steps: each inner loop's k PPO updates + `critic_warmup` warm-up updates), `env_steps` (cumulative, float32; exact
int64 from `train_evil`); with diagnostics `mean_fitness`, `mean_true_return`, `true_fitness`, `true_reward_return`,
`null_fitness` (the fitnesses use the members' fitness function, with the mean's genome, its reward zeroed for the
null); with diagnostics and `heldout` demos also `mean_heldout_ce`, `true_heldout_ce`, `null_heldout_ce` (the same
three agents' cross-entropy on held-out demos of the same dynamics; nothing selects on them); with warm starts
`warm_started`. True returns are the last finished-episode average PPO saw.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any

import flax
import jax
import jax.numpy as jnp
from jax.flatten_util import ravel_pytree

from evil import sharding
from evil.baselines.bc import make_bc
from evil.config import EvilConfig
from evil.demos import Demonstrations
from evil.distill import demo_features, distill
from evil.envs import EnvSpec
from evil.fitness import FitnessFn, bc_cross_entropy, l1_norm, select_fitness
from evil.fitness_health import count_nonfinite, finite_fitness
from evil.obs_stats import masked_stats
from evil.ppo import Agent, init_agent, make_policy, make_train
from evil.rewards import LearnedReward
from evil.strategies import make_strategy


@flax.struct.dataclass
class EvilState:
    es_state: Any  # the evosax state; its `mean` is the flat genome mean
    pi0: Agent  # initial policy of every inner loop
    generation: jax.Array  # int32: generations completed
    inner_updates: jax.Array  # int32: PPO updates run so far (population + diagnostics + warm starts)


def identity_env_params(genome, base_env_params):  # the default hook: the genome holds no environment parameters
    return base_env_params


def flatten_genome(genome) -> jax.Array:
    """A genome as the flat vector the ES state holds (evosax flattens with this same `ravel_pytree`)."""
    return ravel_pytree(genome)[0]


def _strong(tree):
    """Drop weak types. evosax makes some leaves weak (`jnp.inf` fills, Open-ES's std from its schedule) and others
    strong after a tell; a state whose types change from call to call would compile a second program."""
    return jax.tree.map(lambda x: jnp.asarray(x, dtype=jnp.asarray(x).dtype), tree)


def _check_matches(what: str, demos: Demonstrations, spec: EnvSpec) -> None:
    """A ValueError unless `demos` have `spec`'s kind of actions and observation size."""
    kind = lambda discrete: "discrete" if discrete else "continuous"
    env = f"env {spec.name!r}"
    if demos.discrete != spec.discrete:
        raise ValueError(f"{what} have {kind(demos.discrete)} actions, {env} has {kind(spec.discrete)} ones")
    if demos.obs.shape[-1] != spec.obs_dim:
        raise ValueError(f"{what} have observations of size {demos.obs.shape[-1]}, {env} has {spec.obs_dim}")


def _last_finite(values: jax.Array, num_inner: jax.Array) -> jax.Array:
    """Last finite entry among the first `num_inner` (per-update PPO metrics are NaN when no episode ended)."""
    idx = jnp.arange(values.shape[-1])
    ok = jnp.isfinite(values) & (idx < num_inner)
    last = jnp.max(jnp.where(ok, idx, -1), axis=-1)
    return jnp.where(last >= 0, jnp.take_along_axis(values, jnp.maximum(last, 0)[..., None], -1)[..., 0], jnp.nan)


class Evil:
    """EvIL for one environment and one demonstration set. Build with `make_evil`.

    Public: `init(key)`, `generation(state, key)`, `run_chunk(state, key, n, stop=None)`, `inner_updates_at(g)`,
    `mean_genome(state)`, `evaluate_population(state, population, train_key, num_inner)`, `restore(state)`,
    `row_shapes`, and the parts they use (`reward`, `policy`, `strategy`, `es_params`, `ppo`, `fitness_fn`).
    `traces` counts how often each jitted entry point was traced (a Python side effect: it only runs while tracing).
    """

    def __init__(
        self,
        cfg: EvilConfig,
        spec: EnvSpec,
        demos: Demonstrations,
        env_params=None,
        *,
        fitness_fn: FitnessFn | None = None,
        init_genome: Callable[[jax.Array], dict] | None = None,
        genome_to_env_params: Callable[[dict, Any], Any] = identity_env_params,
        diagnostics: bool = True,
        heldout: Demonstrations | None = None,
    ):
        _check_matches("demonstrations", demos, spec)
        if heldout is not None:
            _check_matches("held-out demonstrations", heldout, spec)
        if cfg.population % 2:
            raise ValueError(f"population must be even (antithetic pairs), got {cfg.population}")
        if cfg.obs_stats == "demos" and not cfg.ppo.normalize_obs:
            raise ValueError("evil.obs_stats='demos' sets statistics that only ppo.normalize_obs: true uses")
        self.cfg, self.spec, self.ppo = cfg, spec, cfg.ppo
        self.diagnostics, self.genome_to_env_params = diagnostics, genome_to_env_params
        self.reward: LearnedReward = cfg.reward.build(spec)
        self.policy = make_policy(self.ppo, spec.action_dim, spec.discrete)
        self.fitness_fn = fitness_fn or select_fitness(cfg.fitness, cfg.l1_lambda, spec.discrete)
        self._init_genome = init_genome or (lambda key: {"reward": self.reward.init(key)})
        template = jax.eval_shape(self._init_genome, jax.random.PRNGKey(0))
        if "reward" not in template:
            raise ValueError(f"the genome must have a 'reward' entry, got keys {sorted(template)}")
        solution = jax.tree.map(lambda s: jnp.zeros(s.shape, s.dtype), template)
        self.strategy, self.es_params = make_strategy(cfg.strategy, cfg.population, solution, cfg.sigma, cfg.lr)
        inner = dict(
            max_updates=cfg.inner.max, critic_warmup=cfg.critic_warmup, freeze_obs_stats=cfg.obs_stats == "demos"
        )
        self.train = make_train(self.ppo, spec.env, self.reward, **inner)
        # The diagnostics' true-reward agent trains in the population's vmapped call: reward params (θ, use_true).
        self._train_or_true = make_train(self.ppo, spec.env, self.reward, or_true=True, **inner)
        self._bc = make_bc(cfg.bc, self.ppo, spec) if cfg.init_policy == "bc" else None
        features, weights = demo_features(self.reward, demos)
        # Demonstrations and env params are jit arguments, not constants baked into the program.
        self._data = {k: jnp.asarray(getattr(demos, k)) for k in ("obs", "actions", "next_obs", "mask")}
        self._data.update(features=features, feature_weights=weights)
        self._data["env_params"] = spec.train_params if env_params is None else env_params
        if heldout is not None:  # held-out (s, a) of the same dynamics: the diagnostics' cross-entropy off the fit
            self._data["heldout"] = {k: jnp.asarray(getattr(heldout, k)) for k in ("obs", "actions", "mask")}
        self.traces = {"generation": 0, "run_chunk": 0}
        self._generation_jit = jax.jit(self._generation_traced)
        self._run_chunk_jit = jax.jit(self._run_chunk_traced, static_argnums=2)
        self._init_jit = jax.jit(self._init)

    # --- pieces ---------------------------------------------------------------------------------------------
    @functools.cached_property
    def row_shapes(self) -> dict:
        """Shape and dtype of every entry of one generation's metrics row (traced once, nothing run)."""
        key = jax.random.PRNGKey(0)
        return jax.eval_shape(self._step, jax.eval_shape(self._init, key, self._data), key, self._data)[1]

    def inner_updates_at(self, generation) -> jax.Array:
        """PPO updates per inner loop at a (traced) generation index."""
        inner = self.cfg.inner
        if inner.fixed > 0:
            return jnp.asarray(min(inner.fixed, inner.max), jnp.int32)
        g = jnp.asarray(generation, jnp.int32)
        return jnp.minimum(inner.start + g // inner.every, inner.max).astype(jnp.int32)

    def mean_genome(self, state: EvilState) -> dict:
        return self.strategy.get_mean(state.es_state)

    def _with_mean(self, es_state, genome):
        return es_state.replace(mean=flatten_genome(genome))

    def negate_reward(self, state: EvilState) -> EvilState:
        """The state with the ES mean's reward replaced by its negation (-R); the rest of the genome as it is."""
        genome = self.mean_genome(state)
        genome = {**genome, "reward": self.reward.negated(genome["reward"])}
        return state.replace(es_state=self._with_mean(state.es_state, genome))

    def restore(self, state: EvilState) -> EvilState:
        """A state read back from a file (numpy leaves), on the devices with the types a computed one has."""
        return _strong(sharding.replicate(state))

    def _init(self, key, data):
        k_genome, k_pi0, k_es = jax.random.split(key, 3)
        genome = self._init_genome(k_genome)
        es_state = self.strategy.init(k_es, genome, self.es_params)
        pi0 = init_agent(self.ppo, k_pi0, self.spec.obs_dim, self.spec.action_dim, self.spec.discrete)
        if self._bc is not None:  # BC's own obs statistics (its train split's) are kept: π₀ is the BC fit exactly
            obs, actions, next_obs, mask = (data[k] for k in ("obs", "actions", "next_obs", "mask"))
            demos = Demonstrations(obs, actions, next_obs, rewards=jnp.zeros(mask.shape), mask=mask)
            pi0 = self._bc(jax.random.split(k_pi0)[1], demos)[0]
        elif self.cfg.obs_stats == "demos":
            flat = lambda x: x.reshape((-1,) + x.shape[2:])
            pi0 = pi0.replace(obs_stats=masked_stats(flat(data["obs"]), flat(data["mask"])))
        zero = jnp.asarray(0, jnp.int32)
        return _strong(EvilState(es_state=es_state, pi0=pi0, generation=zero, inner_updates=zero))

    def init(self, key: jax.Array) -> EvilState:
        return self.restore(self._init_jit(key, self._data))  # placed as generations return it: one program for all

    def _member(self, genome, train_key, num_inner, pi0, data):
        """Train from π₀ on one genome's reward (and env params), return (fitness, true return of the agent).
        `genome` may be a pair (genome, use_true): where use_true, the agent trains on the env's own reward."""
        genome, use_true = genome if isinstance(genome, tuple) else (genome, None)
        env_params = self.genome_to_env_params(genome, data["env_params"])
        if not self.spec.discrete:  # π₀'s log-std, for the fixed-std fitness
            data = {**data, "log_std": pi0.params["params"]["log_std"]}
        if use_true is None:
            ts, m = self.train(train_key, genome["reward"], env_params, num_inner, pi0)
        else:
            ts, m = self._train_or_true(train_key, (genome["reward"], use_true), env_params, num_inner, pi0)
        fit = self.fitness_fn(self.policy, ts.agent, data, genome)
        held = data.get("heldout")
        held_ce = jnp.asarray(jnp.nan) if held is None else bc_cross_entropy(self.policy, ts.agent, held, genome)
        return fit, _last_finite(m["true_return"], num_inner), held_ce

    def evaluate_population(self, state: EvilState, population, train_key, num_inner, data=None):
        """(fitness, true return, held-out cross-entropy) of every member, all trained from `train_key` and
        `state.pi0`; the last is NaN unless EvIL was built with `heldout` demos. Pure."""
        data = self._data if data is None else data
        # vmapped over the members; on several devices split evenly among them (one device: a plain vmap).
        return sharding.map_population(self._member, population, train_key, num_inner, state.pi0, data)

    def _distill_mean(self, genome, data):
        d = self.cfg.distill
        l1_before = l1_norm(genome["reward"])
        if not (d.enabled and d.steps > 0):
            return genome, dict(l1_before=l1_before, l1_after=l1_before, distill_mse=jnp.asarray(0.0))
        # Algorithm 1: a fresh copy initialised at the new mean, fitted to the new mean with an L1 penalty.
        reward, w = genome["reward"], data["feature_weights"]
        params, info = distill(self.reward, reward, reward, data["features"], d.steps, d.lr, d.l1, w, d.optimizer)
        stats = dict(l1_before=info["l1_before"], l1_after=info["l1_after"], distill_mse=info["mse"])
        return {**genome, "reward": params}, stats

    def _diagnostics(self, mean):
        """The generation's reference agents, trained like members (same key, π₀ and length) in the population's
        vmapped call: the ES mean's, the TRUE reward's and the null reward R = 0's (PPO only drifts: the fitness
        can steer the ES to the true reward only where the true reward's fitness beats the null's by more than the
        members' spread). -> (their genomes stacked, their use_true flags)."""
        null = {**mean, "reward": jax.tree.map(jnp.zeros_like, mean["reward"])}
        return jax.tree.map(lambda *g: jnp.stack(g), mean, mean, null), jnp.asarray([False, True, False])

    def _warm_start(self, pi0, generation, genome, warm_key, num_inner, data):
        """(π₀, warm started?): every `warm_start_every` generations, the policy trained from π₀ on `genome`."""
        due = (generation + 1) % self.cfg.warm_start_every == 0

        def warm(pi0):
            env_params = self.genome_to_env_params(genome, data["env_params"])
            return self.train(warm_key, genome["reward"], env_params, num_inner, pi0)[0].agent

        return jax.lax.cond(due, warm, lambda p: p, pi0), due

    # --- one generation -------------------------------------------------------------------------------------
    def _step(self, state: EvilState, key, data):
        g = state.generation
        k_ask, k_train, k_tell, k_warm = jax.random.split(jax.random.fold_in(key, g), 4)
        num_inner = self.inner_updates_at(g)
        pop_size, mean = self.cfg.population, self.mean_genome(state)
        population, es_state = self.strategy.ask(k_ask, state.es_state, self.es_params)
        batch = population
        if self.diagnostics:  # the reference agents ride along as three more members
            extra, use_true = self._diagnostics(mean)
            batch = jax.tree.map(lambda p, e: jnp.concatenate([p, e]), population, extra)
            batch = (batch, jnp.concatenate([jnp.zeros(pop_size, bool), use_true]))
        fit_all, ret_all, held_all = self.evaluate_population(state, batch, k_train, num_inner, data)
        fitness = fit_all[:pop_size]  # as trained (NaN where PPO diverged); the ES ranks a non-finite one last
        es_state, _ = self.strategy.tell(k_tell, population, finite_fitness(fitness), es_state, self.es_params)
        new_mean, dstats = self._distill_mean(self.strategy.get_mean(es_state), data)
        es_state = self._with_mean(es_state, new_mean)

        cost = num_inner + self.cfg.critic_warmup  # rollouts per inner loop
        updates = pop_size * cost
        row = dict(generation=g, k=num_inner, fitness=fitness, nonfinite_members=count_nonfinite(fitness), **dstats)
        row.update(fitness_mean=jnp.mean(fitness), fitness_min=jnp.min(fitness), fitness_max=jnp.max(fitness))
        if self.diagnostics:
            fit, ret = fit_all[pop_size:], ret_all[pop_size:]
            row.update(mean_fitness=fit[0], mean_true_return=ret[0], true_fitness=fit[1], true_reward_return=ret[1])
            row.update(null_fitness=fit[2])
            if "heldout" in data:  # the same three agents' cross-entropy on held-out demos (no selection on it)
                held = held_all[pop_size:]
                row.update(mean_heldout_ce=held[0], true_heldout_ce=held[1], null_heldout_ce=held[2])
            updates = updates + 3 * cost

        pi0 = state.pi0
        if self.cfg.warm_start_every > 0:
            pi0, due = self._warm_start(pi0, g, new_mean, k_warm, num_inner, data)
            updates = updates + jnp.where(due, cost, 0)
            row["warm_started"] = due
        inner_updates = state.inner_updates + updates
        row.update(
            inner_updates=inner_updates,
            # float32 for plotting; `train_evil` also returns the exact int64 count.
            env_steps=inner_updates.astype(jnp.float32) * self.ppo.steps_per_update,
        )
        new_state = EvilState(es_state=es_state, pi0=pi0, generation=g + 1, inner_updates=inner_updates)
        return _strong(new_state), row

    def _generation_traced(self, state, key, data):
        self.traces["generation"] += 1
        return self._step(state, key, data)

    def generation(self, state: EvilState, key: jax.Array) -> tuple[EvilState, dict]:
        """One generation as one compiled call. `key` is the run key (the same every call)."""
        return self._generation_jit(state, key, self._data)

    def _run_chunk_traced(self, state, key, n, stop, data):
        self.traces["run_chunk"] += 1
        if stop is None:
            return jax.lax.scan(lambda s, _: self._step(s, key, data), state, None, length=n)
        skipped = jax.tree.map(lambda s: jnp.zeros(s.shape, s.dtype), self.row_shapes)

        def body(s, _):
            # Generations at or past `stop` leave the state as it is: one compiled chunk serves a ragged end.
            s, row = jax.lax.cond(s.generation < stop, lambda s: self._step(s, key, data), lambda s: (s, skipped), s)
            return s, row

        return jax.lax.scan(body, state, None, length=n)

    def run_chunk(self, state: EvilState, key: jax.Array, n: int, stop=None) -> tuple[EvilState, dict]:
        """`n` generations in one compiled call (lax.scan); rows stacked on a leading axis of length n.

        With `stop` (traced, so any value reuses the program), generations with index >= stop are skipped: the
        state is left as it is and their rows are zeros; `state.generation` after the call says how many ran.
        """
        stop = None if stop is None else jnp.asarray(stop, jnp.int32)
        return self._run_chunk_jit(state, key, int(n), stop, self._data)


def make_evil(cfg: EvilConfig, spec: EnvSpec, demos: Demonstrations, env_params=None, **options) -> Evil:
    """Build EvIL for `spec` (trained on `env_params`, default `spec.train_params`) from `demos`.

    `options` are `Evil`'s keywords: `fitness_fn` (default `select_fitness(cfg.fitness, cfg.l1_lambda)`: `fitness`,
    + `l1_lambda`·‖θ‖₁ when that is > 0), `init_genome`, `genome_to_env_params`, `diagnostics`, `heldout`.
    """
    return Evil(cfg, spec, demos, env_params, **options)
