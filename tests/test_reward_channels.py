"""benchmarks/reward_channels.py: a linear Gridworld reward with some channels' weights zeroed ignores them."""

import jax
import numpy as np
import pytest
from benchmark_script import load_benchmark

from evil.config import RewardNetConfig
from evil.envs import gridworld, make_env


@pytest.fixture(scope="module")
def channels():
    return load_benchmark("reward_channels")


def obs_at(walls, agent, goal1, goal2):
    params = gridworld.Gridworld(5).default_params.replace(walls=walls)
    return gridworld.obs_from_positions(params, *(np.asarray(c) for c in (agent, goal1, goal2)))


def test_zeroed_channels_are_ignored_and_the_rest_kept(channels):
    reward = RewardNetConfig(layers=0).build(make_env("gridworld"))
    params = reward.init(jax.random.PRNGKey(0))
    before = channels.first_kernel(params).copy()
    walls = gridworld.wall_row_layout(5, row=3, door_col=3)
    open_obs = obs_at(np.zeros((5, 5), bool), (0, 0), (4, 4), (0, 4))
    walled = obs_at(walls, (0, 0), (4, 4), (0, 4))
    moved = obs_at(walls, (1, 2), (4, 4), (0, 4))  # the agent elsewhere
    assert reward.values(params, walled) != reward.values(params, open_obs)
    no_walls = channels.zeroed(params, ["wall"])
    assert reward.values(no_walls, walled) == reward.values(no_walls, open_obs)
    assert reward.values(no_walls, moved) != reward.values(no_walls, walled)  # the agent channel still counts
    goals_only = channels.zeroed(params, ["wall", "agent"])
    assert reward.values(goals_only, moved) == reward.values(goals_only, open_obs)
    sizes = channels.channel_sizes(goals_only)
    assert sizes["wall"] == sizes["agent"] == 0.0 and sizes["goal1"] > 0 and sizes["goal2"] > 0
    np.testing.assert_array_equal(channels.first_kernel(params), before)  # the saved reward itself is untouched


def test_a_variant_names_known_channels(channels):
    assert channels.parse_variant("none") == [] and channels.parse_variant("wall,agent") == ["wall", "agent"]
    with pytest.raises(SystemExit, match="unknown channel.*'door'"):
        channels.parse_variant("wall,door")
