"""Seeded families of dynamics: many EnvParams of one environment, each drawn from its own seed (issue 19).

A family half ("val" or "test") of `members` members: member i is drawn from seed `<half>_seed + i` alone, so any
member can be rebuilt by itself and the two halves share no seed (evil.params checks the ranges do not overlap).
Every member is checked before anything is judged on it: a Gridworld layout must leave every free cell reachable
(`gridworld.layout_from_strings` refuses the others, which are redrawn), physics must lie in the configured range.

What varies (config `families.<env>`, evil.config):
  gridworld  walls: density ~ U[density_low, density_high] of the cells, placed uniformly   param wall_density
  reacher    torque_scale ~ log-U[torque_low, torque_high] (gymnax Reacher-misc has no link
             lengths or damping to vary: unit links, `dt` is the integrator's step)        param torque_scale
  pointmass  obstacle centre (r ~ U, theta ~ U[-pi, pi)) and radius ~ U                      param obstacle_radius
  cartpole   gravity ~ U and pole half-length ~ U                                          param gravity

`stack(family)` is the pytree with a leading member axis that one vmapped judge takes (evil.family_judge): env
params are arguments of the compiled program, so a whole family shares one compilation. Kept out of evil/envs:
a family draws EnvParams, it is not an environment, and editing it reruns no stage that only simulates.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from evil.contract import FAMILIES
from evil.envs import cartpole, gridworld
from evil.schema import at_least, positive, unit


# --- the families' settings (params.yaml `families.<env>`; composed into evil.config.Config) ---------------------
@dataclass(frozen=True)
class FamilyConfig:
    """A seeded family of dynamics and the judge that runs over it. Member i of the validation half is drawn from
    seed `val_seed + i`, of the test half from `test_seed + i`; the two seed ranges must not overlap. The judge is
    the transfer stage's (fresh PPO agents, `transfer.<env>.ppo` and its reward rule, `evaluation.episodes`) at its
    own budget: `num_updates` PPO updates, `seeds` agents per member, every member in one vmapped call."""

    members: int = at_least(16, 1)  # per half
    val_seed: int = at_least(0, 0)
    test_seed: int = at_least(1000, 0)
    num_updates: int = at_least(100, 1)
    seeds: int = at_least(1, 1)


@dataclass(frozen=True)
class GridworldFamily(FamilyConfig):
    # Walls: each member's density is drawn uniformly in [density_low, density_high] (fraction of cells walled);
    # layouts whose free cells are not all connected are redrawn.
    density_low: float = unit(0.1)
    density_high: float = unit(0.4)


@dataclass(frozen=True)
class ReacherFamily(FamilyConfig):
    # gymnax Reacher-misc exposes torque_scale and dt only (unit links, no damping): torque, log-uniform.
    torque_low: float = positive(0.3)
    torque_high: float = positive(10.0)


@dataclass(frozen=True)
class PointmassFamily(FamilyConfig):
    # The obstacle: centre at polar (r, theta) about the arena centre, theta uniform, r and radius uniform in their
    # ranges; an obstacle that would cover the goal is redrawn.
    obstacle_r_low: float = at_least(0.2, 0.0)
    obstacle_r_high: float = at_least(0.6, 0.0)
    radius_low: float = positive(0.1)
    radius_high: float = positive(0.3)


@dataclass(frozen=True)
class CartpoleFamily(FamilyConfig):
    gravity_low: float = positive(4.9)
    gravity_high: float = positive(24.5)
    length_low: float = positive(0.25)  # half the pole's length, as gymnax's `length` (default 0.5)
    length_high: float = positive(1.0)


@dataclass(frozen=True)
class FamiliesConfig:
    gridworld: GridworldFamily = field(default_factory=GridworldFamily)
    pointmass: PointmassFamily = field(default_factory=PointmassFamily)
    reacher: ReacherFamily = field(default_factory=ReacherFamily)
    cartpole: CartpoleFamily = field(default_factory=CartpoleFamily)


# The (low, high) pairs of each family's ranges: low must be below high (evil.params checks).
FAMILY_RANGES = {
    "gridworld": (("density_low", "density_high"),),
    "reacher": (("torque_low", "torque_high"),),
    "pointmass": (("obstacle_r_low", "obstacle_r_high"), ("radius_low", "radius_high")),
    "cartpole": (("gravity_low", "gravity_high"), ("length_low", "length_high")),
}


PARAM = {"gridworld": "wall_density", "reacher": "torque_scale", "pointmass": "obstacle_radius", "cartpole": "gravity"}
MAX_DRAWS = 1000  # layouts redrawn per member before the family is refused (connectivity is rarely that hard)


@dataclasses.dataclass(frozen=True)
class Member:
    index: int
    seed: int
    value: float  # the member's value of the family's parameter (`PARAM[env]`)
    described: dict[str, Any]  # what differs from the base dynamics, JSON-ready (walls as '#'/'.' rows)
    params: Any  # the EnvParams


@dataclasses.dataclass(frozen=True)
class Family:
    env: str
    half: str  # "val" | "test"
    param: str
    members: tuple[Member, ...]


def member_seeds(fcfg, half: str) -> list[int]:
    if half not in FAMILIES:
        raise ValueError(f"unknown family half {half!r}; expected one of {FAMILIES}")
    first = fcfg.val_seed if half == "val" else fcfg.test_seed
    return [first + i for i in range(fcfg.members)]


def _gridworld(rng: np.random.Generator, fcfg, base) -> tuple[float, dict, Any]:
    size = int(base.walls.shape[0])
    cells = size * size
    for _ in range(MAX_DRAWS):
        count = min(round(rng.uniform(fcfg.density_low, fcfg.density_high) * cells), cells - 3)
        flat = np.zeros(cells, bool)
        flat[rng.choice(cells, size=count, replace=False)] = True
        rows = ["".join("#" if w else "." for w in row) for row in flat.reshape(size, size)]
        try:
            walls = gridworld.layout_from_strings(rows)  # refuses unconnected free cells
        except ValueError:
            continue
        return count / cells, {"walls": rows}, base.replace(walls=walls)
    raise ValueError(f"no connected layout in {MAX_DRAWS} draws at density <= {fcfg.density_high}")


def _reacher(rng: np.random.Generator, fcfg, base) -> tuple[float, dict, Any]:
    torque = float(math.exp(rng.uniform(math.log(fcfg.torque_low), math.log(fcfg.torque_high))))
    return torque, {"torque_scale": torque}, base.replace(torque_scale=torque)


def _pointmass(rng: np.random.Generator, fcfg, base) -> tuple[float, dict, Any]:
    obstacle = {
        "obstacle_r": float(rng.uniform(fcfg.obstacle_r_low, fcfg.obstacle_r_high)),
        "obstacle_theta": float(rng.uniform(-math.pi, math.pi)),
        "obstacle_radius": float(rng.uniform(fcfg.radius_low, fcfg.radius_high)),
    }
    return obstacle["obstacle_radius"], obstacle, base.replace(**obstacle)


def _cartpole(rng: np.random.Generator, fcfg, base) -> tuple[float, dict, Any]:
    physics = {
        "gravity": float(rng.uniform(fcfg.gravity_low, fcfg.gravity_high)),
        "length": float(rng.uniform(fcfg.length_low, fcfg.length_high)),
    }
    return physics["gravity"], physics, cartpole.with_physics(base, **physics)


_DRAW = {"gridworld": _gridworld, "reacher": _reacher, "pointmass": _pointmass, "cartpole": _cartpole}


def base_params(spec):
    """The dynamics a family varies: the test dynamics (for Pointmass the arena with an obstacle, whose
    obstacle each member redraws; elsewhere the train physics with the family's parameter replaced)."""
    return spec.params("test") if spec.name == "pointmass" else spec.params("train")


def draw_member(spec, fcfg, seed: int, index: int = 0) -> Member:
    """One member from its own seed (a member does not depend on the others)."""
    rng = np.random.default_rng(seed)
    value, described, params = _DRAW[spec.name](rng, fcfg, base_params(spec))
    return Member(index, seed, float(value), described, params)


def make_family(spec, fcfg, half: str) -> Family:
    """The `half` ("val" | "test") of env `spec.name`'s family under config `fcfg` (`families.<env>`), checked."""
    members = tuple(draw_member(spec, fcfg, seed, i) for i, seed in enumerate(member_seeds(fcfg, half)))
    family = Family(spec.name, half, PARAM[spec.name], members)
    check_family(family, fcfg)
    return family


# The drawn physics and the config keys of their range (`families.<env>`).
RANGE_KEYS = {
    "reacher": {"torque_scale": ("torque_low", "torque_high")},
    "cartpole": {"gravity": ("gravity_low", "gravity_high"), "length": ("length_low", "length_high")},
    "pointmass": {
        "obstacle_r": ("obstacle_r_low", "obstacle_r_high"),
        "obstacle_radius": ("radius_low", "radius_high"),
    },
}


def check_family(family: Family, fcfg) -> None:
    """Every member valid: layouts connected with 3 free cells, physics inside the configured ranges."""
    for m in family.members:
        where = f"{family.env} {family.half} family member {m.index} (seed {m.seed})"
        if family.env == "gridworld":
            try:
                gridworld.layout_from_strings(m.described["walls"])
            except ValueError as exc:
                raise ValueError(f"{where}: {exc}") from None
            slack = 0.5 / len(m.described["walls"]) ** 2  # the wall count is the density rounded to whole cells
            if not fcfg.density_low - slack <= m.value <= fcfg.density_high + slack:
                raise ValueError(f"{where}: wall density {m.value} outside [{fcfg.density_low}, {fcfg.density_high}]")
        for name, (low_key, high_key) in RANGE_KEYS.get(family.env, {}).items():
            low, high, value = getattr(fcfg, low_key), getattr(fcfg, high_key), m.described[name]
            if not (math.isfinite(value) and low <= value <= high):
                raise ValueError(f"{where}: {name} = {value} outside [{low}, {high}] (families.{family.env})")


def stack(family: Family):
    """The members' EnvParams as one pytree with a leading member axis, and the static episode length."""
    params = [m.params for m in family.members]
    horizons = {int(p.max_steps_in_episode) for p in params}
    if len(horizons) != 1:
        raise ValueError(f"{family.env} family members differ in episode length: {sorted(horizons)}")
    stacked = jax.tree.map(lambda *leaves: jnp.stack([jnp.asarray(x) for x in leaves]), *params)
    return stacked, horizons.pop()


def describe(family: Family) -> list[dict]:
    """The members as JSON-ready records (members.json): index, seed, value and what differs."""
    return [{"member": m.index, "seed": m.seed, "value": m.value, "params": m.described} for m in family.members]
