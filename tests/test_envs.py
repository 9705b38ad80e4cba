import jax
import jax.numpy as jnp
import numpy as np
import pytest

from evil.envs import ENV_NAMES, cartpole, gridworld, make_env, pointmass, reacher

UP, RIGHT, DOWN, LEFT = range(4)


def stack(*trees):
    return jax.tree.map(lambda *xs: jnp.stack(xs), *trees)


def grid_state(agent, goal1, goal2, stage=0):
    return gridworld.EnvState(
        agent=jnp.array(agent, jnp.int32),
        goal1=jnp.array(goal1, jnp.int32),
        goal2=jnp.array(goal2, jnp.int32),
        stage=jnp.array(stage, jnp.int32),
        time=0,
    )


# ---------------------------------------------------------------------------------------------- gridworld


def test_gridworld_moves_walls_and_edges():
    walls = gridworld.wall_row_layout(5, row=2, door_col=1)
    move = jax.jit(gridworld.move)
    cases = [
        ((0, 0), UP, (0, 0)),  # off grid
        ((0, 0), LEFT, (0, 0)),  # off grid
        ((0, 0), RIGHT, (0, 1)),
        ((0, 0), DOWN, (1, 0)),
        ((4, 4), DOWN, (4, 4)),
        ((4, 4), RIGHT, (4, 4)),
        ((1, 0), DOWN, (1, 0)),  # wall
        ((3, 3), UP, (3, 3)),  # wall
        ((1, 1), DOWN, (2, 1)),  # door
        ((2, 1), LEFT, (2, 1)),  # wall beside the door
    ]
    for start, action, end in cases:
        assert tuple(np.asarray(move(walls, jnp.array(start), action))) == end, (start, action)


def test_gridworld_goal_order_rewards_and_termination():
    env = gridworld.Gridworld()
    params = env.default_params
    step = jax.jit(env.step_env)
    key = jax.random.key(0)
    state = grid_state((0, 0), goal1=(0, 2), goal2=(0, 1))

    obs, state, reward, done, _ = step(key, state, RIGHT, params)  # onto goal 2 first: does not count
    assert (float(reward), int(state.stage), bool(done)) == (0.0, 0, False)
    assert obs.reshape(5, 5, 4)[0, 1, gridworld.GOAL2] == 1.0

    obs, state, reward, done, _ = step(key, state, RIGHT, params)  # goal 1
    assert (float(reward), int(state.stage), bool(done)) == (1.0, 1, False)
    assert obs.reshape(5, 5, 4)[..., gridworld.GOAL1].sum() == 0.0  # found goal is cleared

    obs, state, reward, done, _ = step(key, state, RIGHT, params)  # stepping off and on again: nothing
    obs, state, reward, done, _ = step(key, state, LEFT, params)
    assert (float(reward), bool(done)) == (0.0, False)

    obs, state, reward, done, _ = step(key, state, LEFT, params)  # goal 2, now in order
    assert (float(reward), int(state.stage), bool(done)) == (1.0, 2, True)
    assert obs.reshape(5, 5, 4)[..., gridworld.GOAL2].sum() == 0.0

    # Through the public step: terminated is reported and the env auto-resets.
    state = grid_state((0, 0), goal1=(4, 4), goal2=(0, 1), stage=1)
    obs, new_state, reward, terminated, truncated, info = jax.jit(env.step)(key, state, RIGHT, params)
    assert bool(terminated) and not bool(truncated) and float(reward) == 1.0
    assert int(new_state.stage) == 0 and int(new_state.time) == 0
    assert info["final_observation"].reshape(5, 5, 4)[..., gridworld.GOAL2].sum() == 0.0


def test_gridworld_truncates_at_max_steps():
    env = gridworld.Gridworld()
    params = env.default_params
    state = grid_state((0, 0), goal1=(4, 4), goal2=(4, 3)).replace(time=params.max_steps_in_episode - 1)
    *_, terminated, truncated, _ = jax.jit(env.step)(jax.random.key(0), state, UP, params)
    assert bool(truncated) and not bool(terminated)


def test_gridworld_reset_places_distinct_free_cells_uniformly():
    env = gridworld.Gridworld()
    params = env.default_params.replace(walls=gridworld.wall_row_layout(5))
    _, states = jax.jit(jax.vmap(env.reset, in_axes=(0, None)))(jax.random.split(jax.random.key(1), 4000), params)
    walls = np.asarray(params.walls)
    cells = [np.asarray(x) for x in (states.agent, states.goal1, states.goal2)]
    for a in range(3):
        assert not walls[cells[a][:, 0], cells[a][:, 1]].any()
        for b in range(a + 1, 3):
            assert np.any(cells[a] != cells[b], axis=1).all()
    # 21 free cells: each should be the agent's start about 4000/21 = 190 times.
    counts = np.bincount(cells[0][:, 0] * 5 + cells[0][:, 1], minlength=25)[~walls.reshape(-1)]
    assert counts.min() > 130 and counts.max() < 260
    assert (np.asarray(states.stage) == 0).all()


def test_gridworld_observation_channels_and_helpers():
    env = gridworld.Gridworld()
    params = env.default_params.replace(walls=gridworld.wall_row_layout(5))
    obs, state = jax.jit(env.reset)(jax.random.key(3), params)
    assert obs.shape == (100,) and obs.dtype == jnp.float32
    grid = np.asarray(obs).reshape(5, 5, 4)  # (row, col, channel)
    np.testing.assert_array_equal(grid[..., gridworld.WALL], np.asarray(params.walls, np.float32))
    for ch, pos in [
        (gridworld.AGENT, state.agent),
        (gridworld.GOAL1, state.goal1),
        (gridworld.GOAL2, state.goal2),
    ]:
        assert grid[..., ch].sum() == 1.0 and grid[pos[0], pos[1], ch] == 1.0

    np.testing.assert_array_equal(obs, gridworld.obs_from_positions(params, state.agent, state.goal1, state.goal2))
    decoded = gridworld.decode_obs(obs)
    for name in ("agent", "goal1", "goal2"):
        np.testing.assert_array_equal(decoded[name], getattr(state, name))
    assert int(decoded["stage"]) == 0
    np.testing.assert_array_equal(decoded["walls"], params.walls)

    stage1 = gridworld.obs_from_positions(params, state.agent, None, state.goal2)
    np.testing.assert_array_equal(stage1, env.get_obs(state.replace(stage=jnp.array(1)), params))
    decoded = gridworld.decode_obs(jnp.stack([obs, stage1]))  # batched
    np.testing.assert_array_equal(decoded["goal1"][1], [-1, -1])
    np.testing.assert_array_equal(decoded["stage"], [0, 1])


def test_gridworld_layouts():
    walls = np.asarray(gridworld.wall_row_layout(5, row=2, door_col=1))
    assert walls.sum() == 4 and walls[2].sum() == 4 and not walls[2, 1]
    pic = ["..#..", "..#..", ".....", "..#..", "..#.."]
    np.testing.assert_array_equal(gridworld.layout_from_strings(pic), np.array([[c == "#" for c in r] for r in pic]))
    assert not np.asarray(gridworld.open_layout(4)).any() and gridworld.open_layout(4).shape == (4, 4)
    with pytest.raises(ValueError, match="square"):
        gridworld.layout_from_strings(["...", ".."])
    with pytest.raises(ValueError, match="connected"):
        gridworld.layout_from_strings(["..#..", "..#..", "..#..", "..#..", "..#.."])
    with pytest.raises(ValueError, match="inside"):
        gridworld.wall_row_layout(5, row=5)


def test_gridworld_vmaps_over_stacked_layouts():
    env = gridworld.Gridworld()
    open_p = env.default_params
    wall_p = open_p.replace(walls=gridworld.wall_row_layout(5, row=2, door_col=1))
    params = stack(open_p, wall_p)
    keys = jax.random.split(jax.random.key(0), 2)
    state = stack(*[grid_state((1, 0), goal1=(4, 4), goal2=(4, 3))] * 2)
    _, new, *_ = jax.jit(jax.vmap(env.step, in_axes=(0, 0, 0, 0)))(keys, state, jnp.array([DOWN, DOWN]), params)
    np.testing.assert_array_equal(new.agent, [[2, 0], [1, 0]])  # the wall only blocks the second layout
    obs, states = jax.jit(jax.vmap(env.reset))(keys, params)
    assert obs.shape == (2, 100)
    np.testing.assert_array_equal(obs.reshape(2, 5, 5, 4)[..., 0], params.walls)


# ---------------------------------------------------------------------------------------------- pointmass


def test_pointmass_never_enters_obstacle():
    spec = make_env("pointmass", obstacle=True)
    env, params = spec.env, spec.train_params
    centre = np.asarray(pointmass.obstacle_centre(params))

    def run(key):
        key_reset, key_run = jax.random.split(key)
        _, state = env.reset(key_reset, params)

        def step(state, key):
            key_act, key_step = jax.random.split(key)
            # Half random actions, half pushing straight at the centre (the hard case for the projection).
            random_action = jax.random.uniform(key_act, (2,), minval=-1.5, maxval=1.5)
            at_centre = (pointmass.obstacle_centre(params) - state.pos) * 20
            action = jnp.where(jax.random.bernoulli(key_act), random_action, at_centre)
            _, state, *_ = env.step(key_step, state, action, params)
            return state, state.pos

        return jax.lax.scan(step, state, jax.random.split(key_run, 60))[1]

    pos = np.asarray(jax.jit(jax.vmap(run))(jax.random.split(jax.random.key(0), 300))).reshape(-1, 2)
    assert (np.linalg.norm(pos - centre, axis=1) >= params.obstacle_radius).all()
    assert (np.abs(pos) <= 1.0).all()
    # The run pressed against the obstacle a lot: many points sit on its boundary.
    assert (np.linalg.norm(pos - centre, axis=1) < params.obstacle_radius + 1e-3).mean() > 0.1


def test_pointmass_slides_around_obstacle():
    params = make_env("pointmass", obstacle=True).train_params
    centre = pointmass.obstacle_centre(params)
    start = centre + jnp.array([-(params.obstacle_radius + 0.02), 0.0])
    end = pointmass.apply_action(params, start, jnp.array([1.0, 0.5]))
    assert abs(float(jnp.linalg.norm(end - centre)) - params.obstacle_radius) < 1e-4  # on the boundary
    assert float(end[1]) > float(start[1]) + 0.01  # moved along it


def test_pointmass_reward_redraws_agent_not_goal():
    env = pointmass.PointMass()
    params = make_env("pointmass", obstacle=True).train_params
    goal = jnp.array([-0.5, -0.5])
    state = pointmass.EnvState(pos=jnp.array([-0.5, -0.65]), goal=goal, time=3)
    step = jax.jit(env.step_env)
    for seed in range(20):
        obs, new, reward, terminated, _ = step(jax.random.key(seed), state, jnp.array([0.0, 1.0]), params)
        assert float(reward) == 1.0 and not bool(terminated) and int(new.time) == 4
        np.testing.assert_array_equal(new.goal, goal)
        assert float(jnp.linalg.norm(new.pos - goal)) >= params.goal_radius
        assert not bool(pointmass.inside_obstacle(params, new.pos))
        np.testing.assert_array_equal(obs, jnp.concatenate([new.pos, goal]))
    # One step short of the goal: no reward, plain move with the action clipped to [-1, 1].
    _, new, reward, *_ = step(jax.random.key(0), state, jnp.array([0.0, 0.2]), params)
    assert float(reward) == 0.0
    np.testing.assert_allclose(new.pos, [-0.5, -0.63], atol=1e-6)
    _, new, *_ = step(jax.random.key(0), state.replace(goal=jnp.array([0.9, 0.9])), jnp.array([5.0, 0.0]), params)
    np.testing.assert_allclose(new.pos, [-0.4, -0.65], atol=1e-6)


def test_pointmass_can_end_the_episode_on_the_goal_instead_of_redrawing():
    env = pointmass.PointMass()
    params = make_env("pointmass").train_params.replace(terminate_on_goal=True)
    goal = jnp.array([-0.5, -0.5])
    state = pointmass.EnvState(pos=jnp.array([-0.5, -0.65]), goal=goal, time=3)
    obs, new, reward, terminated, _ = jax.jit(env.step_env)(jax.random.key(0), state, jnp.array([0.0, 1.0]), params)
    assert float(reward) == 1.0 and bool(terminated) and bool(env.is_terminated(new, params))
    np.testing.assert_allclose(new.pos, [-0.5, -0.55], atol=1e-6)  # the agent stays where it reached the goal
    # gymnax resets after a terminal step; its final observation is the agent at the goal, the reward's view of it.
    obs2, state2, reward2, term2, trunc2, info = env.step(jax.random.key(0), state, jnp.array([0.0, 1.0]), params)
    assert bool(term2) and not bool(trunc2)
    np.testing.assert_allclose(info["final_observation"][:2], [-0.5, -0.55], atol=1e-6)
    assert int(state2.time) == 0
    # Off by default: the re-draw of `test_pointmass_reward_redraws_agent_not_goal`.
    assert not make_env("pointmass").train_params.terminate_on_goal


def test_pointmass_goal_sampling_and_fixed_goal():
    spec = make_env("pointmass", obstacle=True)
    env = spec.env
    reset = jax.jit(jax.vmap(env.reset, in_axes=(0, None)))
    keys = jax.random.split(jax.random.key(0), 1000)
    obs, states = reset(keys, spec.train_params)
    centre = np.asarray(pointmass.obstacle_centre(spec.train_params))
    radius = spec.train_params.obstacle_radius
    assert (np.linalg.norm(np.asarray(states.goal) - centre, axis=1) >= radius + pointmass.GOAL_MARGIN).all()
    assert (np.linalg.norm(np.asarray(states.pos) - centre, axis=1) >= radius).all()
    assert np.asarray(states.goal).std(axis=0).min() > 0.4  # spread over the arena
    assert obs.shape == (1000, 4) and obs.dtype == jnp.float32

    fixed = make_env("pointmass", obstacle=True, fixed_goal=True, goal=(-0.6, 0.7)).train_params
    _, states = reset(keys, fixed)
    np.testing.assert_allclose(states.goal, np.tile([-0.6, 0.7], (1000, 1)), atol=1e-7)
    assert (np.linalg.norm(np.asarray(states.pos) - [-0.6, 0.7], axis=1) >= fixed.goal_radius).all()


def test_pointmass_vmaps_over_obstacle_params():
    env = pointmass.PointMass()
    base = make_env("pointmass", obstacle=True).train_params
    params = stack(base, base.replace(obstacle_radius=0.0), base.replace(obstacle_theta=jnp.pi))
    start = jnp.tile(jnp.array([0.1, 0.1]), (3, 1))  # one step short of the default obstacle
    state = pointmass.EnvState(pos=start, goal=jnp.full((3, 2), 0.9), time=jnp.zeros(3, int))
    keys = jax.random.split(jax.random.key(0), 3)
    action = jnp.tile(jnp.array([1.0, 1.0]), (3, 1))
    _, new, *_ = jax.jit(jax.vmap(env.step, in_axes=(0, 0, 0, 0)))(keys, state, action, params)
    np.testing.assert_allclose(new.pos[1], [0.2, 0.2], atol=1e-6)  # no obstacle: free move
    np.testing.assert_allclose(new.pos[2], [0.2, 0.2], atol=1e-6)  # obstacle moved away to the left
    centre = pointmass.obstacle_centre(base)
    assert abs(float(jnp.linalg.norm(new.pos[0] - centre)) - base.obstacle_radius) < 1e-4  # stopped on its edge


# ---------------------------------------------------------------------------------------------- reacher


def test_reacher_torque_scale_changes_dynamics_and_helpers():
    env, train, test = reacher.make_reacher()
    assert (train.max_steps_in_episode, train.torque_scale, test.torque_scale) == (200, 1.0, 10.0)
    _, state = env.reset(jax.random.key(0), train)
    step = jax.jit(env.step_env)
    action = jnp.array([1.0, -0.5])
    obs_train, s_train, r_train, *_ = step(jax.random.key(1), state, action, train)
    _, s_test, *_ = step(jax.random.key(1), state, action, test)
    np.testing.assert_allclose(
        s_test.angle_vels - state.angle_vels, 10 * (s_train.angle_vels - state.angle_vels), rtol=1e-5
    )
    tip = reacher.fingertip_xy(obs_train)
    np.testing.assert_allclose(tip, [jnp.cos(s_train.angles).sum(), jnp.sin(s_train.angles).sum()], atol=1e-6)
    np.testing.assert_allclose(reacher.goal_xy(obs_train), s_train.goal_xy)
    np.testing.assert_allclose(reacher.true_reward(tip, reacher.goal_xy(obs_train)), r_train, rtol=1e-5)


# ---------------------------------------------------------------------------------------------- cartpole


def test_cartpole_gravity_changes_dynamics():
    env, train, test = cartpole.make_cartpole()
    assert (train.gravity, test.gravity) == (9.8, 19.6)
    heavy = cartpole.with_physics(train, masspole=0.5, length=1.0)
    assert (heavy.total_mass, heavy.polemass_length) == pytest.approx((1.5, 0.5))
    assert cartpole.with_gravity(train, 3.0).gravity == 3.0
    _, state = env.reset(jax.random.key(0), train)
    state = state.replace(theta=jnp.array(0.05))
    step = jax.jit(env.step_env)
    _, s_train, *_ = step(jax.random.key(0), state, 1, train)
    _, s_test, *_ = step(jax.random.key(0), state, 1, test)
    assert float(s_test.theta_dot) > float(s_train.theta_dot)  # stronger gravity tips the pole faster


# ---------------------------------------------------------------------------------------------- registry


@pytest.mark.parametrize("name", ENV_NAMES)
def test_registry_specs_match_envs(name):
    spec = make_env(name)
    obs, _ = spec.env.reset(jax.random.key(0), spec.train_params)
    assert spec.name == name and obs.shape == (spec.obs_dim,)
    if spec.discrete:
        assert spec.env.num_actions == spec.action_dim
    else:
        assert spec.env.action_space(spec.train_params).shape == (spec.action_dim,)


def test_registry_options_and_errors():
    with pytest.raises(ValueError, match="gridworld.*pointmass.*reacher.*cartpole"):
        make_env("mujoco")
    with pytest.raises(ValueError, match="wals"):
        make_env("gridworld", wals=3)
    with pytest.raises(ValueError, match="obstacle_radus"):
        make_env("pointmass", obstacle_radus=0.3)
    grid = make_env("gridworld", size=7, test_wall_row=3, test_door_col=5)
    assert grid.obs_dim == 7 * 7 * 4 and not np.asarray(grid.train_params.walls).any()
    np.testing.assert_array_equal(grid.test_params.walls, gridworld.wall_row_layout(7, 3, 5))
    default_grid = make_env("gridworld")
    np.testing.assert_array_equal(default_grid.test_params.walls, gridworld.wall_row_layout(5, 2, 1))
    pm = make_env("pointmass", obstacle=True, obstacle_radius=0.3)
    assert pm.train_params.obstacle_radius == 0.3 == pm.test_params.obstacle_radius
    assert make_env("pointmass").train_params.obstacle_radius <= 0
    assert make_env("pointmass", obstacle_radius=0.2).test_params.obstacle_radius == 0.2
    assert make_env("cartpole", test_gravity=5.0).test_params.gravity == 5.0
    assert make_env("reacher", test_torque_scale=3.0).test_params.torque_scale == 3.0


def test_spec_params_by_dynamics_name():
    spec = make_env("gridworld")
    assert spec.params("train") is spec.train_params and spec.params("test") is spec.test_params
    with pytest.raises(ValueError, match="unknown dynamics 'walls'"):
        spec.params("walls")


def test_every_env_of_the_registry_is_a_name_of_the_results_contract():
    from evil import contract
    from evil.envs import ENV_NAMES

    assert sorted(ENV_NAMES) == sorted(contract.ENVS)
