# EvIL — every knob of every stage. This file is the CPU default (`scale: cpu`); `profiles.<scale>` below
# overlays other scales (`dvc exp run -S scale=smoke` / `-S scale=paper`). The schema is evil/config.py (read by evil/params.py):
# an unknown key, a wrong type or an out-of-range value fails before any work, naming the key.

scale: cpu            # cpu | smoke | paper
seeds: [0, 1, 2]      # EvIL / baseline seeds; experts and demonstrations use the first

# --- environments: train, validation and test dynamics --------------------------------------------------------
# Every hyperparameter choice is made on the train demos or the VALIDATION dynamics (rows `dynamics: val` of stage
# transfer); the test dynamics are only reported. Each choice below says what it was made on.
envs:
  gridworld:          # 5x5, two goals in order; train: no walls; test: a wall across `test_wall_row`
    size: 5
    test_wall_row: 2
    test_door_col: 1  # the one gap in the wall
    val_wall_row: 3   # validation: another wall, its door on the other side
    val_door_col: 3
  pointmass:          # train: open arena; test: circular obstacle at polar (r, theta) with radius
    obstacle_r: 0.5
    obstacle_theta: 0.785398
    obstacle_radius: 0.25
    fixed_goal: false # true: the goal stays at (goal_x, goal_y); false: re-drawn every episode
    goal_x: 0.75
    goal_y: 0.75
    val_obstacle_theta: -0.785398  # validation: the obstacle mirrored below the diagonal
    transfer_obstacle_r: 0.45      # underspecified@obstacle's transfer arena (same fixed goal): below the diagonal,
    transfer_obstacle_theta: 0.0   # off the demos' obstacle
    transfer_obstacle_radius: 0.2
  reacher:            # gymnax Reacher-misc, T=200; test: stronger torque
    test_torque_scale: 10.0
    val_torque_scale: 5.0
  cartpole:           # gymnax CartPole-v1; gravity varies
    train_gravity: 9.8
    test_gravity: 19.6
    val_gravity: 14.7

# --- experts and demonstrations (stage experts@<env>) --------------------------------------------------------
experts:
  gridworld:
    num_updates: 800        # PPO updates (x num_envs*num_steps env steps each)
    demos: 100              # demonstration trajectories of T=30 per dynamics
    heldout: 100            # held-out expert rollouts (evaluation only)
    demo_subsets: []
    ppo:                    # gamma < 1 makes detours cost; small entropy keeps ties between equal moves soft
      num_envs: 64
      num_steps: 32
      num_minibatches: 8
      update_epochs: 8
      lr: 0.002
      anneal_lr: true
      gamma: 0.9
      ent_coef: 0.05        # soft-optimal: splits probability over equally short moves (entropy ~0.2 nats)
      hidden: 256
      activation: relu
  pointmass:
    num_updates: 300
    demos: 20
    heldout: 50
    demo_subsets: [1]       # also a single-trajectory demo set
    ppo:
      num_envs: 32
      num_steps: 20
      num_minibatches: 4
      lr: 0.003
      anneal_lr: true
      gamma: 0.95
      ent_coef: 0.0
      init_log_std: -0.5
  reacher:
    num_updates: 500
    demos: 50               # 50 trajectories of T=200
    heldout: 50
    convergence_check: true # also a PPO run twice as long: is the expert converged?
    ppo:
      num_envs: 64
      num_steps: 100
      num_minibatches: 4
      lr: 0.002
      anneal_lr: true
      gamma: 0.95
      ent_coef: 0.0
      normalize_obs: true
      init_log_std: -0.5
  cartpole:
    num_updates: 100
    demos: 10
    heldout: 20
    ppo:
      num_envs: 16
      num_steps: 64
      lr: 0.0025
      anneal_lr: true

evaluation:
  episodes: 1000            # fresh initialisations for every true-return estimate

# --- EvIL (Algorithm 1) --------------------------------------------------------------------------------------
evil:
  gridworld:
    strategy: open_es
    population: 16
    sigma: 0.03
    lr: 0.03                # 4x the paper's 7e-3: 40 generations here, 20000 in the paper
    generations: 40
    chunk: 10
    warm_start_every: 0     # warm starts from a random early mean reward made pi0 confidently wrong (CE 1.96->3.06)
    l1_lambda: 0.0
    eval_seeds: 3
    inner: {start: 5, every: 5, fixed: 0, max: 12}   # k = 5, 6, ..., 12: the true reward's CE is ~1.1 at k=5, ~0.8 at k=12
    # Two starts, the initial reward and its negation (same keys), the better by training fitness after 10
    # generations goes on (+16% env steps; AIRL's budget follows). The sign of the reward's level decides between
    # finishing fast and never finishing, the fitness is flat on each side (benchmarks/offset_scan.py), and one
    # start in three settled on the wrong side (see the issue note).
    restarts: {count: 2, select_at: 10, window: 5, mirror: true}
    # Algorithm 1's distillation: 10 plain (sub)gradient steps of the cross-entropy + l1 |w| after each ES step.
    # The ES's own random walk gives the weights the train layout never separates (agent, wall cells) |w| 0.05-0.13
    # even from R = 0, and that noise is what cost the transfer; the l1 steps take it back to ~0 (|w| <= 0.003).
    # CHOSEN ON THE VALIDATION LAYOUT (`python benchmarks/evil_probe.py gridworld <overrides> --seeds <s>`, rule:
    # highest mean val normalised return; benchmarks/NOTES.md): sgd lr 0.1 l1 0.02, seeds 100-101: 1.00, 0.99
    # (with the l1 kept off the biases, seeds 100-104: 0.95 +- 0.04); the previous Adam setting (lr 3e-4, l1 1e-4),
    # seeds 100-104: 0.21 +- 0.19; Adam lr 1e-3: 0.467, 0.113 and 3e-3: 0.051, 0.081 on seeds 100-101 (Adam moves
    # every weight ~lr per step whatever l1 is). Only l1 = 0.02 was probed with sgd. What is left is mostly the
    # reward's level (bias ~ -0.45): a per-step penalty, which on this Gridworld (the episode ends after goal 1,
    # then goal 2) has the true reward's optimal policy on every layout.
    distill: {enabled: true, steps: 10, lr: 0.1, l1: 0.02, optimizer: sgd}
    # Linear in the one-hot grid (layers 0): a 2x64 tanh MLP (10.7k weights) barely moved with 16 members in 40
    # generations (train 0.69, test -0.06 on seed 0); the linear reward (101 weights): 0.86 / 0.94.
    reward: {hidden: 64, layers: 0, activation: tanh, state_action: false, init_scale: 1.0}
    # The expert's soft recipe, sized to learn within k updates: with the true reward CE 1.37 -> 0.85 in 10 updates
    # (16 envs / tanh / ent 0: CE rose to 1.46 - the policy grew confident on tie-breaks the expert does not share).
    ppo: {num_envs: 64, num_steps: 32, num_minibatches: 4, update_epochs: 4, lr: 0.003, gamma: 0.9, ent_coef: 0.05,
          hidden: 128, activation: relu}
  reacher:
    strategy: open_es
    population: 16
    sigma: 0.03
    lr: 0.007
    generations: 10         # short: at this k the inner loop cannot learn Reacher (below); AIRL gets the same budget
    chunk: 5
    # Warm starts every generation lose on validation (`python benchmarks/evil_probe.py reacher
    # evil.reacher.warm_start_every=1 [init_policy=bc critic_warmup=5 obs_stats=demos] --seeds 100 101`): val -0.006,
    # -0.002 (with the BC start: -0.007, 0.002) against 0.062, -0.027 without; pi0 trained on each new mean drifts
    # from the expert (the mean's fitness 1.5-1.7 -> 8.1-13.0 by generation 10; from BC, seed 101: 0.37 -> 13.0).
    warm_start_every: 0
    l1_lambda: 0.0
    eval_seeds: 3
    inner: {start: 5, every: 5, fixed: 0, max: 8}
    distill: {enabled: true, steps: 10, lr: 0.0001, l1: 0.0001, optimizer: adam}
    reward: {hidden: 64, layers: 2, activation: tanh, state_action: false}
    # Chosen on the train demos' fitness signal (`python benchmarks/fitness_signal.py reacher ... --k 8 32`, probe
    # seeds 100-101; nothing looked at val or test): the paper's warm start (init_policy: bc, critic_warmup: 5,
    # obs_stats: demos) with any fitness (cross_entropy, cross_entropy_fixed_std, action_mse) does not separate the
    # true reward from R = 0 at the k this budget affords (k = 8: null - true -0.03..+0.02, members' std 0.03-0.05);
    # at k = 32 (4x the cost) the true reward beats every member (0.70 vs best 2.56) but leads R = 0 by only 0.19
    # against a members' std of 0.47-0.73. So the cheaper random start stays. Full EvIL from BC at k = 32 (MLP or
    # quadratic reward) stays at val -0.01..-0.004 on seeds 100-101 (benchmarks/NOTES.md, "reacher_optima.py"):
    # independent experts as good as the demos' one act unlike it, so no k makes this CE fitness point at the reward.
    init_policy: random
    critic_warmup: 0
    fitness: cross_entropy
    obs_stats: running
    # The expert's recipe. Even so the true reward moves a fresh agent little in k <= 40 updates (return 28-36 vs
    # random 32, expert 151; 43-74 at k = 80), so at this scale the fitness cannot tell rewards apart (see the note).
    ppo: {num_envs: 64, num_steps: 100, num_minibatches: 4, update_epochs: 4, lr: 0.002, gamma: 0.95, ent_coef: 0.0,
          normalize_obs: true, init_log_std: -0.5}

# --- the judge: fresh PPO agents trained on a recovered reward (stages online, transfer; `python -m evil.transfer`) ---
# One judge for every method: each reward is rescaled by the same rule before the judge trains on it
# (`reward_rule: true_mean_abs`: a positive factor giving it the environment's own mean |r| over the train demos'
# transitions; the factor is recorded as `judge_reward_factor`), the same budget (`num_updates`, 300 here, 3000 at
# paper scale) and the same PPO. Nothing here was tuned per method.
transfer:
  gridworld:
    num_updates: 300
    seeds: 3
    reward_rule: true_mean_abs
    ppo: {num_envs: 32, num_steps: 32, num_minibatches: 4, update_epochs: 4, lr: 0.002, anneal_lr: true, gamma: 0.9,
          ent_coef: 0.05, hidden: 128, activation: relu}
  pointmass:
    num_updates: 300
    seeds: 3
    reward_rule: true_mean_abs
    ppo: {num_envs: 32, num_steps: 20, lr: 0.003, anneal_lr: true, gamma: 0.95, ent_coef: 0.0, init_log_std: -0.5}
  reacher:
    num_updates: 300
    seeds: 3
    reward_rule: true_mean_abs
    ppo: {num_envs: 32, num_steps: 100, lr: 0.002, anneal_lr: true, gamma: 0.95, ent_coef: 0.0, normalize_obs: true,
          init_log_std: -0.5}
  cartpole:
    num_updates: 100
    seeds: 3
    reward_rule: true_mean_abs
    ppo: {num_envs: 16, num_steps: 64, lr: 0.0025, anneal_lr: true}

# --- baselines: behavioural cloning and AIRL (stages online@<env>-bc, online@<env>-airl) ----------------------
baselines:
  gridworld:
    bc: {lr: 0.001, epochs: 200, batch_size: 256, weight_decay: 0.0, patience: 20, val_fraction: 0.2}
    airl:
      match_evil_budget: true   # as many env steps as EvIL used for the same seed (reported in the metrics)
      iterations: 60            # only when match_evil_budget is false
      episodes_per_iter: 32
      ppo_updates_per_iter: 4
      disc_steps: 50
      disc_batch_size: 128
      disc_lr: 0.003
      # Fu et al.'s AIRL, the reported baseline: generator on f - log pi (`generator_reward: f`), no gradient
      # penalty. Named variants: `generator_reward: g` (g - log pi), `gp_weight: 0.1` (R1 penalty).
      gp_weight: 0.0
      # An L1 on g (`g_l1`, weights and biases, the analogue of EvIL's l1 distillation) stays 0, by validation: on
      # validation seeds 100-101 (`benchmarks/more_seeds.py ... --methods airl`, this budget) 0.01 gave -0.20,
      # -0.21 and 0.001 -0.18, -0.13 against 0.755, 0.838 at 0; g's L1 139 -> 1.4-1.8 and 17.7-20.1. Not measured:
      # f's discrimination may move into the shaping term h, from which the generator learns no task.
      g_l1: 0.0
      hidden: 64
      # Linear g and h: the parametrisation EvIL's reward gets (a like-for-like choice, not a tuned one; the first
      # pass had also compared a 2x64 MLP on the TEST layout, which no longer counts as a reason).
      layers: 0
      ent_weight: 1.0
      generator_reward: f
      reward_scale: 0.2         # the generator's own PPO only; the saved g is unscaled and the judge rescales it
      ppo: {num_envs: 16, num_steps: 32, num_minibatches: 4, update_epochs: 4, lr: 0.003, gamma: 0.9}
  reacher:
    bc: {lr: 0.001, epochs: 200, batch_size: 256, weight_decay: 0.0, patience: 20, val_fraction: 0.2}
    airl:
      match_evil_budget: true
      iterations: 60
      episodes_per_iter: 8
      ppo_updates_per_iter: 4
      disc_steps: 50
      disc_batch_size: 256
      disc_lr: 0.003
      gp_weight: 0.0            # Fu et al.'s AIRL (see gridworld)
      hidden: 64
      layers: 2                 # the parametrisation EvIL's Reacher reward gets
      ent_weight: 1.0
      generator_reward: f
      reward_scale: 0.2
      ppo: {num_envs: 16, num_steps: 100, num_minibatches: 4, update_epochs: 4, lr: 0.001, normalize_obs: true,
            init_log_std: -0.5, ent_coef: 0.0}

# --- environment recovery (stages underspecified@obstacle, underspecified@no-obstacle, gravity@cartpole) -------
recovery:
  pointmass:          # the truths are envs.pointmass (obstacle_*, goal_x, goal_y); the demos keep the goal fixed
    reward: goal_distance   # r = -||pos - goal||, the goal a genome leaf; mlp: evil.reward's network instead
    # (goal_distance cannot pay the reaching step, so its reward does not transfer even at the true goal; a sharp
    # reach indicator would, but its goal leaf is not identified at this truth: benchmarks/NOTES.md, recovery_probe)
    init_goal_x: 0.0        # where the search starts (env units): the arena centre, no truth's neighbourhood
    init_goal_y: 0.0
    init_obstacle_r: 0.3
    init_obstacle_theta: 0.0
    init_obstacle_radius: 0.15
    # Fitness = cross-entropy + model_weight x the known simulator's one-step error on the demos' transitions at the
    # member's obstacle (evil.transitions: squared miss in step lengths; a step onto the goal, re-drawn, is no
    # prediction). 0: the cross-entropy alone. Measured on the VALIDATION truth (the obstacle mirrored below the
    # diagonal, theta -0.785) and seeds 100-102 (benchmarks/NOTES.md, "The simulator's one-step error"): 30, 300 and
    # 3000 each score the truth better than the estimate the search ends at, yet the obstacle shrinks away (radius
    # 86-92 % off against 64 % at 0, centre 0.49-0.54 off against 0.38), while without an obstacle it gets out of the
    # way in 1, 2, 2 of 3 seeds (0 at 0). Neither claim passes at any weight, so 0 stays.
    model_weight: 0.0
    # Leaves are unconstrained genome values mapped into their ranges (evil.recovery.POINTMASS_RANGES), so sigma
    # and lr act on the logit scale (theta: radians). Chosen on the default truth, checked on another by override.
    evil:
      strategy: open_es
      population: 16
      sigma: 0.3
      lr: 0.1
      generations: 40
      warm_start_every: 0
      eval_seeds: 1
      inner: {start: 10, every: 1000, fixed: 10, max: 10}
      distill: {enabled: false}
      ppo: {num_envs: 32, num_steps: 20, num_minibatches: 4, lr: 0.003, anneal_lr: false, gamma: 0.95, ent_coef: 0.0,
            init_log_std: -0.5}
  cartpole:
    gravity: 15.0     # the demos' gravity (the truth the stage recovers; experts@cartpole rolls out demos there)
    init_gravity: 9.8 # where the search starts: CartPole's own gravity (the prior), never the truth
    gravity_low: 2.0  # the genome's gravity leaf u maps into (low, high) by low + (high - low) * sigmoid(u)
    gravity_high: 30.0
    learn_reward: false   # CartPole's own reward; true: the reward network (evil.reward) is learned jointly
    # Fitness = cross-entropy + model_weight x the simulator's one-step error on the demos' transitions (units: the
    # demos' variance of each dimension's one-step change). The cross-entropy alone is flat in gravity at this scale
    # (model_weight: 0; see the stage's metrics `fitness_vs_gravity`). 1000: a 1 m/s^2 error costs ~0.014, about the
    # members' cross-entropy spread, so the transition term orders members whose gravities differ by more.
    model_weight: 1000.0
    # sigma and lr act on the logit scale u (near 9.8 in (2, 30), 1 unit of u ~ 5.6 m/s^2).
    evil:
      strategy: open_es
      population: 8
      sigma: 0.1
      lr: 0.1
      generations: 30
      chunk: 1            # one generation per call: the trajectory reads the ES mean after each
      warm_start_every: 0
      eval_seeds: 1
      inner: {start: 4, every: 10, fixed: 0, max: 8}
      distill: {enabled: false}   # nothing to distil with CartPole's own reward
      ppo: {num_envs: 16, num_steps: 64, num_minibatches: 4, lr: 0.0025, anneal_lr: true}

# --- offline EvIL (stages offline@<variant>: 2a-2f and bc; evil.offline, evil.envs.learned) --------------------
# No access to the environment: every variant sees ONE expert trajectory of Pointmass (experts@pointmass's
# <demos>_demos_n1) and learns the reward inside a learned environment (2a-2e), judged in the true Pointmass of that
# set. `demos: no-obstacle`: the fixed-goal open arena, because one trajectory can show only one goal (the train
# set draws a goal per episode, which no method can generalise from one of). Every value here is a prior, set
# before any variant was judged; none was chosen on the test arena (there is none: offline is judged where the
# demos come from). The model: benchmarks/offline_model.py measures its one-step error and its use for RL.
offline:
  demos: no-obstacle
  model: {kind: vae, hidden: 64, layers: 2, latent: 2, obs_std: 0.05, beta: 1.0, steps: 2000, lr: 0.001}
  evolved: {kind: mlp, hidden: 32, layers: 1}   # 2a-2c: ES evolves this model's weights with the reward
  weak_fraction: 0.2      # 2e: the model fit on 20 % of the trajectory's transitions
  mse_weight: 1.0         # 2c: + 1.0 x the evolved model's one-step error (1: the error of predicting no motion)
  reward: {hidden: 16, layers: 1}               # 2a: r = f(||pos' - goal'||), f an MLP of the distance
  evil:
    strategy: open_es
    population: 16
    sigma: 0.03
    lr: 0.01
    generations: 30
    chunk: 1              # one generation per host call: the evolved model's error is read after each
    warm_start_every: 0
    eval_seeds: 1
    inner: {start: 10, every: 1000, fixed: 10, max: 10}
    distill: {enabled: false}
    # 2b-2f's reward MLP of (s, a): Pointmass pays the step that lands on the goal, and that step's next observation
    # is the re-drawn agent, so no reward of s' can pay it (benchmarks/NOTES.md, recovery_probe). Chosen on the
    # validation seeds 100-102 (benchmarks/offline_probe.py), never the reported 0-2: s' -> (s, a) moved 2f 0.022 ->
    # 0.110, 2d 0.043 -> 0.077, 2b 0.042 -> 0.074, 2e 0.052 -> 0.040 (BC 0.046).
    reward: {hidden: 64, layers: 2, state_action: true}
    ppo: {num_envs: 32, num_steps: 20, num_minibatches: 4, lr: 0.003, anneal_lr: false, gamma: 0.95, ent_coef: 0.0,
          init_log_std: -0.5}
  bc: {lr: 0.001, epochs: 200, patience: 20, batch_size: 256}

# --- dynamics families (stages family@<env> and transfer_family@<env>-<method>; evil.families) ----------------
# Every recovered reward (and BC's policy) judged over a seeded family of dynamics, not one test case. Member i of
# the validation half comes from seed val_seed + i, of the test half from test_seed + i (disjoint ranges, checked).
# Choices are made on the validation family only (none is made on it yet: every value here is a prior, set before
# any family was judged); the test family is reported. The judge is the transfer stage's (transfer.<env>.ppo, its
# reward rule, evaluation.episodes) at the budget below, 1 agent per member (the transfer stage trains 300 x 3).
# num_updates, chosen on the VALIDATION family's true-reward judge (PPO on the env's own reward), normalised against
# each member's oracle: Gridworld 100 (its median 0.96 of the BFS oracle); Reacher 300, because at 100 its median was
# 0.07 of the oracle (the judge does not learn Reacher in 100 updates: no reward could be judged there).
families:
  gridworld: {members: 16, val_seed: 0, test_seed: 1000, num_updates: 100, seeds: 1, density_low: 0.1,
              density_high: 0.4}
  reacher: {members: 16, val_seed: 0, test_seed: 1000, num_updates: 300, seeds: 1, torque_low: 0.3, torque_high: 10.0}
  pointmass: {members: 16, val_seed: 0, test_seed: 1000, num_updates: 100, seeds: 1, obstacle_r_low: 0.2,
              obstacle_r_high: 0.6, radius_low: 0.1, radius_high: 0.3}
  cartpole: {members: 16, val_seed: 0, test_seed: 1000, num_updates: 100, seeds: 1, gravity_low: 4.9,
             gravity_high: 24.5, length_low: 0.25, length_high: 1.0}

# --- scale profiles: partial overlays of the sections above ---------------------------------------------------
profiles:
  smoke:                    # the whole pipeline in minutes (tests)
    seeds: [0]
    evaluation: {episodes: 64}
    experts:
      gridworld: {num_updates: 20, demos: 8, heldout: 8, ppo: {num_envs: 16}}
      pointmass: {num_updates: 10, demos: 4, heldout: 4}
      reacher: {num_updates: 5, demos: 4, heldout: 4, ppo: {num_envs: 8}}
      cartpole: {num_updates: 5, demos: 4, heldout: 4}
    evil:
      # Two ES starts on gridworld, so the smoke run also goes through start selection (evil/runner.py).
      gridworld: {population: 4, generations: 4, chunk: 2, inner: {start: 2, max: 4}, distill: {steps: 10}, eval_seeds: 1,
                  restarts: {count: 2, select_at: 2, window: 1, mirror: true}}
      reacher: {population: 4, generations: 4, chunk: 2, inner: {start: 2, max: 4}, distill: {steps: 10}, eval_seeds: 1}
    baselines:
      gridworld: {bc: {epochs: 5}, airl: {episodes_per_iter: 4, disc_steps: 5}}
      reacher: {bc: {epochs: 5}, airl: {episodes_per_iter: 2, disc_steps: 5}}
    recovery:
      pointmass: {evil: {population: 4, generations: 3, inner: {start: 2, fixed: 2, max: 2}}}
      cartpole: {evil: {population: 4, generations: 3, inner: {start: 2, max: 2}, ppo: {num_envs: 8, num_steps: 32}}}
    transfer:
      gridworld: {num_updates: 5, seeds: 1}
      pointmass: {num_updates: 5, seeds: 1}
      reacher: {num_updates: 5, seeds: 1}
      cartpole: {num_updates: 5, seeds: 1}
    offline:
      model: {steps: 50}
      evil: {population: 4, generations: 2, chunk: 1, inner: {start: 2, fixed: 2, max: 2}}
      bc: {epochs: 5}
    families:
      gridworld: {members: 2, num_updates: 3}
      reacher: {members: 2, num_updates: 3}
      pointmass: {members: 2, num_updates: 3}
      cartpole: {members: 2, num_updates: 3}
  paper:                    # the paper's scale, for GPUs
    evaluation: {episodes: 1000}
    experts:
      gridworld: {num_updates: 3000, ppo: {num_envs: 256}}
      reacher: {num_updates: 2000, ppo: {num_envs: 256}}
      pointmass: {num_updates: 1000, ppo: {num_envs: 256}}
      cartpole: {num_updates: 500, ppo: {num_envs: 256}}
    transfer:
      gridworld: {num_updates: 3000, ppo: {num_envs: 256}}
      pointmass: {num_updates: 1000, ppo: {num_envs: 256}}
      reacher: {num_updates: 2000, ppo: {num_envs: 256}}
      cartpole: {num_updates: 500, ppo: {num_envs: 256}}
    families:               # the transfer judge's own budget, 3 agents per member
      gridworld: {members: 64, num_updates: 3000, seeds: 3}
      reacher: {members: 64, num_updates: 2000, seeds: 3}
      pointmass: {members: 64, num_updates: 1000, seeds: 3}
      cartpole: {members: 64, num_updates: 500, seeds: 3}
    baselines:
      gridworld:
        bc: {epochs: 200}
        airl: {episodes_per_iter: 256, ppo: {num_envs: 256, update_epochs: 8, lr: 0.001}}
      reacher:
        bc: {epochs: 200}
        airl: {episodes_per_iter: 64, ppo: {num_envs: 256, update_epochs: 8, lr: 0.001}}
    evil:
      gridworld:
        population: 128
        sigma: 0.03
        lr: 0.007
        generations: 20000
        chunk: 100
        inner: {start: 1, every: 1000, max: 40}
        reward: {hidden: 256, layers: 2}
        ppo: {num_envs: 256, num_minibatches: 4, update_epochs: 8, lr: 0.001}
      reacher:
        population: 128
        sigma: 0.03
        lr: 0.007
        generations: 2000
        chunk: 50
        inner: {start: 1, every: 100, max: 40}
        reward: {hidden: 256, layers: 2}
        ppo: {num_envs: 256, num_minibatches: 4, update_epochs: 8, lr: 0.001}
