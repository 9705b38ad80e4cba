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
    val_params: Any = None  # the validation dynamics: every choice is made here, the test ones are only reported

    def params(self, dynamics: str):
        """The EnvParams of `dynamics`, one of `DYNAMICS`."""
        if dynamics not in DYNAMICS:
            raise ValueError(f"unknown dynamics {dynamics!r}; expected one of {DYNAMICS}")
        if dynamics == "val" and self.val_params is None:
            raise ValueError(f"env {self.name!r} was built without validation dynamics")
        return {"train": self.train_params, "val": self.val_params, "test": self.test_params}[dynamics]


def _options(name: str, given: dict[str, Any], defaults: dict[str, Any]) -> dict[str, Any]:
    unknown = sorted(set(given) - set(defaults))
    if unknown:
        raise ValueError(f"unknown option(s) {unknown} for env {name!r}; valid options: {sorted(defaults)}")
    return {**defaults, **given}


def _gridworld(**options) -> EnvSpec:
    defaults = {"size": 5, "test_wall_row": None, "test_door_col": 1, "val_wall_row": None, "val_door_col": None}
    o = _options("gridworld", options, defaults)
    size = int(o["size"])
    row = size // 2 if o["test_wall_row"] is None else int(o["test_wall_row"])
    # Validation: another wall across the grid, by default one row lower with its door on the other side.
    val_row = min(row + 1, size - 1) if o["val_wall_row"] is None else int(o["val_wall_row"])
    val_door = size - 1 - int(o["test_door_col"]) if o["val_door_col"] is None else int(o["val_door_col"])
    env = gridworld.Gridworld(size)
    train = env.default_params
    test = train.replace(walls=gridworld.wall_row_layout(size, row=row, door_col=int(o["test_door_col"])))
    val = train.replace(walls=gridworld.wall_row_layout(size, row=val_row, door_col=val_door))
    return EnvSpec("gridworld", env, train, test, True, size * size * gridworld.NUM_CHANNELS, 4, val)


def _pointmass(**options) -> EnvSpec:
    """Train: the open arena (or, with ``obstacle=True``, the obstacle arena too). Test: always with the obstacle.

    So by default the transfer question is "does a reward learned in the open arena still lead to the goal when
    an obstacle appears", and with ``obstacle=True`` both dynamics share the obstacle whose parameters later
    stages recover.
    """
    defaults = {"obstacle": False, "fixed_goal": False, "goal": (0.75, 0.75), "val_obstacle_theta": None}
    o = _options("pointmass", options, {**defaults, **dict.fromkeys(DEFAULT_OBSTACLE)})
    obstacle = {k: float(DEFAULT_OBSTACLE[k] if o[k] is None else o[k]) for k in DEFAULT_OBSTACLE}
    open_arena = pointmass.EnvParams(goal=jnp.asarray(o["goal"], jnp.float32), fixed_goal=bool(o["fixed_goal"]))
    with_obstacle = open_arena.replace(**obstacle)
    train = with_obstacle if o["obstacle"] else open_arena
    # Validation: the same obstacle mirrored below the diagonal (theta -> -theta) unless given.
    val_theta = -obstacle["obstacle_theta"] if o["val_obstacle_theta"] is None else float(o["val_obstacle_theta"])
    val = open_arena.replace(**{**obstacle, "obstacle_theta": val_theta})
    return EnvSpec("pointmass", pointmass.PointMass(), train, with_obstacle, False, 4, 2, val)


def _reacher(**options) -> EnvSpec:
    defaults = {"test_torque_scale": reacher.TEST_TORQUE_SCALE, "val_torque_scale": reacher.VAL_TORQUE_SCALE}
    o = _options("reacher", options, defaults)
    env, train, test = reacher.make_reacher(float(o["test_torque_scale"]))
    val = train.replace(torque_scale=float(o["val_torque_scale"]))
    return EnvSpec("reacher", env, train, test, False, 8, 2, val)


def _cartpole(**options) -> EnvSpec:
    defaults = {
        "train_gravity": cartpole.TRAIN_GRAVITY,
        "test_gravity": cartpole.TEST_GRAVITY,
        "val_gravity": cartpole.VAL_GRAVITY,
    }
    o = _options("cartpole", options, defaults)
    env, train, test = cartpole.make_cartpole(float(o["train_gravity"]), float(o["test_gravity"]))
    val = cartpole.with_gravity(train, float(o["val_gravity"]))
    return EnvSpec("cartpole", env, train, test, True, 4, 2, val)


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
        return make_env(
            name,
            size=c.size,
            test_wall_row=c.test_wall_row,
            test_door_col=c.test_door_col,
            val_wall_row=c.val_wall_row,
            val_door_col=c.val_door_col,
        )
    if name == "pointmass":
        return make_env(
            name,
            obstacle_r=c.obstacle_r,
            obstacle_theta=c.obstacle_theta,
            obstacle_radius=c.obstacle_radius,
            fixed_goal=c.fixed_goal,
            goal=(c.goal_x, c.goal_y),
            val_obstacle_theta=c.val_obstacle_theta,
        )
    if name == "reacher":
        return make_env(name, test_torque_scale=c.test_torque_scale, val_torque_scale=c.val_torque_scale)
    return make_env(name, train_gravity=c.train_gravity, test_gravity=c.test_gravity, val_gravity=c.val_gravity)
