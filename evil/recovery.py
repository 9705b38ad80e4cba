"""Environment-parameter recovery: bounded genome leaves and the Pointmass recovery genome.

A bounded leaf lives in the genome as an unconstrained real ``u``; the environment sees
``low + (high - low) * sigmoid(u)``, so ES noise never leaves the valid range and the
Gaussian search stays unbounded (no clipping, no rejected samples).
"""

from dataclasses import dataclass

import flax.linen as nn
import jax
import jax.numpy as jnp

from evil.rewards import LearnedReward


def to_bounded(u, low, high):
    """Unconstrained genome value -> value in (low, high) (scaled sigmoid, elementwise)."""
    return low + (high - low) * jax.nn.sigmoid(u)


def from_bounded(x, low, high, eps: float = 1e-6):
    """Inverse of ``to_bounded``; ``x`` is clipped just inside the open interval so the ends map finitely."""
    p = jnp.clip((jnp.asarray(x) - low) / (high - low), eps, 1.0 - eps)
    return jnp.log(p) - jnp.log1p(-p)


# --- the underspecified Pointmass ------------------------------------------------------------------------------
# Valid ranges of the Pointmass leaves (env units). The arena is [-1, 1]^2: an obstacle centre at r <= 1.2 reaches
# past the arena's edge midpoints (so "moved out of the expert's way" is reachable), a radius <= 0.6 covers at most
# a third of the arena, and 0 (no obstacle; `obstacle_radius <= 0` in evil.envs.pointmass) is the open end of its
# range. theta is not bounded (an angle; it is reported wrapped to (-pi, pi]).
POINTMASS_RANGES = {
    "goal_x": (-1.0, 1.0),
    "goal_y": (-1.0, 1.0),
    "obstacle_r": (0.0, 1.2),
    "obstacle_theta": (-float(jnp.pi), float(jnp.pi)),  # reported range only: the leaf itself is unbounded
    "obstacle_radius": (0.0, 0.6),
}
POINTMASS_PARAMS = tuple(POINTMASS_RANGES)
OBSTACLE_PARAMS = ("obstacle_r", "obstacle_theta", "obstacle_radius")
GOAL_LEAF_KINDS = ("goal_distance", "goal_reach")  # rewards whose goal is a leaf (else: an MLP's argmax)


def wrap_angle(theta):
    """An angle in (-pi, pi]."""
    return jnp.pi - jnp.mod(jnp.pi - theta, 2 * jnp.pi)


class GoalDistance(nn.Module):
    """The known-structure reward r(s') = -||pos' - goal||: one leaf `goal`, unconstrained, mapped into [-1, 1]^2.

    Input: the Pointmass observation [agent_x, agent_y, goal_x, goal_y] (the reward ignores the observed goal:
    the leaf is what is recovered)."""

    init_goal: tuple[float, float] = (0.0, 0.0)

    @nn.compact
    def __call__(self, x):
        lo, hi = POINTMASS_RANGES["goal_x"]
        u0 = from_bounded(jnp.asarray(self.init_goal, jnp.float32), lo, hi)
        goal = to_bounded(self.param("goal", lambda key: u0), lo, hi)
        return -jnp.linalg.norm(x[..., :2] - goal, axis=-1)


class GoalReach(nn.Module):
    """A known-structure reward of the agent-goal distance that survives the goal's respawn: the distance d of the
    step's landing point (pos + step_size * clip(a), the obstacle ignored) to the goal leaf, as a smooth indicator
    of reaching it plus a weak pull, r = sigmoid((goal_radius - d) / tau) - pull * d. A reward of the next
    observation cannot say "reached" here: the step that reaches the goal lands on the respawned position, so
    -||pos' - goal|| teaches agents to hover outside the goal (a small pull keeps reaching worth more than hovering).

    Input: [agent_x, agent_y, goal_x, goal_y, a_x, a_y] (a state-action `LearnedReward`'s features)."""

    init_goal: tuple[float, float] = (0.0, 0.0)
    step_size: float = 0.1
    goal_radius: float = 0.1
    tau: float = 0.02
    pull: float = 0.02

    @nn.compact
    def __call__(self, x):
        lo, hi = POINTMASS_RANGES["goal_x"]
        u0 = from_bounded(jnp.asarray(self.init_goal, jnp.float32), lo, hi)
        goal = to_bounded(self.param("goal", lambda key: u0), lo, hi)
        d = jnp.linalg.norm(x[..., :2] + self.step_size * x[..., 4:6] - goal, axis=-1)
        return jax.nn.sigmoid((self.goal_radius - d) / self.tau) - self.pull * d


@dataclass(frozen=True)
class GoalReachRewardConfig:
    """`GoalRewardConfig` for the `GoalReach` reward (step size and goal radius: the known env's)."""

    init_goal: tuple[float, float] = (0.0, 0.0)

    def build(self, spec):
        p = spec.train_params
        net = GoalReach(tuple(self.init_goal), float(p.step_size), float(p.goal_radius))
        return LearnedReward(net, spec.obs_dim, spec.action_dim, spec.discrete, True)


@dataclass(frozen=True)
class GoalRewardConfig:
    """Stands in for `EvilConfig.reward` (`RewardNetConfig`): `build(spec)` gives the goal-distance reward as a
    `LearnedReward`, so `evil.es.Evil` trains it unchanged. It has no MLP to distil or negate: keep
    `distill.enabled: false` and `restarts.count: 1` with it (`make_pointmass_evil` checks)."""

    init_goal: tuple[float, float] = (0.0, 0.0)

    def build(self, spec):
        return LearnedReward(GoalDistance(tuple(self.init_goal)), spec.obs_dim, spec.action_dim, spec.discrete, False)


def goal_of(reward_params) -> jax.Array:
    """The goal-distance reward's goal in env units."""
    lo, hi = POINTMASS_RANGES["goal_x"]
    return to_bounded(reward_params["params"]["goal"], lo, hi)


def init_env_leaves(init: dict) -> dict:
    """The genome's `env` entry (unconstrained values) for initial obstacle params in env units."""
    r_lo, r_hi = POINTMASS_RANGES["obstacle_r"]
    a_lo, a_hi = POINTMASS_RANGES["obstacle_radius"]
    return {
        "obstacle_r": from_bounded(jnp.float32(init["obstacle_r"]), r_lo, r_hi),
        "obstacle_theta": jnp.float32(init["obstacle_theta"]),
        "obstacle_radius": from_bounded(jnp.float32(init["obstacle_radius"]), a_lo, a_hi),
    }


def obstacle_of(genome) -> dict:
    """The genome's obstacle in env units (theta unwrapped, as the env uses it)."""
    env = genome["env"]
    return {
        "obstacle_r": to_bounded(env["obstacle_r"], *POINTMASS_RANGES["obstacle_r"]),
        "obstacle_theta": env["obstacle_theta"],
        "obstacle_radius": to_bounded(env["obstacle_radius"], *POINTMASS_RANGES["obstacle_radius"]),
    }


def pointmass_genome_to_env_params(genome, base_env_params):
    """`evil.es` hook: the genome's obstacle leaves written into the Pointmass EnvParams (the rest as given)."""
    return base_env_params.replace(**obstacle_of(genome))


def make_pointmass_init_genome(reward: LearnedReward, init: dict):
    """`evil.es` hook: key -> {"reward": the reward's params (goal-distance: the initial goal), "env": obstacle}"""
    env = init_env_leaves(init)
    return lambda key: {"reward": reward.init(key), "env": env}


def pointmass_set_params(base, env_cfg, name: str):
    """The Pointmass EnvParams of a recovery demo set: the goal fixed at (env_cfg.goal_x, goal_y) and
    `obstacle`: the truth obstacle (env_cfg.obstacle_*), `no-obstacle`: none, `transfer`:
    env_cfg.transfer_obstacle_*."""
    fixed = base.replace(goal=jnp.asarray([env_cfg.goal_x, env_cfg.goal_y], jnp.float32), fixed_goal=True)
    prefix = "transfer_" if name == "transfer" else ""
    if name not in ("obstacle", "no-obstacle", "transfer"):
        raise ValueError(f"unknown Pointmass recovery set {name!r}; expected obstacle, no-obstacle or transfer")
    obstacle = {k: float(getattr(env_cfg, prefix + k)) for k in OBSTACLE_PARAMS}
    if name == "no-obstacle":
        obstacle["obstacle_radius"] = 0.0
    return fixed.replace(**obstacle)


def arena_grid(n: int = 41) -> jax.Array:
    """n evenly spaced coordinates of the arena [-1, 1] (the reward maps' axes)."""
    return jnp.linspace(-1.0, 1.0, n)


def reward_on_grid(reward: LearnedReward, reward_params, goal, n: int = 41) -> jax.Array:
    """float[n, n] (rows y, columns x): the reward of landing at each grid point, the observed goal `goal`."""
    xs = arena_grid(n)
    gx, gy = jnp.meshgrid(xs, xs)
    goal = jnp.broadcast_to(jnp.asarray(goal, jnp.float32), gx.shape + (2,))
    feats = jnp.concatenate([jnp.stack([gx, gy], -1), goal], -1).reshape(-1, 4)
    if reward.state_action:  # the action 0: the landing point is the grid point itself
        feats = jnp.concatenate([feats, jnp.zeros((feats.shape[0], reward.action_dim))], -1)
    return reward.values(reward_params, feats).reshape(n, n)


def pointmass_estimates(reward: LearnedReward, genome, kind: str, observed_goal, n: int = 41) -> jax.Array:
    """float[5] in `POINTMASS_PARAMS` order, env units (theta wrapped). The goal: the goal-distance reward's leaf,
    or for an MLP reward the grid point where it is highest (its only reading of a goal)."""
    if kind in GOAL_LEAF_KINDS:
        goal = goal_of(genome["reward"])
    else:
        field_ = reward_on_grid(reward, genome["reward"], observed_goal, n)
        iy, ix = jnp.unravel_index(jnp.argmax(field_), field_.shape)
        goal = jnp.stack([arena_grid(n)[ix], arena_grid(n)[iy]])
    ob = obstacle_of(genome)
    return jnp.stack([goal[0], goal[1], ob["obstacle_r"], wrap_angle(ob["obstacle_theta"]), ob["obstacle_radius"]])


def truth_genome(genome, reward_kind: str, truth: dict) -> dict:
    """`genome` with its leaves set to `truth` (env units): the goal (goal-distance reward only) and the obstacle."""
    out = {**genome, "env": init_env_leaves(truth)}
    if reward_kind in GOAL_LEAF_KINDS:
        lo, hi = POINTMASS_RANGES["goal_x"]
        u = from_bounded(jnp.asarray([truth["goal_x"], truth["goal_y"]], jnp.float32), lo, hi)
        out["reward"] = {"params": {"goal": u}}
    return out
