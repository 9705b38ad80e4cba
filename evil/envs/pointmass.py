"""Continuous 2-D point mass in the arena [-1, 1]^2 with an optional circular obstacle.

Dynamics: ``pos <- clip(pos + step_size * clip(action, -1, 1), -1, 1)`` (velocity control, per-component
action clip). Obstacle rule: a step that would end strictly inside the obstacle is projected back onto its
boundary along the ray from the obstacle centre through the would-be end point, so the point slides around
the obstacle instead of stopping dead. If the arena clip then pushes it back inside (only possible when the
obstacle overlaps the arena edge) the step is cancelled, so the point is never inside the obstacle.

Reward 1.0 on every step that ends within ``goal_radius`` of the goal; the *agent* is then re-drawn at a
random free position and the episode goes on (no termination; truncation at ``max_steps_in_episode``). With
``terminate_on_goal`` the episode ends there instead: the reaching step's next observation is then the agent at
the goal, which a reward of the next observation can pay and a learned model can predict (a re-draw is a jump to
a random place that neither can).

Observation: float32 ``[agent_x, agent_y, goal_x, goal_y]``.

All physics are float fields of ``EnvParams`` so ES can evolve them; ``obstacle_radius <= 0`` means no
obstacle. The obstacle centre is polar: ``obstacle_r * (cos obstacle_theta, sin obstacle_theta)``.
"""

from typing import Any

import jax
import jax.numpy as jnp
from flax import struct
from gymnax.environments import environment, spaces

# The goal is drawn at least this far from the obstacle's edge, so it stays reachable with room to spare.
GOAL_MARGIN = 0.1
# A point projected onto the boundary is placed this far outside, so float error never leaves it inside.
BOUNDARY_EPS = 1e-5
# Free positions are drawn by rejection from this many uniform candidates (all rejected: ~1e-20 by default).
NUM_CANDIDATES = 32


@struct.dataclass
class EnvState(environment.EnvState):
    pos: jax.Array  # float32[2]
    goal: jax.Array  # float32[2]
    time: int


@struct.dataclass
class EnvParams(environment.EnvParams):
    goal: jax.Array = struct.field(default_factory=lambda: jnp.array([0.75, 0.75], jnp.float32))
    fixed_goal: bool = False
    obstacle_r: float = 0.5
    obstacle_theta: float = jnp.pi / 4
    obstacle_radius: float = 0.0  # <= 0: no obstacle
    step_size: float = 0.1
    goal_radius: float = 0.1
    terminate_on_goal: bool = False  # end the episode on reaching the goal instead of re-drawing the agent
    max_steps_in_episode: int = 20


def obstacle_centre(params: EnvParams) -> jax.Array:
    return params.obstacle_r * jnp.stack([jnp.cos(params.obstacle_theta), jnp.sin(params.obstacle_theta)])


def inside_obstacle(params: EnvParams, pos: jax.Array) -> jax.Array:
    """True where ``pos`` (``[..., 2]``) lies strictly inside the obstacle; always False without one."""
    dist = jnp.linalg.norm(pos - obstacle_centre(params), axis=-1)
    return (params.obstacle_radius > 0) & (dist < params.obstacle_radius)


def _project_out(params: EnvParams, new: jax.Array, old: jax.Array) -> jax.Array:
    centre = obstacle_centre(params)
    offset = new - centre
    norm = jnp.linalg.norm(offset)
    # Landing exactly on the centre leaves the ray undefined: fall back to the ray through the old position.
    ray = jnp.where(norm > 1e-8, offset, old - centre)
    ray = ray / jnp.maximum(jnp.linalg.norm(ray), 1e-12)
    on_boundary = centre + (params.obstacle_radius + BOUNDARY_EPS) * ray
    return jnp.where(inside_obstacle(params, new), on_boundary, new)


def apply_action(params: EnvParams, pos: jax.Array, action: jax.Array) -> jax.Array:
    """Deterministic position update (see module docstring)."""
    new = jnp.clip(pos + params.step_size * jnp.clip(action, -1.0, 1.0), -1.0, 1.0)
    new = jnp.clip(_project_out(params, new, pos), -1.0, 1.0)
    return jnp.where(inside_obstacle(params, new), pos, new)


def sample_free_position(
    key: jax.Array, params: EnvParams, avoid: jax.Array, avoid_radius: jax.Array, clearance: float = 0.0
) -> jax.Array:
    """Uniform point of the arena at least ``clearance`` outside the obstacle and ``avoid_radius`` from
    ``avoid``, by rejection over a fixed number of candidates (jittable, no while loop)."""
    candidates = jax.random.uniform(key, (NUM_CANDIDATES, 2), minval=-1.0, maxval=1.0)
    dist_obstacle = jnp.linalg.norm(candidates - obstacle_centre(params), axis=-1)
    clear = (params.obstacle_radius <= 0) | (dist_obstacle >= params.obstacle_radius + clearance)
    far = jnp.linalg.norm(candidates - avoid, axis=-1) >= avoid_radius
    ok = clear & far
    # If every candidate was rejected, take the first one pushed out of the obstacle (never inside it).
    first_ok = candidates[jnp.argmax(ok)]
    fallback = apply_action(params, _project_out(params, candidates[0], candidates[0]), jnp.zeros(2))
    return jnp.where(jnp.any(ok), first_ok, fallback)


class PointMass(environment.Environment[EnvState, EnvParams]):
    # Equal by value so jit caches (gymnax's ``step`` has ``self`` static) are shared between instances.
    def __eq__(self, other: object) -> bool:
        return type(other) is type(self)

    def __hash__(self) -> int:
        return hash(type(self))

    @property
    def default_params(self) -> EnvParams:
        return EnvParams()

    def step_env(
        self, key: jax.Array, state: EnvState, action: jax.Array, params: EnvParams
    ) -> tuple[jax.Array, EnvState, jax.Array, jax.Array, dict[Any, Any]]:
        pos = apply_action(params, state.pos, action)
        reached = jnp.linalg.norm(pos - state.goal) < params.goal_radius
        redrawn = sample_free_position(key, params, state.goal, params.goal_radius)
        redraw = reached & ~params.terminate_on_goal
        state = state.replace(pos=jnp.where(redraw, redrawn, pos), time=state.time + 1)
        terminated = reached & params.terminate_on_goal
        return (
            self.get_obs(state, params),
            state,
            reached.astype(jnp.float32),
            terminated,
            {"discount": self.discount(state, params)},
        )

    def reset_env(self, key: jax.Array, params: EnvParams) -> tuple[jax.Array, EnvState]:
        key_goal, key_pos = jax.random.split(key)
        random_goal = sample_free_position(key_goal, params, jnp.zeros(2), 0.0, clearance=GOAL_MARGIN)
        goal = jnp.where(params.fixed_goal, jnp.asarray(params.goal, jnp.float32), random_goal)
        pos = sample_free_position(key_pos, params, goal, params.goal_radius)
        state = EnvState(pos=pos, goal=goal, time=0)
        return self.get_obs(state, params), state

    def get_obs(self, state: EnvState, params: EnvParams, key=None) -> jax.Array:
        return jnp.concatenate([state.pos, state.goal]).astype(jnp.float32)

    def is_terminated(self, state: EnvState, params: EnvParams) -> jax.Array:
        reached = jnp.linalg.norm(state.pos - state.goal) < params.goal_radius
        return reached & params.terminate_on_goal

    @property
    def name(self) -> str:
        return "PointMass"

    @property
    def num_actions(self) -> int:
        return 2

    def action_space(self, params: EnvParams | None = None) -> spaces.Box:
        return spaces.Box(-1.0, 1.0, (2,), jnp.float32)

    def observation_space(self, params: EnvParams) -> spaces.Box:
        return spaces.Box(-1.0, 1.0, (4,), jnp.float32)
