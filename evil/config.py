"""The typed configuration: one frozen dataclass per concept, each field's default and range in one place.

`Config` composes what `params.yaml` holds. Core settings live beside their code and are used as they are:
`evil.ppo.PPOConfig` (every `ppo` section), `evil.baselines.bc.BCConfig`, `evil.baselines.airl.AIRLConfig`. The
concepts that only the pipeline composes (environments, experts, EvIL, transfer) are defined here. Ranges are
`evil.schema` field metadata; reading, overlaying and validating params.yaml is `evil.params.load_config`, which
only the boundary (pipeline/, CLIs, benchmarks, tests) imports.
"""

from __future__ import annotations

from dataclasses import dataclass, field, make_dataclass
from typing import Any

from evil.baselines.airl import AIRLConfig
from evil.baselines.bc import BCConfig
from evil.contract import ENVS, ONLINE_ENVS
from evil.envs.learned import ModelConfig
from evil.families import FamiliesConfig
from evil.networks import ACTIVATIONS, REWARD_BASES
from evil.offline import GoalDistanceRewardConfig
from evil.ppo import PPOConfig
from evil.rewards import make_learned_reward
from evil.schema import at_least, even, one_of, positive, unit

SCALES = ("cpu", "smoke", "paper")
PROFILES = tuple(s for s in SCALES if s != "cpu")  # `profiles.<name>` keys: cpu is the base itself
STRATEGIES = ("open_es", "snes", "cma_es", "sep_cma_es", "xnes")


def per_env(name: str, concept: type, envs: tuple[str, ...] = ENVS) -> type:
    """`params.yaml`'s `<section>.<env>` level: a frozen dataclass with one `concept` field per environment."""
    cls = make_dataclass(name, [(env, concept, field(default_factory=concept)) for env in envs], frozen=True)
    cls.__module__ = __name__  # picklable by name: stage workers receive the config
    return cls


# --- environments ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class GridworldEnv:
    size: int = at_least(5, 3)
    test_wall_row: int = at_least(2, 0)
    test_door_col: int = at_least(1, 0)
    # Validation layout (every choice is made on it; the test layout is only reported): another wall.
    val_wall_row: int = at_least(3, 0)
    val_door_col: int = at_least(3, 0)


@dataclass(frozen=True)
class PointmassEnv:
    # Train dynamics: open arena. Test dynamics: the same arena with the circular obstacle below.
    obstacle_r: float = at_least(0.5, 0.0)
    obstacle_theta: float = 0.785398
    obstacle_radius: float = positive(0.25)
    fixed_goal: bool = False
    goal_x: float = 0.7
    goal_y: float = 0.7
    val_obstacle_theta: float = -0.785398  # validation dynamics: the obstacle mirrored below the diagonal
    # The underspecified reward's transfer arena: the recovery demos' fixed goal, another obstacle (its own expert
    # is trained by experts@pointmass; stage underspecified@obstacle judges the recovered reward there).
    transfer_obstacle_r: float = at_least(0.45, 0.0)
    transfer_obstacle_theta: float = 0.0
    transfer_obstacle_radius: float = positive(0.2)


@dataclass(frozen=True)
class ReacherEnv:
    test_torque_scale: float = positive(10.0)
    val_torque_scale: float = positive(5.0)  # validation dynamics (choices are made here, never on the test ones)


@dataclass(frozen=True)
class CartpoleEnv:
    train_gravity: float = positive(9.8)
    test_gravity: float = positive(19.6)
    val_gravity: float = positive(14.7)  # validation dynamics


@dataclass(frozen=True)
class EnvsConfig:
    gridworld: GridworldEnv = field(default_factory=GridworldEnv)
    pointmass: PointmassEnv = field(default_factory=PointmassEnv)
    reacher: ReacherEnv = field(default_factory=ReacherEnv)
    cartpole: CartpoleEnv = field(default_factory=CartpoleEnv)


# --- experts and demonstrations -------------------------------------------------------------------------------
@dataclass(frozen=True)
class ExpertConfig:
    num_updates: int = at_least(100, 1)
    ppo: PPOConfig = field(default_factory=PPOConfig)
    demos: int = at_least(10, 1)  # demonstration trajectories (train and test dynamics each)
    heldout: int = at_least(10, 1)  # held-out expert rollouts for evaluation
    demo_subsets: list[int] = field(default_factory=list)  # extra smaller demo sets, e.g. [1] for one trajectory
    convergence_check: bool = False  # also train a PPO run twice as long and record its return
    chunk: int = at_least(100, 1)  # PPO updates per compiled call (checkpoint + progress granularity)


ExpertsConfig = per_env("ExpertsConfig", ExpertConfig)


@dataclass(frozen=True)
class EvaluationConfig:
    episodes: int = at_least(1000, 1)


# --- EvIL -----------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class InnerLoopConfig:
    start: int = at_least(1, 1)  # PPO updates per inner loop at generation 0
    every: int = at_least(10, 1)  # +1 update every `every` generations
    fixed: int = at_least(0, 0)  # > 0: a fixed number of updates (ablation)
    max: int = at_least(50, 1)  # static cap (array length of per-update metrics)


@dataclass(frozen=True)
class DistillConfig:
    enabled: bool = True
    steps: int = at_least(100, 0)
    lr: float = positive(1e-3)
    l1: float = at_least(1e-4, 0.0)
    # Algorithm 1 takes plain gradient steps (sgd): each step shrinks a weight the fit does not need by lr*l1. Adam
    # moves every such weight ~lr per step whatever l1 is, so with it the L1 coefficient is nearly inert.
    optimizer: str = one_of("adam", ("adam", "sgd"))


@dataclass(frozen=True)
class RestartConfig:
    """Independent ES starts, the best kept: all `count` starts run `select_at` generations, then only the one
    whose ES-mean fitness over its last `window` generations is lowest goes on (training demos only)."""

    count: int = at_least(1, 1)  # 1: Algorithm 1 as written, one start
    select_at: int = at_least(10, 1)
    window: int = at_least(5, 1)
    # Odd starts begin from the previous start's reward negated, all else (keys, pi0, ES noise) equal: a random
    # initial reward and its negation are equally plausible, and on a terminating task the sign of the reward's
    # level decides between finishing fast and never finishing.
    mirror: bool = False


@dataclass(frozen=True)
class RewardNetConfig:
    hidden: int = at_least(64, 1)
    layers: int = at_least(2, 0)  # 0: a linear reward of the features
    activation: str = one_of("tanh", ACTIVATIONS)
    state_action: bool = False
    init_scale: float = at_least(1.0, 0.0)  # output layer's init gain; 0: the search starts from R = 0
    basis: str = one_of("identity", REWARD_BASES)  # quadratic: also every product of two inputs (evil.networks)

    def build(self, spec):
        """The `LearnedReward` of this config for an `EnvSpec`."""
        return make_learned_reward(
            spec.obs_dim,
            spec.action_dim,
            spec.discrete,
            self.hidden,
            self.layers,
            self.activation,
            self.state_action,
            self.init_scale,
            self.basis,
        )


@dataclass(frozen=True)
class EvilConfig:
    strategy: str = one_of("open_es", STRATEGIES)
    population: int = even(16)
    sigma: float = positive(0.03)
    lr: float = positive(7e-3)
    generations: int = at_least(100, 1)
    chunk: int = at_least(10, 1)  # generations per compiled host call (checkpoint + progress granularity)
    warm_start_every: int = at_least(0, 0)  # 0: always the initial policy
    l1_lambda: float = at_least(0.0, 0.0)  # fitness = CE + l1_lambda * |theta|_1 (ablation)
    inner: InnerLoopConfig = field(default_factory=InnerLoopConfig)
    distill: DistillConfig = field(default_factory=DistillConfig)
    reward: RewardNetConfig = field(default_factory=RewardNetConfig)
    ppo: PPOConfig = field(default_factory=PPOConfig)
    eval_seeds: int = at_least(3, 1)  # PPO seeds averaged in every return check
    restarts: RestartConfig = field(default_factory=RestartConfig)
    # pi0 of every inner loop: random weights, or "bc" (behavioural cloning on the training demos with EvIL's own
    # PPO network, settings `bc`): members then start near the expert, so few PPO updates can tell rewards apart.
    init_policy: str = one_of("random", ("random", "bc"))
    bc: BCConfig = field(default_factory=BCConfig)
    # Value-only PPO updates on each member's reward before its k updates: a fresh critic's advantages are noise
    # that degrades a good pi0 (BC). Each costs one rollout: counted in inner_updates/env_steps like a PPO update.
    critic_warmup: int = at_least(0, 0)
    # Member's score on the demos. cross_entropy: -log pi(a|s) (the paper); for continuous actions also
    # cross_entropy_fixed_std (Gaussian NLL with pi0's std: a member cannot win by widening its std) and
    # action_mse (policy mean vs demo action). l1_lambda > 0 adds its L1 term to any of them.
    fitness: str = one_of("cross_entropy", ("cross_entropy", "cross_entropy_fixed_std", "action_mse"))
    # Observation statistics (ppo.normalize_obs only): "running" advances them in every PPO update; "demos" sets
    # pi0's from the training demos and freezes them, so every member is scored under the statistics it trained with.
    obs_stats: str = one_of("running", ("running", "demos"))


@dataclass(frozen=True)
class AIRLStageConfig(AIRLConfig):
    """AIRL as stage `online@<env>-airl` runs it: `AIRLConfig` plus the generator's PPO and the budget rule."""

    match_evil_budget: bool = True  # iterations chosen so AIRL simulates as many env steps as EvIL did
    ppo: PPOConfig = field(default_factory=PPOConfig)


@dataclass(frozen=True)
class BaselineEnvConfig:
    bc: BCConfig = field(default_factory=BCConfig)  # its policy network is `transfer.<env>.ppo`'s
    airl: AIRLStageConfig = field(default_factory=AIRLStageConfig)


BaselinesConfig = per_env("BaselinesConfig", BaselineEnvConfig, ONLINE_ENVS)


@dataclass(frozen=True)
class TransferConfig:
    """Fresh PPO agents trained on a recovered reward (transfer test and `python -m evil.transfer`)."""

    num_updates: int = at_least(100, 1)
    seeds: int = at_least(3, 1)  # PPO seeds averaged for every return check
    ppo: PPOConfig = field(default_factory=PPOConfig)
    # One rule for every method's reward (`evil.transfer.judge_factor`): "true_mean_abs" rescales it to the env's
    # own mean |r| over the train demos' transitions (factor recorded); "as_saved" judges it at its own scale.
    reward_rule: str = one_of("true_mean_abs", ("true_mean_abs", "as_saved"))


TransferEnvsConfig = per_env("TransferEnvsConfig", TransferConfig)
EvilEnvsConfig = per_env("EvilEnvsConfig", EvilConfig, ONLINE_ENVS)


# --- environment recovery (stages underspecified@<experiment>, gravity@cartpole) ------------------------------
@dataclass(frozen=True)
class PointmassRecoveryConfig:
    """Underspecified Pointmass: the obstacle (and the reward's goal) are genome leaves; truths are envs.pointmass.

    Leaves and their ranges: evil.recovery.POINTMASS_RANGES. `reward`: goal_distance (r = -||pos - goal||, the goal
    a leaf), goal_reach (evil.recovery.GoalReach: a smooth indicator of the step landing on the goal leaf) or mlp
    (`evil.reward`'s network; its goal estimate is the argmax of the reward over the arena)."""

    reward: str = one_of("goal_distance", ("goal_distance", "goal_reach", "mlp"))
    init_goal_x: float = 0.0  # the search starts here (env units), far from any particular truth
    init_goal_y: float = 0.0
    init_obstacle_r: float = at_least(0.3, 1e-3)
    init_obstacle_theta: float = 0.0
    init_obstacle_radius: float = at_least(0.15, 1e-3)
    # Fitness = cross-entropy + model_weight x the known simulator's one-step error on the demos' transitions at the
    # member's obstacle (evil.transitions.pointmass_step_error: squared miss in step lengths); 0: the cross-entropy.
    model_weight: float = at_least(0.0, 0.0)
    evil: EvilConfig = field(default_factory=EvilConfig)


@dataclass(frozen=True)
class CartpoleRecoveryConfig:
    """CartPole whose gravity is unknown: the genome holds gravity (and optionally the reward)."""

    gravity: float = positive(15.0)  # the truth: the demos' gravity
    # The genome's gravity leaf u is unconstrained; the simulator sees gravity_low + (high - low) * sigmoid(u),
    # so every member's gravity lies in (gravity_low, gravity_high). The ES starts at init_gravity (CartPole's own
    # 9.8: the prior, never the truth). Rule: gravity_low < init_gravity, gravity < gravity_high (the stage checks).
    init_gravity: float = positive(9.8)
    gravity_low: float = positive(2.0)
    gravity_high: float = positive(30.0)
    learn_reward: bool = False  # False: CartPole's own reward; True: the reward network is learned jointly
    # Fitness = cross-entropy + model_weight x the simulator's one-step error on the demos' transitions at the
    # member's gravity (evil.recovery_gravity.transition_error); 0: the cross-entropy alone.
    model_weight: float = at_least(0.0, 0.0)
    evil: EvilConfig = field(default_factory=EvilConfig)


@dataclass(frozen=True)
class RecoveryConfig:
    pointmass: PointmassRecoveryConfig = field(default_factory=PointmassRecoveryConfig)
    cartpole: CartpoleRecoveryConfig = field(default_factory=CartpoleRecoveryConfig)


# --- offline EvIL (stages offline@<variant>; evil.offline, evil.envs.learned) ----------------------------------
@dataclass(frozen=True)
class OfflineConfig:
    """Offline EvIL on Pointmass from ONE expert trajectory (the `<demos>_demos_n1` set of experts@pointmass).

    `model` is the transition model variants 2d / 2e fit by supervised learning (2e on `weak_fraction` of the
    transitions); `evolved` the one whose weights ES evolves in 2a-2c (an MLP: `evil.offline` says why);
    `mse_weight` weighs 2c's model error in the fitness; `reward` is 2a's known structure (an MLP of the
    agent-goal distance), every other variant uses `evil.reward`'s full reward MLP; `evil` is the ES of every
    variant, 2f (EvIL in the true Pointmass) included; `bc` is the baseline's fit on the same trajectory."""

    demos: str = one_of("no-obstacle", ("train", "no-obstacle", "obstacle"))
    model: ModelConfig = field(default_factory=ModelConfig)
    evolved: ModelConfig = field(default_factory=lambda: ModelConfig(kind="mlp", hidden=32, layers=1))
    weak_fraction: float = unit(0.2, strict_low=True)
    mse_weight: float = at_least(1.0, 0.0)
    reward: GoalDistanceRewardConfig = field(default_factory=GoalDistanceRewardConfig)
    evil: EvilConfig = field(default_factory=EvilConfig)
    bc: BCConfig = field(default_factory=BCConfig)


# --- top level ------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Config:
    scale: str = one_of("cpu", SCALES)
    seeds: list[int] = field(default_factory=lambda: [0])
    envs: EnvsConfig = field(default_factory=EnvsConfig)
    experts: ExpertsConfig = field(default_factory=ExpertsConfig)
    evaluation: EvaluationConfig = field(default_factory=EvaluationConfig)
    evil: EvilEnvsConfig = field(default_factory=EvilEnvsConfig)
    transfer: TransferEnvsConfig = field(default_factory=TransferEnvsConfig)
    baselines: BaselinesConfig = field(default_factory=BaselinesConfig)
    recovery: RecoveryConfig = field(default_factory=RecoveryConfig)
    families: FamiliesConfig = field(default_factory=FamiliesConfig)
    offline: OfflineConfig = field(default_factory=OfflineConfig)
    # Partial overlays per scale (names: PROFILES), e.g. profiles.smoke.experts.gridworld.num_updates; `cpu` is the
    # base itself. evil.params checks every profile over the base, selected or not.
    profiles: dict[str, Any] = field(default_factory=dict)
