"""PPO's named pieces: GAE and the loss against hand-derived values, and probe environments (rejax style) whose
values are known in closed form, so a wrong bootstrap (through a termination, or not through a truncation)
fails them."""

import distrax
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from flax import struct
from gymnax.environments import environment, spaces

from evil.ppo import Batch, PPOConfig, Transition, gae, make_network, make_train, ppo_loss

GAMMA = 0.9


def rollout(reward, value, done=None, terminated=None, final_value=None) -> Transition:
    """A `[T, 1]` rollout of one env with the fields GAE reads; the rest zero."""
    col = lambda x: jnp.asarray(x, jnp.float32).reshape(-1, 1)
    reward, value = col(reward), col(value)
    flag = lambda x: jnp.zeros(reward.shape, bool) if x is None else jnp.asarray(x, bool).reshape(-1, 1)
    zeros = jnp.zeros_like(reward)
    final_value = zeros if final_value is None else col(final_value)
    return Transition(zeros, zeros, zeros, value, reward, flag(terminated), flag(done), final_value, zeros, zeros)


# --- GAE ------------------------------------------------------------------------------------------------------
def test_gae_bootstraps_through_truncation_from_the_final_observation():
    # Reward 1 forever, cut by a time limit after T steps: with the true value V = 1/(1-γ) everywhere, every TD
    # error is 0 and the targets are V. The env was reset after the last step: the next value in `value` would
    # be the reset observation's, here made absurd; GAE must take `final_value` instead.
    v, T = 1 / (1 - GAMMA), 5
    traj = rollout(np.ones(T), np.full(T, v), done=[0, 0, 0, 0, 1], final_value=np.full(T, v))
    adv, target = gae(traj, jnp.asarray([-100.0]), GAMMA, 0.95)
    np.testing.assert_allclose(np.asarray(target[:, 0]), v, rtol=1e-6)
    np.testing.assert_allclose(np.asarray(adv), 0.0, atol=1e-5)
    # Treating the truncation as a termination instead cuts the last step's target to its reward alone.
    _, cut = gae(traj.replace(terminated=traj.done), jnp.asarray([-100.0]), GAMMA, 0.95)
    assert float(cut[-1, 0]) == pytest.approx(1.0) and (np.asarray(cut[:, 0]) < v - 0.5).all()


def test_gae_two_step_episodes_with_the_reward_at_the_end_give_gamma_and_one():
    # Two episodes of two steps, reward 1 on the terminal step; λ = 1 makes the targets the discounted returns
    # whatever the values: [γ, 1] per episode. Bootstrapping through the termination (from the final observation's
    # value, or the next episode's first) would add γ·9 or γ·5 to the terminal steps.
    traj = rollout([0, 1, 0, 1], [0.3, -2.0, 5.0, 7.0], [0, 1, 0, 1], [0, 1, 0, 1], final_value=np.full(4, 9.0))
    _, target = gae(traj, jnp.asarray([50.0]), GAMMA, 1.0)
    np.testing.assert_allclose(np.asarray(target[:, 0]), [GAMMA, 1, GAMMA, 1], rtol=1e-6)


def test_gae_matches_a_plain_loop():
    rng = np.random.default_rng(0)
    T, n, lam = 12, 3, 0.8
    reward, value, final_value = rng.normal(size=(3, T, n)).astype(np.float32)
    done = rng.random((T, n)) < 0.3
    terminated = done & (rng.random((T, n)) < 0.5)
    last_value = rng.normal(size=n).astype(np.float32)
    zeros = np.zeros((T, n), np.float32)
    traj = Transition(zeros, zeros, zeros, value, reward, terminated, done, final_value, zeros, zeros)
    adv, target = gae(jax.tree.map(jnp.asarray, traj), jnp.asarray(last_value), GAMMA, lam)
    expected, running = np.zeros((T, n)), np.zeros(n)
    for t in reversed(range(T)):
        next_value = last_value if t == T - 1 else value[t + 1]
        next_value = np.where(terminated[t], 0.0, np.where(done[t], final_value[t], next_value))
        delta = reward[t] + GAMMA * next_value - value[t]
        running = delta + GAMMA * lam * (1 - done[t]) * running
        expected[t] = running
    np.testing.assert_allclose(np.asarray(adv), expected, rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(np.asarray(target), expected + value, rtol=1e-5, atol=1e-5)


# --- the loss -------------------------------------------------------------------------------------------------
CFG = PPOConfig(clip_eps=0.2, vf_coef=0.5, ent_coef=0.01)


def batch(log_prob_old, adv, value_old, target, action=(0, 0)) -> Batch:
    f = lambda x: jnp.asarray(x, jnp.float32)
    return Batch(jnp.zeros((2, 1)), jnp.asarray(action), f(log_prob_old), f(value_old), f(adv), f(target))


def test_loss_at_the_old_policy_is_value_loss_minus_entropy_bonus():
    dist = distrax.Categorical(logits=jnp.log(jnp.asarray([[0.25, 0.75], [0.5, 0.5]])))
    b = batch(dist.log_prob(jnp.asarray([0, 0])), adv=[3.0, -1.0], value_old=[1.0, 2.0], target=[2.0, 0.0])
    loss, entropy = ppo_loss(CFG, dist, jnp.asarray([1.0, 2.0]), b)
    # Ratio 1 and advantages normalised to mean 0: the surrogate is 0. The value is the old one: unclipped.
    v_loss = 0.5 * np.mean([1.0, 4.0])
    h = np.mean([-(0.25 * np.log(0.25) + 0.75 * np.log(0.75)), np.log(2)])
    assert float(entropy) == pytest.approx(h, rel=1e-6)
    assert float(loss) == pytest.approx(CFG.vf_coef * v_loss - CFG.ent_coef * h, rel=1e-5)


def test_loss_clips_the_ratio_and_the_value_step():
    logits = jnp.zeros((2, 2))
    old = jnp.log(jnp.asarray([0.25, 0.25]))  # the current policy doubled both probabilities: ratio 2
    b = batch(old, adv=[1.0, -1.0], value_old=[0.0, 0.0], target=[1.0, 1.0])
    loss_of = lambda logits, value: ppo_loss(CFG, distrax.Categorical(logits=logits), value, b)[0]
    g_logits, g_value = jax.grad(loss_of, argnums=(0, 1))(logits, jnp.asarray([0.1, 0.5]))
    # Positive advantage: min(2·1, 1.2·1) is the clipped term, no gradient. Negative: min(-2, -1.2) = -2 flows.
    np.testing.assert_allclose(np.asarray(g_logits[0]), 0.0, atol=1e-7)  # (and the entropy is at its maximum)
    assert np.abs(np.asarray(g_logits[1])).max() > 0
    # Value 0.1 is within clip_eps of the old 0 (gradient of the unclipped loss); 0.5 is past it and its clipped
    # error (0.2 - 1)^2 exceeds the unclipped one (0.5 - 1)^2, so the max picks the clipped one: no gradient.
    assert float(g_value[0]) == pytest.approx(CFG.vf_coef * 0.5 * 2 * (0.1 - 1.0) / 2, rel=1e-5)
    assert float(g_value[1]) == 0.0


# --- probe environments ---------------------------------------------------------------------------------------
@struct.dataclass
class ProbeState(environment.EnvState):
    time: int


@struct.dataclass
class ProbeParams(environment.EnvParams):
    max_steps_in_episode: int = 5


class Probe(environment.Environment):
    """One action. `kind`: "truncated" — reward 1 every step, the time limit cuts the episode, the observation
    never shows the time (so V = 1/(1-γ) when the cut is bootstrapped); "terminated" — the same, but the episode
    really ends at the limit; "two_step" — two steps, observation one-hot in time, reward 1 on the last one."""

    def __init__(self, kind: str):
        self.kind = kind

    def __eq__(self, other):
        return type(other) is type(self) and other.kind == self.kind

    def __hash__(self):
        return hash((type(self), self.kind))

    @property
    def default_params(self):
        return ProbeParams(max_steps_in_episode=10 if self.kind == "two_step" else 5)

    def _obs(self, time):
        if self.kind == "two_step":
            return jax.nn.one_hot(time, 2)
        return jnp.ones(2)

    def reset_env(self, key, params):
        return self._obs(0), ProbeState(time=0)

    def step_env(self, key, state, action, params):
        time = state.time + 1
        if self.kind == "two_step":
            terminated, reward = time >= 2, (time >= 2).astype(jnp.float32)
        else:
            terminated, reward = (time >= params.max_steps_in_episode) & (self.kind == "terminated"), 1.0
        return self._obs(jnp.minimum(time, 1)), ProbeState(time=time), jnp.asarray(reward), terminated, {}

    def action_space(self, params=None):
        return spaces.Discrete(1)

    def observation_space(self, params):
        return spaces.Box(0.0, 1.0, (2,), jnp.float32)


PROBE_PPO = PPOConfig(
    num_envs=8, num_steps=10, num_minibatches=2, update_epochs=4, lr=1e-2, gamma=GAMMA, clip_eps=10.0, hidden=16
)


def learned_values(kind: str, obs, updates: int = 150) -> np.ndarray:
    env = Probe(kind)
    train = jax.jit(make_train(PROBE_PPO, env, None, max_updates=updates))
    state, _ = train(jax.random.PRNGKey(0), None, env.default_params, updates)
    network = make_network(PROBE_PPO, 1, True)
    return np.asarray(network.apply(state.agent.params, jnp.asarray(obs, jnp.float32))[1])


def test_probe_truncation_is_bootstrapped_and_termination_is_not():
    v_trunc = float(learned_values("truncated", [1.0, 1.0]))
    v_term = float(learned_values("terminated", [1.0, 1.0]))
    assert v_trunc == pytest.approx(1 / (1 - GAMMA), rel=0.1), v_trunc
    # Terminated at T = 5: the time-blind value averages the finite-horizon returns (1 - γ^(T-t)) / (1 - γ).
    finite = np.mean([(1 - GAMMA ** (5 - t)) / (1 - GAMMA) for t in range(5)])
    assert v_term == pytest.approx(finite, rel=0.1), (v_term, finite)


def test_probe_two_steps_reward_at_the_end_values_gamma_and_one():
    values = learned_values("two_step", np.eye(2))
    np.testing.assert_allclose(values, [GAMMA, 1.0], atol=0.05)
