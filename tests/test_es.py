"""EvIL outer loop on a problem that must work: a 3-context bandit whose expert always takes a known action.

Obs = [one-hot context (3), one-hot last action (3)]; one step per episode; the next observation shows the action
taken, so a state-only reward of the next observation can pay for the expert's choice. True reward: 1 for
the expert's action `(context + 1) % 3`.
"""

import dataclasses
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from flax import struct
from gymnax.environments import environment, spaces

from evil.baselines.bc import BCConfig
from evil.config import STRATEGIES, DistillConfig, EvilConfig, InnerLoopConfig, RestartConfig, RewardNetConfig
from evil.demos import rollout
from evil.envs import EnvSpec
from evil.es import flatten_genome, make_evil
from evil.evaluate import demos_cross_entropy
from evil.fitness import cross_entropy_fixed_std
from evil.fitness_health import FLAT_GENERATIONS, FitnessHealthError
from evil.ppo import PPOConfig, make_train
from evil.rewards import make_learned_reward
from evil.runner import selection_scores, start_plan, train_evil
from evil.strategies import make_strategy

CONTEXTS, ACTIONS = 3, 3


@struct.dataclass
class BanditState(environment.EnvState):
    context: jax.Array
    time: int


@struct.dataclass
class BanditParams(environment.EnvParams):
    max_steps_in_episode: int = 1


def expert_action(context):
    return (context + 1) % ACTIONS


class ContextBandit(environment.Environment):
    def __eq__(self, other):
        return type(other) is type(self)

    def __hash__(self):
        return hash(type(self))

    @property
    def default_params(self):
        return BanditParams()

    def _obs(self, context, action):
        last = jnp.where(action >= 0, jax.nn.one_hot(action, ACTIONS), jnp.zeros(ACTIONS))
        return jnp.concatenate([jax.nn.one_hot(context, CONTEXTS), last])

    def reset_env(self, key, params):
        context = jax.random.randint(key, (), 0, CONTEXTS)
        return self._obs(context, -1), BanditState(context=context, time=0)

    def step_env(self, key, state, action, params):
        reward = (action == expert_action(state.context)).astype(jnp.float32)
        return self._obs(state.context, action), state.replace(time=state.time + 1), reward, jnp.asarray(True), {}

    def action_space(self, params=None):
        return spaces.Discrete(ACTIONS)

    def observation_space(self, params):
        return spaces.Box(0.0, 1.0, (CONTEXTS + ACTIONS,), jnp.float32)


def cfg(**overrides) -> EvilConfig:
    base = EvilConfig(
        population=16,
        sigma=0.1,
        lr=0.1,
        chunk=10,
        inner=InnerLoopConfig(fixed=2, max=4),
        distill=DistillConfig(enabled=True, steps=20, lr=1e-3, l1=1e-4),
        reward=RewardNetConfig(hidden=8, layers=1),
        ppo=PPOConfig(
            num_envs=32, num_steps=2, num_minibatches=2, update_epochs=2, lr=0.05, hidden=16, layers=1, ent_coef=0.0
        ),
    )
    return dataclasses.replace(base, **overrides)


@pytest.fixture(scope="module")
def bandit():
    env = ContextBandit()
    params = env.default_params
    spec = EnvSpec("bandit", env, params, params, True, CONTEXTS + ACTIONS, ACTIONS)
    act = lambda key, obs, state: expert_action(state.context)
    demos = jax.jit(lambda k: rollout(env, params, act, k, 32, horizon=1))(jax.random.PRNGKey(0))
    return spec, demos


@pytest.fixture(scope="module")
def learner(bandit):
    """Fixed k = 2, chunks of 10 generations, a warm start every 20 (once a decent reward exists: warm-starting
    from an early random reward makes π₀ confidently wrong and CE climbs), no diagnostics (one PPO program)."""
    spec, demos = bandit
    c = cfg(warm_start_every=20)
    return make_evil(c, spec, demos, diagnostics=False), c


@pytest.fixture(scope="module")
def growing(bandit):
    """k = 1, 2, 3, 4, 4, ...; diagnostics on; warm start every 2 generations."""
    spec, demos = bandit
    c = cfg(inner=InnerLoopConfig(start=1, every=1, max=4), warm_start_every=2)
    return make_evil(c, spec, demos)


def test_es_decreases_cross_entropy_on_the_bandit(bandit, learner):
    spec, demos = bandit
    evil, c = learner
    state, rows = train_evil(c, spec, demos, jax.random.PRNGKey(0), 40, evil=evil)
    f = rows["fitness_mean"]
    first, last = f[:5].mean(), f[-5:].mean()
    # Random rewards push PPO toward arbitrary actions (CE above log 3); the evolved one toward the expert's.
    assert last < first - 0.4, (first, last)
    assert last < np.log(ACTIONS) - 0.2, (first, last)
    # The recovered reward pays most for the expert's action in most contexts.
    mean = evil.mean_genome(state)["reward"]
    ctx = jnp.repeat(jnp.eye(CONTEXTS), ACTIONS, axis=0)
    act = jnp.tile(jnp.eye(ACTIONS), (CONTEXTS, 1))
    values = np.asarray(evil.reward.values(mean, jnp.concatenate([ctx, act], -1))).reshape(CONTEXTS, ACTIONS)
    hits = (values.argmax(1) == np.asarray(expert_action(jnp.arange(CONTEXTS)))).sum()
    assert hits >= 2, values


def test_one_program_across_generations_and_growing_k(growing):
    evil = growing
    state0 = evil.init(jax.random.PRNGKey(1))
    key = jax.random.PRNGKey(2)
    pi0_leaf = lambda s: np.asarray(jax.tree.leaves(s.pi0.params)[0])
    state, rows, pi0s = state0, [], []
    for _ in range(6):
        state, row = evil.generation(state, key)
        rows.append(jax.device_get(row))
        pi0s.append(pi0_leaf(state))
        if len(rows) == 1:
            traces = evil.traces["generation"]
    # π₀ is kept after generation 0 and replaced by the warm-started policy after generation 1.
    np.testing.assert_array_equal(pi0s[0], pi0_leaf(state0))
    assert not np.array_equal(pi0s[1], pi0s[0])
    np.testing.assert_array_equal(pi0s[2], pi0s[1])
    assert [int(r["k"]) for r in rows] == [1, 2, 3, 4, 4, 4]
    assert evil.traces["generation"] == traces
    assert evil._generation_jit._cache_size() == 1
    # Env-step accounting: population + 3 diagnostics per generation, + one warm start every 2nd generation.
    ks = np.array([1, 2, 3, 4, 4, 4])
    warm = np.array([0, 1, 0, 1, 0, 1])
    expected = np.cumsum((16 + 3) * ks + warm * ks)
    np.testing.assert_array_equal([int(r["inner_updates"]) for r in rows], expected)
    np.testing.assert_array_equal([bool(r["warm_started"]) for r in rows], warm.astype(bool))
    assert int(state.generation) == 6
    for r in rows:
        assert np.isfinite([r["fitness_mean"], r["mean_fitness"], r["true_fitness"], r["null_fitness"]]).all()
        assert r["l1_after"] < r["l1_before"]
        assert r["fitness_min"] <= r["fitness_mean"] <= r["fitness_max"]
    # The bound: k PPO updates on the true reward already beat a uniform policy.
    assert rows[-1]["true_fitness"] < np.log(ACTIONS)


def test_null_reward_diagnostic_shows_whether_the_fitness_can_discriminate(bandit):
    """With π₀ kept, k updates on R = 0 move the policy somewhere arbitrary (its advantages are only value-fit noise,
    which PPO normalises to unit scale, so no reward is not no update), while the true reward moves it to the
    expert: on this problem the fitness tells them apart at every generation."""
    spec, demos = bandit
    evil = make_evil(cfg(inner=InnerLoopConfig(start=1, every=1, max=4)), spec, demos)
    state, key, rows = evil.init(jax.random.PRNGKey(1)), jax.random.PRNGKey(2), []
    for _ in range(4):
        state, row = evil.generation(state, key)
        rows.append(jax.device_get(row))
    null = np.array([r["null_fitness"] for r in rows])
    true = np.array([r["true_fitness"] for r in rows])
    assert (true < null - 0.4).all(), (true, null)
    # A zero reward trains differently from the ES mean's, so the null is its own agent, not a copy.
    assert not np.allclose(null, [r["mean_fitness"] for r in rows])


def test_reference_agents_ride_in_the_population_call_and_are_their_own_trainings(bandit):
    """The true- and null-reward agents train inside the population's vmapped call (reward params (θ, use_true));
    each must be the agent its own training gives: PPO on the env's reward / on R = 0, same key, π₀ and k."""
    spec, demos = bandit
    evil = make_evil(cfg(inner=InnerLoopConfig(start=3, every=1, max=3)), spec, demos)
    state, key = evil.init(jax.random.PRNGKey(1)), jax.random.PRNGKey(2)
    _, row = evil.generation(state, key)
    k_train = jax.random.split(jax.random.fold_in(key, 0), 4)[1]  # `_step`'s training key at generation 0
    mean, env_params = evil.mean_genome(state), evil._data["env_params"]
    null = {**mean, "reward": jax.tree.map(jnp.zeros_like, mean["reward"])}
    true_train = make_train(evil.ppo, spec.env, None, max_updates=3)
    true_agent = jax.jit(lambda: true_train(k_train, None, env_params, 3, state.pi0)[0].agent)()
    null_agent = jax.jit(lambda: evil.train(k_train, null["reward"], env_params, 3, state.pi0)[0].agent)()
    fitness = lambda agent, genome: float(evil.fitness_fn(evil.policy, agent, evil._data, genome))
    np.testing.assert_allclose(float(row["true_fitness"]), fitness(true_agent, mean), rtol=1e-5)
    np.testing.assert_allclose(float(row["null_fitness"]), fitness(null_agent, null), rtol=1e-5)
    assert abs(float(row["true_fitness"]) - float(row["null_fitness"])) > 1e-3  # two different agents


def test_heldout_cross_entropy_is_the_reference_agents_on_other_demos_and_changes_nothing_else(bandit):
    """With `heldout` demos the three reference agents are also scored on them. Scored on the training demos
    themselves it must equal their fitness (CE, no L1); on a fresh set it differs; every other number of the
    generation is bit-identical to a run without it; a held-out set of another env is refused."""
    spec, demos = bandit
    fresh = jax.jit(
        lambda k: rollout(spec.env, spec.train_params, lambda key, o, s: expert_action(s.context), k, 32, horizon=1)
    )(jax.random.PRNGKey(9))
    c = cfg(inner=InnerLoopConfig(start=2, every=1, max=3))
    rows = {}
    for name, held in (("none", None), ("same", demos), ("fresh", fresh)):
        evil = make_evil(c, spec, demos, heldout=held)
        state, key = evil.init(jax.random.PRNGKey(1)), jax.random.PRNGKey(2)
        state, row = evil.run_chunk(state, key, 2)
        rows[name] = jax.device_get(row)
    assert not any("heldout" in k for k in rows["none"])
    for k, v in rows["none"].items():
        np.testing.assert_array_equal(rows["fresh"][k], v, err_msg=k)
    for agent in ("mean", "true", "null"):
        np.testing.assert_allclose(rows["same"][f"{agent}_heldout_ce"], rows["same"][f"{agent}_fitness"], rtol=1e-6)
        assert np.all(np.isfinite(rows["fresh"][f"{agent}_heldout_ce"]))
    assert not np.allclose(rows["fresh"]["mean_heldout_ce"], rows["fresh"]["mean_fitness"])
    wrong = fresh.replace(obs=fresh.obs[..., :4], next_obs=fresh.next_obs[..., :4])
    with pytest.raises(ValueError, match="held-out demonstrations.*size 4.*'bandit'"):
        make_evil(c, spec, demos, heldout=wrong)


def test_members_share_the_training_key_and_pi0(growing):
    evil = growing
    state = evil.init(jax.random.PRNGKey(3))
    population, _ = evil.strategy.ask(jax.random.PRNGKey(4), state.es_state, evil.es_params)
    flat = jax.vmap(flatten_genome)(population)
    half = evil.cfg.population // 2
    # Antithetic: member i and i + P/2 are mean ± σz.
    mirrored = np.asarray(flat[:half] + flat[half:])
    np.testing.assert_allclose(
        mirrored, np.broadcast_to(2 * np.asarray(state.es_state.mean), mirrored.shape), atol=1e-5
    )
    # With σ = 0 every member is the mean: equal fitness for all (and the mean's diagnostic) iff they were all
    # trained from the same key and the same π₀. A different run key must change that fitness.
    frozen = state.replace(es_state=state.es_state.replace(std=jnp.zeros_like(state.es_state.std)))
    fits = []
    for key in (jax.random.PRNGKey(5), jax.random.PRNGKey(6)):
        _, row = evil.generation(frozen, key)
        f = np.asarray(row["fitness"])
        assert np.all(f == f[0]) and f[0] == float(row["mean_fitness"]), f
        fits.append(f[0])
    assert fits[0] != fits[1]


def test_same_seed_same_metrics_and_resume_is_bit_identical(bandit, learner, tmp_path):
    spec, demos = bandit
    evil, c = learner
    key, gens = jax.random.PRNGKey(7), 25  # chunks of 10, 10 and a ragged 5; a warm start at generation 19
    final, full = train_evil(c, spec, demos, key, gens, evil=evil)
    assert len(full["k"]) == gens and list(full["generation"]) == list(range(gens))
    assert np.flatnonzero(full["warm_started"]).tolist() == [19]
    assert full["env_steps"].dtype == np.int64
    np.testing.assert_array_equal(full["env_steps"], np.cumsum(16 * full["k"] + full["warm_started"] * full["k"]) * 64)
    again, repeat = train_evil(c, spec, demos, key, gens, evil=evil)
    for name in full:
        np.testing.assert_array_equal(repeat[name], full[name], err_msg=name)

    class Interrupt(Exception):
        pass

    def stop_after_first(done, rows, state):
        assert done == 10 and len(rows["k"]) == 10
        raise Interrupt

    ckpt = tmp_path / "evil.msgpack"
    with pytest.raises(Interrupt):
        train_evil(c, spec, demos, key, gens, on_chunk=stop_after_first, checkpoint=ckpt, evil=evil)
    # The resumed run starts from generation 10 (state, π₀ and ES optimiser state all from the file; generation
    # keys from (key, index) only) and ends exactly where the uninterrupted run did.
    seen = []
    resumed, metrics = train_evil(
        c, spec, demos, key, gens, on_chunk=lambda d, r, s: seen.append(d), checkpoint=ckpt, evil=evil
    )
    assert seen == [20, 25]
    assert set(metrics) == set(full)
    for name in full:
        np.testing.assert_array_equal(metrics[name], full[name], err_msg=name)
    for a, b in zip(jax.tree.leaves(resumed), jax.tree.leaves(final), strict=True):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    # Ragged last chunks, repeated runs and the restored state all reuse one program.
    assert evil.traces["run_chunk"] == 1 and evil._run_chunk_jit._cache_size() == 1
    # Another seed gives another run.
    _, other = train_evil(c, spec, demos, jax.random.PRNGKey(8), gens, evil=evil)
    assert not np.array_equal(other["fitness"], full["fitness"])
    # A checkpoint never silently resumes under other settings.
    other_cfg = dataclasses.replace(c, sigma=0.2)
    with pytest.raises(ValueError, match="different config"):
        train_evil(other_cfg, spec, demos, key, gens, checkpoint=ckpt)
    with pytest.raises(ValueError, match="another config"):
        train_evil(other_cfg, spec, demos, key, gens, evil=evil)


def test_a_damaged_checkpoint_is_discarded_and_the_run_starts_afresh(bandit, learner, tmp_path, capsys):
    spec, demos = bandit
    evil, c = learner
    key, gens = jax.random.PRNGKey(9), 10
    _, full = train_evil(c, spec, demos, key, gens, evil=evil)
    ckpt = tmp_path / "evil.msgpack"
    ckpt.write_bytes(b"\x93torn")
    _, again = train_evil(c, spec, demos, key, gens, checkpoint=ckpt, evil=evil)
    assert f"discarding the damaged checkpoint {ckpt}" in capsys.readouterr().err
    for name in full:
        np.testing.assert_array_equal(again[name], full[name], err_msg=name)


def test_restarts_keep_the_start_with_the_best_fitness_and_count_every_start(bandit, learner, tmp_path):
    spec, demos = bandit
    single_evil, single = learner
    c = dataclasses.replace(single, restarts=RestartConfig(count=3, select_at=10, window=4))
    evil = make_evil(c, spec, demos, diagnostics=False)
    key, gens = jax.random.PRNGKey(3), 25
    final, hist = train_evil(c, spec, demos, key, gens, evil=evil)
    # Each start is the one-start run from its own key; the kept one is the lowest mean fitness over the window.
    keys = [start_plan(c, key, i) for i in range(3)]
    assert keys[0][0] is key and not any(negated for _, negated in keys)
    alone = [train_evil(single, spec, demos, k, gens, evil=single_evil)[1] for k, _ in keys]
    expected = np.stack([a["fitness_mean"][:10] for a in alone], axis=1)
    np.testing.assert_array_equal(hist["start_fitness"][:10], expected)
    assert np.isnan(hist["start_fitness"][10:]).all()
    scores = expected[6:10].mean(axis=0)
    kept = int(np.argmin(scores))
    assert len(set(scores.tolist())) == 3 and (hist["start"] == kept).all()
    np.testing.assert_array_equal(selection_scores(hist["start_fitness"], 4), scores)
    # ...and goes on exactly as it would have alone, while every start's PPO updates are counted.
    for name in ("fitness", "fitness_mean", "k", "l1_after", "warm_started"):
        np.testing.assert_array_equal(hist[name], alone[kept][name], err_msg=name)
    others = sum(int(alone[i]["inner_updates"][9]) for i in range(3) if i != kept)
    np.testing.assert_array_equal(hist["inner_updates"][:10], sum(a["inner_updates"][:10] for a in alone))
    np.testing.assert_array_equal(hist["inner_updates"][10:], alone[kept]["inner_updates"][10:] + others)
    assert int(final.inner_updates) == int(hist["inner_updates"][-1])
    # A diverged start never wins.
    assert selection_scores(np.array([[np.nan, 2.0], [np.inf, 2.0]]), 2).tolist() == [np.inf, 2.0]

    # Interrupted inside the second start, then after selection: each resume ends where the full run did.
    class Interrupt(Exception):
        pass

    ckpt, calls = tmp_path / "evil.msgpack", []

    def interrupt_at(n):
        def on_chunk(done, rows, state):
            calls.append(done)
            if len(calls) == n:
                raise Interrupt

        return on_chunk

    with pytest.raises(Interrupt):  # start 0: 10; start 1: 10 <- here
        train_evil(c, spec, demos, key, gens, on_chunk=interrupt_at(2), checkpoint=ckpt, evil=evil)
    assert Path(f"{ckpt}.start0").exists() and not ckpt.exists()
    calls.clear()
    with pytest.raises(Interrupt):  # start 2: 10, then the kept start's 20 <- here
        train_evil(c, spec, demos, key, gens, on_chunk=interrupt_at(2), checkpoint=ckpt, evil=evil)
    assert ckpt.exists() and not list(tmp_path.glob("*.start*"))
    calls.clear()
    resumed, again = train_evil(c, spec, demos, key, gens, on_chunk=interrupt_at(0), checkpoint=ckpt, evil=evil)
    assert calls == [25] and set(again) == set(hist)
    for name in hist:
        np.testing.assert_array_equal(again[name], hist[name], err_msg=name)
    for a, b in zip(jax.tree.leaves(resumed), jax.tree.leaves(final), strict=True):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    assert evil._run_chunk_jit._cache_size() == 1


def test_mirrored_starts_begin_from_the_negated_reward_with_the_same_keys(bandit, learner):
    spec, demos = bandit
    single_evil, single = learner
    c = dataclasses.replace(single, restarts=RestartConfig(count=4, select_at=5, window=2, mirror=True))
    key = jax.random.PRNGKey(5)
    plan = [start_plan(c, key, i) for i in range(4)]
    assert [negated for _, negated in plan] == [False, True, False, True]
    assert plan[0][0] is key and plan[1][0] is key and np.array_equal(plan[2][0], plan[3][0])
    assert not np.array_equal(plan[0][0], plan[2][0])
    evil = make_evil(c, spec, demos, diagnostics=False)
    state = evil.init(jax.random.split(key)[0])
    flipped = evil.negate_reward(state)
    features = jnp.asarray(demos.next_obs.reshape(-1, spec.obs_dim))
    r, r_neg = (evil.reward.values(evil.mean_genome(s)["reward"], features) for s in (state, flipped))
    np.testing.assert_array_equal(np.asarray(r_neg), -np.asarray(r))
    assert float(jnp.abs(r).max()) > 0 and jax.tree.structure(flipped) == jax.tree.structure(state)
    _, hist = train_evil(c, spec, demos, key, 8, evil=evil)
    _, first = train_evil(single, spec, demos, key, 5, evil=single_evil)
    np.testing.assert_array_equal(hist["start_fitness"][:5, 0], first["fitness_mean"])  # start 0: the plain run
    assert not np.array_equal(hist["start_fitness"][:5, 1], first["fitness_mean"])  # its mirror: another run
    assert int(hist["start"][0]) == int(np.argmin(hist["start_fitness"][3:5].mean(axis=0)))


def test_genome_takes_extra_entries_and_requires_a_reward(bandit):
    spec, demos = bandit
    c = cfg()
    reward = make_learned_reward(spec.obs_dim, spec.action_dim, spec.discrete, c.reward.hidden, c.reward.layers)
    init_genome = lambda key: {"reward": reward.init(key), "env": {"gravity": jnp.asarray(9.8)}}
    evil = make_evil(c, spec, demos, init_genome=init_genome, genome_to_env_params=lambda g, base: base)
    mean = evil.mean_genome(evil.init(jax.random.PRNGKey(0)))
    assert sorted(mean) == ["env", "reward"] and float(mean["env"]["gravity"]) == pytest.approx(9.8)
    n_reward = sum(x.size for x in jax.tree.leaves(mean["reward"]))
    assert evil.strategy.num_dims == n_reward + 1  # the env entry is evolved with the reward
    with pytest.raises(ValueError, match="'reward' entry"):
        make_evil(c, spec, demos, init_genome=lambda key: {"env": jnp.zeros(1)})
    with pytest.raises(ValueError, match="observations of size"):
        make_evil(c, spec, demos.replace(obs=demos.obs[..., :2]))


@pytest.mark.parametrize("name", STRATEGIES)
def test_strategies_by_name_minimise_a_quadratic(name):
    solution = {"reward": {"w": jnp.zeros(4), "b": jnp.zeros(2)}}
    es, params = make_strategy(name, 8, solution, sigma=0.3, lr=0.1)
    target = jnp.arange(6.0) / 6

    def loss(x):
        return jnp.sum((flatten_genome(x) - target) ** 2)

    @jax.jit
    def run(key):
        state = es.init(key, solution, params)

        def body(state, key):
            k1, k2 = jax.random.split(key)
            pop, state = es.ask(k1, state, params)
            state, _ = es.tell(k2, pop, jax.vmap(loss)(pop), state, params)
            return state, None

        state, _ = jax.lax.scan(body, state, jax.random.split(key, 60))
        return es.init(key, solution, params).std, loss(es.get_mean(state))

    std0, final = run(jax.random.PRNGKey(0))
    np.testing.assert_allclose(np.asarray(std0), 0.3, rtol=1e-6)
    assert float(final) < 0.5 * float(loss(solution)), (name, float(final))
    with pytest.raises(ValueError, match="unknown ES strategy"):
        make_strategy("nope", 8, solution, 0.1, 0.1)


# --- options: π₀ by BC, critic warm-up, fixed-std fitness, demo statistics --------------------------------------
TARGETS = jnp.asarray([-0.6, 0.1, 0.7])


class ContinuousBandit(ContextBandit):
    """The bandit with a 1-d action in [-1, 1]: the expert plays TARGETS[context]; reward −(a − target)²."""

    def reset_env(self, key, params):
        context = jax.random.randint(key, (), 0, CONTEXTS)
        return jax.nn.one_hot(context, CONTEXTS), BanditState(context=context, time=0)

    def step_env(self, key, state, action, params):
        reward = -((action[0] - TARGETS[state.context]) ** 2)
        obs = jax.nn.one_hot(state.context, CONTEXTS)
        return obs, state.replace(time=state.time + 1), reward, jnp.asarray(True), {}

    def action_space(self, params=None):
        return spaces.Box(-1.0, 1.0, (1,), jnp.float32)

    def observation_space(self, params):
        return spaces.Box(0.0, 1.0, (CONTEXTS,), jnp.float32)


@pytest.fixture(scope="module")
def continuous_bandit():
    env = ContinuousBandit()
    params = env.default_params
    spec = EnvSpec("cbandit", env, params, params, False, CONTEXTS, 1)
    act = lambda key, obs, state: TARGETS[state.context][None]
    demos = jax.jit(lambda k: rollout(env, params, act, k, 32, horizon=1))(jax.random.PRNGKey(0))
    return spec, demos


def test_bc_initial_policy_starts_far_closer_to_the_expert_than_a_random_one(bandit):
    spec, demos = bandit
    key = jax.random.PRNGKey(0)
    ce = lambda evil: float(demos_cross_entropy(evil.policy, evil.init(key).pi0, demos))
    random_ce = ce(make_evil(cfg(), spec, demos, diagnostics=False))
    bc = make_evil(cfg(init_policy="bc", bc=BCConfig(lr=0.05, epochs=60, patience=60)), spec, demos, diagnostics=False)
    bc_ce = ce(bc)
    assert random_ce > np.log(ACTIONS) - 0.05 and bc_ce < 0.3 * random_ce, (random_ce, bc_ce)
    # The fit's key comes from the init key: another init key, another fit (the demos stay jit arguments).
    other = bc.init(jax.random.PRNGKey(1)).pi0.params["params"]["actor"]
    assert not np.array_equal(jax.tree.leaves(other)[0], jax.tree.leaves(bc.init(key).pi0.params["params"]["actor"])[0])
    assert bc._init_jit._cache_size() == 1


def test_continuous_options_fixed_std_fitness_frozen_demo_stats_and_warmup_accounting(continuous_bandit):
    spec, demos = continuous_bandit
    ppo = dataclasses.replace(cfg().ppo, normalize_obs=True, init_log_std=-0.5)
    c = cfg(fitness="cross_entropy_fixed_std", obs_stats="demos", critic_warmup=1, ppo=ppo)
    evil = make_evil(c, spec, demos, diagnostics=False)
    state, key = evil.init(jax.random.PRNGKey(1)), jax.random.PRNGKey(2)
    # π₀'s statistics are the training demos' (valid steps).
    obs = np.asarray(demos.obs)[np.asarray(demos.mask)]
    np.testing.assert_allclose(np.asarray(state.pi0.obs_stats.mean), obs.mean(0), atol=1e-6)
    np.testing.assert_allclose(np.asarray(state.pi0.obs_stats.var), obs.var(0), atol=1e-6)
    new, row = evil.generation(state, key)
    # Budget: every member's inner loop is k = 2 PPO updates + 1 warm-up update, each one rollout.
    assert int(row["inner_updates"]) == 16 * (2 + 1) and int(new.inner_updates) == 48
    # Member 0 by hand: trained from π₀ with the generation's keys, its statistics are π₀'s (frozen), and its
    # fitness is the Gaussian NLL of its mean with π₀'s std.
    k_ask, k_train, _, _ = jax.random.split(jax.random.fold_in(key, 0), 4)
    population, _ = evil.strategy.ask(k_ask, state.es_state, evil.es_params)
    member = jax.tree.map(lambda x: x[0], population)
    env_params = evil._data["env_params"]
    agent = jax.jit(lambda: evil.train(k_train, member["reward"], env_params, 2, state.pi0)[0].agent)()
    for a, b in zip(jax.tree.leaves(agent.obs_stats), jax.tree.leaves(state.pi0.obs_stats), strict=True):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    data = {**evil._data, "log_std": state.pi0.params["params"]["log_std"]}
    np.testing.assert_allclose(
        float(row["fitness"][0]), float(cross_entropy_fixed_std(evil.policy, agent, data, member)), rtol=1e-5
    )
    with pytest.raises(ValueError, match="obs_stats='demos'.*normalize_obs"):
        make_evil(cfg(obs_stats="demos"), spec, demos)


def test_continuous_only_fitness_on_a_discrete_env_is_refused_naming_it(bandit):
    spec, demos = bandit
    for name in ("action_mse", "cross_entropy_fixed_std"):
        with pytest.raises(ValueError, match=f"evil.fitness='{name}' needs continuous actions"):
            make_evil(cfg(fitness=name), spec, demos)


# --- fitness health (evil.fitness_health): faults injected where the members' PPO results enter the ES ----------


def health_cfg(**overrides) -> EvilConfig:
    return cfg(population=4, chunk=2, **overrides)


def with_fitness(evil, fault):
    """`evil` whose members' fitness is `fault(fitness, state)` (traced) as PPO hands it to the ES."""
    evaluate = evil.evaluate_population

    def faulty(state, population, train_key, num_inner, data=None):
        fit, ret, held = evaluate(state, population, train_key, num_inner, data)
        return fault(fit, state), ret, held

    evil.evaluate_population = faulty
    return evil


def test_nonfinite_members_rank_last_are_counted_and_the_run_goes_on(bandit):
    spec, demos = bandit
    c, key, gens = health_cfg(), jax.random.PRNGKey(11), 3
    diverged = with_fitness(
        make_evil(c, spec, demos, diagnostics=False), lambda f, s: f.at[0].set(jnp.nan).at[1].set(-jnp.inf)
    )
    # The same run with members 0 and 1 given, by hand, one float32 step above the worst of the others.
    worst = lambda f: jnp.nextafter(jnp.max(f[2:]), jnp.inf)
    by_hand = with_fitness(make_evil(c, spec, demos, diagnostics=False), lambda f, s: f.at[:2].set(worst(f)))
    state, hist = train_evil(c, spec, demos, key, gens, evil=diverged)
    ref_state, ref = train_evil(c, spec, demos, key, gens, evil=by_hand)
    assert hist["nonfinite_members"].tolist() == [2] * gens and ref["nonfinite_members"].tolist() == [0] * gens
    # The rows keep the fitness as trained; the finite members' values are untouched.
    assert np.isnan(hist["fitness"][:, 0]).all() and np.isneginf(hist["fitness"][:, 1]).all()
    np.testing.assert_array_equal(hist["fitness"][:, 2:], ref["fitness"][:, 2:])
    # The ES saw both as the worst (evosax alone would rank NaN last but -inf first): its state is exactly the
    # by-hand run's, finite.
    for a, b in zip(jax.tree.leaves(state), jax.tree.leaves(ref_state), strict=True):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    assert np.isfinite(flatten_genome(diverged.mean_genome(state))).all()


def test_an_all_nonfinite_generation_stops_the_run_naming_the_knobs_and_keeps_the_last_good_checkpoint(
    bandit, tmp_path
):
    spec, demos = bandit
    c, key = health_cfg(), jax.random.PRNGKey(12)
    evil = with_fitness(
        make_evil(c, spec, demos, diagnostics=False),
        lambda f, s: jnp.where(s.generation >= 2, jnp.nan, f),  # generations 0-1 (the first chunk) healthy
    )
    ckpt, chunks = tmp_path / "evil.msgpack", []
    with pytest.raises(FitnessHealthError, match="generation 2: the fitness of every one of the 4") as err:
        train_evil(c, spec, demos, key, 6, on_chunk=lambda d, r, s: chunks.append(d), checkpoint=ckpt, evil=evil)
    assert all(k in str(err.value) for k in ("ppo.lr", "sigma", "reward.init_scale"))
    assert chunks == [2]  # the bad chunk is never reported...
    good = ckpt.read_bytes()
    with pytest.raises(FitnessHealthError):  # ...nor written: a rerun resumes from generation 2 and stops again
        train_evil(c, spec, demos, key, 6, on_chunk=lambda d, r, s: chunks.append(d), checkpoint=ckpt, evil=evil)
    assert chunks == [2] and ckpt.read_bytes() == good


def test_a_flat_fitness_for_several_generations_stops_the_run(bandit, tmp_path):
    spec, demos = bandit
    c, key = health_cfg(), jax.random.PRNGKey(13)
    # From generation 1 every member scores ln 3, as under sigma or reward.init_scale = 1e30.
    flat = lambda f, s: jnp.where(s.generation >= 1, jnp.full_like(f, np.log(ACTIONS)), f)
    evil = with_fitness(make_evil(c, spec, demos, diagnostics=False), flat)
    ckpt, chunks = tmp_path / "evil.msgpack", []
    on_chunk = lambda d, r, s: chunks.append(d)
    with pytest.raises(FitnessHealthError, match=rf"generations 1\.\.{FLAT_GENERATIONS}: .* same fitness") as err:
        train_evil(c, spec, demos, key, 8, on_chunk=on_chunk, checkpoint=ckpt, evil=evil)
    assert all(k in str(err.value) for k in ("ppo.lr", "sigma", "reward.init_scale"))
    # Generations 0-1 (flat for one generation: not yet an error) were checkpointed; 2-3 never were.
    assert chunks == [2] and ckpt.exists()
    good = ckpt.read_bytes()
    with pytest.raises(FitnessHealthError, match=r"generations 1\.\."):  # counted across the resume too
        train_evil(c, spec, demos, key, 8, on_chunk=on_chunk, checkpoint=ckpt, evil=evil)
    assert chunks == [2] and ckpt.read_bytes() == good


def test_start_selection_never_keeps_a_start_on_all_nonfinite_scores(bandit):
    spec, demos = bandit
    c = health_cfg(restarts=RestartConfig(count=2, select_at=2, window=1))
    # The members are healthy, the ES mean's own fitness (what selection scores) is NaN in every start.
    evil = with_fitness(make_evil(c, spec, demos), lambda f, s: f.at[c.population].set(jnp.nan))
    with pytest.raises(FitnessHealthError, match="start selection: every ES start"):
        train_evil(c, spec, demos, jax.random.PRNGKey(14), 4, evil=evil)
    assert selection_scores(np.full((4, 2), np.nan), 1).tolist() == [np.inf, np.inf]


def test_a_diverging_ppo_lr_stops_the_run_at_its_first_generation(bandit):
    # The case `evil.gridworld.ppo.lr=1e30` (NaN for every member, a reward saved anyway), on the bandit.
    spec, demos = bandit
    base = health_cfg()
    c = dataclasses.replace(base, ppo=dataclasses.replace(base.ppo, lr=1e30))
    with pytest.raises(FitnessHealthError, match="generation 0: the fitness of every one of the 4 ES members"):
        train_evil(c, spec, demos, jax.random.PRNGKey(0), 4)
