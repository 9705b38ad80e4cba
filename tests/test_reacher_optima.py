"""benchmarks/reacher_optima.py: the two joint configurations that put Reacher's fingertip on one goal lie on
opposite elbow sides, and the side is read from the observation alone."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from benchmark_script import load_benchmark

from evil.envs.reacher import fingertip_xy


@pytest.fixture(scope="module")
def optima():
    return load_benchmark("reacher_optima")


def obs_of(q1, q2, goal):
    """A Reacher observation (gymnax layout: cos q, sin q, joint velocities, goal) at absolute link angles q."""
    q = jnp.array([q1, q2])
    return jnp.concatenate([jnp.cos(q), jnp.sin(q), jnp.zeros(2), jnp.asarray(goal)])


@pytest.mark.parametrize("goal", [(1.2, 0.5), (-0.3, -1.1), (0.0, 1.9)])
def test_both_elbow_solutions_reach_the_goal_on_opposite_sides(optima, goal):
    dist, heading = np.hypot(*goal), np.arctan2(goal[1], goal[0])
    spread = np.arccos(dist / 2.0)
    up = obs_of(heading + spread, heading - spread, goal)
    down = obs_of(heading - spread, heading + spread, goal)
    np.testing.assert_allclose(fingertip_xy(up), goal, atol=1e-5)
    np.testing.assert_allclose(fingertip_xy(down), goal, atol=1e-5)
    assert float(optima.elbow_side(up)) == -float(optima.elbow_side(down)) != 0.0
    # Turning the whole arm (both links by one angle) keeps the elbow's side.
    turned = obs_of(heading + spread + 2.0, heading - spread + 2.0, goal)
    assert float(optima.elbow_side(turned)) == float(optima.elbow_side(up))


def test_greedy_rollout_starts_from_the_observed_state(optima):
    """The state rebuilt from an observation gives that observation back, and a rollout of 0 torque from it
    drifts at the observed joint velocities (so the branch split starts every policy where the demo started)."""
    from evil.envs import make_env

    spec = make_env("reacher")
    env, params = spec.env, spec.train_params
    obs = jnp.array([np.cos(0.3), np.cos(-1.0), np.sin(0.3), np.sin(-1.0), 0.5, -0.2, 1.0, 0.4])
    np.testing.assert_allclose(env.get_obs(optima.state_of(env, params, obs), params), obs, atol=1e-6)

    def still(agent, o):
        class Zero:
            def mode(self):
                return jnp.zeros(2)

        return Zero()

    end = optima.greedy_from(env, params, still, None, obs, 10)
    angles = jnp.array([0.3, -1.0]) + 10 * params.dt * obs[4:6]
    np.testing.assert_allclose(end[:4], jnp.concatenate([jnp.cos(angles), jnp.sin(angles)]), atol=1e-5)


def test_control_cost_pays_the_task_less_the_clipped_action_squared(optima):
    from evil.envs import make_env

    spec = make_env("reacher")
    params = spec.train_params
    key = jax.random.PRNGKey(3)
    _, state = spec.env.reset(key, params)
    action = jnp.array([0.5, -2.0])  # the second component lies outside the box: the cost sees it clipped to -1
    shipped = spec.env.step_env(key, state, action, params)
    costly = optima.ControlCost(0.1).step_env(key, state, action, params)
    np.testing.assert_allclose(costly[2], shipped[2] - 0.1 * (0.25 + 1.0), rtol=1e-6)
    np.testing.assert_array_equal(costly[0], shipped[0])  # same physics, same observation
