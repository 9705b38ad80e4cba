"""benchmarks/goal_horizon.py: without goal termination every episode runs to the time limit, the goals still pay
once each, and a time penalty then gives every policy the same return (so it cannot stand in for the goals)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from benchmark_script import load_benchmark

from evil import oracles
from evil.demos import rollout
from evil.envs import gridworld, make_env


@pytest.fixture(scope="module")
def goal_horizon():
    return load_benchmark("goal_horizon")


def test_no_termination_runs_to_the_limit_and_pays_each_goal_once(goal_horizon):
    spec = make_env("gridworld")
    params = spec.train_params
    horizon = int(params.max_steps_in_episode)
    dist = jax.jit(oracles.bfs_distances)(params.walls)

    def oracle(k, obs, state):
        return oracles.gridworld_oracle_action(state, params, k, dist)

    def run(env):
        return jax.jit(lambda k: rollout(env, params, oracle, k, 64, horizon))(jax.random.PRNGKey(0))

    ended, open_ = run(spec.env), run(goal_horizon.NoTermination(spec.env.size))
    # The oracle finishes well inside the limit where the goals end the episode ...
    assert np.asarray(ended.mask).sum(1).max() < horizon
    # ... and the same episodes (same keys) go on to the limit without that, with the same two goals paid.
    assert np.all(np.asarray(open_.mask).sum(1) == horizon)
    np.testing.assert_array_equal((open_.rewards * open_.mask).sum(1), 2.0)
    np.testing.assert_array_equal((ended.rewards * ended.mask).sum(1), 2.0)
    # Both goals found and cleared from the observation; the steps after that pay nothing, whatever the agent does.
    stage = np.asarray(gridworld.decode_obs(jnp.asarray(open_.next_obs))["stage"])
    assert stage[:, -1].min() == 2
    # The script's true reward, written on (s, s'), is the env's own reward on every step of both.
    for traj in (ended, open_):
        f = jax.vmap(jax.vmap(lambda o, n: goal_horizon.true_reward(None, o, None, n)))(traj.obs, traj.next_obs)
        np.testing.assert_array_equal(
            np.asarray(f)[np.asarray(traj.mask)], np.asarray(traj.rewards)[np.asarray(traj.mask)]
        )
