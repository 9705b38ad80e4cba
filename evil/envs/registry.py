"""Environment names -> ``EnvSpec`` (env, train/test params, action type and sizes)."""

from dataclasses import dataclass
from typing import Any

import jax.numpy as jnp
from gymnax.environments import environment

from evil.contract import DYNAMICS  # every env has the dynamics demos come from and the ones a reward must transfer to
from evil.envs import cartpole, gridworld, pointmass, reacher

# Default obstacle: centre (0.35, 0.35), between the arena centre and the default fixed goal (0.75, 0.75),
# so a straight line from most starts in the lower-left half to that goal has to go around it.
DEFAULT_OBSTACLE = {"obstacle_r": 0.5, "obstacle_theta": float(jnp.pi / 4), "obstacle_radius": 0.25}


@dataclass(frozen=True, eq=False)  # eq=False: fields hold arrays; hash by identity (usable as a jit static)
class EnvSpec:
    name: str
    env: environment.Environment
    train_params: Any
    test_params: Any
    discrete: bool
    obs_dim: int
    action_dim: int  # number of actions if discrete, action vector size if continuous

    def params(self, dynamics: str):
        """The EnvParams of `dynamics`, one of `DYNAMICS`."""
        if dynamics not in DYNAMICS:
            raise ValueError(f"unknown dynamics {dynamics!r}; expected one of {DYNAMICS}")
        return self.train_params if dynamics == "train" else self.test_params


def _options(name: str, given: dict[str, Any], defaults: dict[str, Any]) -> dict[str, Any]:
    unknown = sorted(set(given) - set(defaults))
    if unknown:
        raise ValueError(f"unknown option(s) {unknown} for env {name!r}; valid options: {sorted(defaults)}")
    return {**defaults, **given}


def _gridworld(**options) -> EnvSpec:
    o = _options("gridworld", options, {"size": 5, "test_wall_row": None, "test_door_col": 1})
    size = int(o["size"])
    row = size // 2 if o["test_wall_row"] is None else int(o["test_wall_row"])
    env = gridworld.Gridworld(size)
    train = env.default_params
    test = train.replace(walls=gridworld.wall_row_layout(size, row=row, door_col=int(o["test_door_col"])))
    return EnvSpec("gridworld", env, train, test, True, size * size * gridworld.NUM_CHANNELS, 4)


def _pointmass(**options) -> EnvSpec:
    """Train: the open arena (or, with ``obstacle=True``, the obstacle arena too). Test: always with the obstacle.

    So by default the transfer question is "does a reward learned in the open arena still lead to the goal when
    an obstacle appears", and with ``obstacle=True`` both dynamics share the obstacle whose parameters later
    stages recover.
    """
    defaults = {"obstacle": False, "fixed_goal": False, "goal": (0.75, 0.75), **dict.fromkeys(DEFAULT_OBSTACLE)}
    o = _options("pointmass", options, defaults)
    obstacle = {k: float(DEFAULT_OBSTACLE[k] if o[k] is None else o[k]) for k in DEFAULT_OBSTACLE}
    open_arena = pointmass.EnvParams(goal=jnp.asarray(o["goal"], jnp.float32), fixed_goal=bool(o["fixed_goal"]))
    with_obstacle = open_arena.replace(**obstacle)
    train = with_obstacle if o["obstacle"] else open_arena
    return EnvSpec("pointmass", pointmass.PointMass(), train, with_obstacle, False, 4, 2)


def _reacher(**options) -> EnvSpec:
    o = _options("reacher", options, {"test_torque_scale": reacher.TEST_TORQUE_SCALE})
    env, train, test = reacher.make_reacher(float(o["test_torque_scale"]))
    return EnvSpec("reacher", env, train, test, False, 8, 2)


def _cartpole(**options) -> EnvSpec:
    o = _options("cartpole", options, {"train_gravity": cartpole.TRAIN_GRAVITY, "test_gravity": cartpole.TEST_GRAVITY})
    env, train, test = cartpole.make_cartpole(float(o["train_gravity"]), float(o["test_gravity"]))
    return EnvSpec("cartpole", env, train, test, True, 4, 2)


_BUILDERS = {"gridworld": _gridworld, "pointmass": _pointmass, "reacher": _reacher, "cartpole": _cartpole}
ENV_NAMES = tuple(_BUILDERS)


def make_env(name: str, **options: Any) -> EnvSpec:
    """Build a named environment; unknown names or options raise ValueError listing the valid ones."""
    if name not in _BUILDERS:
        raise ValueError(f"unknown env {name!r}; valid names: {list(ENV_NAMES)}")
    return _BUILDERS[name](**options)


def make_env_from_config(envs_cfg, name: str) -> EnvSpec:
    """Build `name` from the `envs` section of params.yaml (`evil.config.EnvsConfig`)."""
    c = getattr(envs_cfg, name)
    if name == "gridworld":
        return make_env(name, size=c.size, test_wall_row=c.test_wall_row, test_door_col=c.test_door_col)
    if name == "pointmass":
        return make_env(
            name,
            obstacle_r=c.obstacle_r,
            obstacle_theta=c.obstacle_theta,
            obstacle_radius=c.obstacle_radius,
            fixed_goal=c.fixed_goal,
            goal=(c.goal_x, c.goal_y),
        )
    if name == "reacher":
        return make_env(name, test_torque_scale=c.test_torque_scale)
    return make_env(name, train_gravity=c.train_gravity, test_gravity=c.test_gravity)
