# EvIL pipeline. Each stage is a thin script in pipeline/ over the core library evil/, configured by params.yaml.
# A stage lists exactly the params it reads, so changing one knob reruns only what depends on it.
# A stage that judges against the experts reads only their references (expert and random return per dynamics):
# it lists those keys of results/experts/<env>/*.json as params, not the whole file, whose wall times change on
# every rerun and would stale every judge downstream of an unchanged expert.
# The ablations' common base (stage ablate): each setting runs `share` x evil.gridworld.generations (at least one,
# so every scale profile keeps its proportions) under these overrides: the online stage's EvIL at half its length,
# its two mirrored ES starts selected at half its generation (5 of 20, over the last 3). Why smaller than the online
# run (40 generations): eleven settings x three seeds at the online size would take about five hours on the 2-core
# cpu machine. One start (restarts.count=1) was tried first: one reference seed in three settled on the wrong side
# of the reward's sign, the failure the mirrored start exists for, and the reference lost to R = 0 (README, Ablations).
vars:
  - ablate_base: {share: 0.5, set: "evil.gridworld.restarts.select_at=5 evil.gridworld.restarts.window=3"}

stages:
  experts:
    # `truth`: where the truth of the environment-recovery demo sets an env's experts also make lives (pointmass's
    # obstacle / no-obstacle / transfer sets: envs.pointmass; cartpole's gravity set: recovery.cartpole.gravity).
    foreach:
      gridworld: {truth: envs.gridworld}
      pointmass: {truth: envs.pointmass}
      reacher: {truth: envs.reacher}
      cartpole: {truth: recovery.cartpole.gravity}
    do:
      cmd: python -m pipeline.experts ${key}
      deps:
        - pipeline/experts.py
        - pipeline/common.py
        - evil/contract.py
        - evil/config.py
        - evil/params.py
        - evil/schema.py
        - evil/io.py
        - evil/checkpoint.py
        - evil/ppo.py
        - evil/networks.py
        - evil/demos.py
        - evil/evaluate.py
        - evil/oracles.py
        - evil/recovery.py
        - evil/envs/__init__.py
        - evil/envs/registry.py
        - evil/envs/cartpole.py
        - evil/envs/gridworld.py
        - evil/envs/pointmass.py
        - evil/envs/reacher.py
      params:
        - scale
        - seeds
        - evaluation
        - envs.${key}
        - experts.${key}
        - ${item.truth}
        - profiles.smoke.evaluation
        - profiles.smoke.experts.${key}
        - profiles.paper.evaluation
        - profiles.paper.experts.${key}
      outs:
        - data/experts/${key}
        - results/experts/${key}/trajectories.npz:
            cache: false
        - results/experts/${key}/summary_rows.json:
            cache: false
        - results/experts/${key}/recovery_sets.json:
            cache: false
      metrics:
        - results/experts/${key}/metrics.json:
            cache: false
      plots:
        - results/experts/${key}/curve_train.csv:
            cache: false
            x: env_steps
            y: true_return
        - results/experts/${key}/curve_test.csv:
            cache: false
            x: env_steps
            y: true_return

  online:
    foreach:
      gridworld-evil: {env: gridworld, method: evil, section: evil.gridworld, code: evil/es.py, budget: evil/baselines/__init__.py}
      gridworld-bc: {env: gridworld, method: bc, section: baselines.gridworld.bc, code: evil/baselines/bc.py, budget: evil/baselines/__init__.py}
      gridworld-airl: {env: gridworld, method: airl, section: baselines.gridworld.airl, code: evil/baselines/airl.py, budget: results/online/gridworld-evil/metrics.json}
      reacher-evil: {env: reacher, method: evil, section: evil.reacher, code: evil/es.py, budget: evil/baselines/__init__.py}
      reacher-bc: {env: reacher, method: bc, section: baselines.reacher.bc, code: evil/baselines/bc.py, budget: evil/baselines/__init__.py}
      reacher-airl: {env: reacher, method: airl, section: baselines.reacher.airl, code: evil/baselines/airl.py, budget: results/online/reacher-evil/metrics.json}
    do:
      cmd: python -m pipeline.online ${key}
      deps:
        - pipeline/online.py
        - pipeline/methods.py
        - pipeline/judge.py
        - pipeline/common.py
        - pipeline/resumable.py
        - evil/contract.py
        - evil/config.py
        - evil/params.py
        - evil/schema.py
        - evil/io.py
        - evil/checkpoint.py
        - pipeline/reward_maps.py
        - evil/ppo.py
        - evil/networks.py
        - evil/rewards.py
        - evil/demos.py
        - evil/evaluate.py
        - evil/transfer.py
        - evil/envs/__init__.py
        - evil/envs/registry.py
        - evil/envs/cartpole.py
        - evil/envs/gridworld.py
        - evil/envs/pointmass.py
        - evil/envs/reacher.py
        - evil/runner.py
        - evil/sharding.py
        - evil/baselines
        - ${item.code}
        - ${item.budget}
        - evil/distill.py
        - evil/fitness.py
        - evil/strategies.py
        - data/experts/${item.env}
      params:
        - scale
        - seeds
        - evaluation
        - envs.${item.env}
        - transfer.${item.env}
        - ${item.section}
        - profiles.smoke.${item.section}
        - profiles.paper.${item.section}
        - profiles.smoke.evaluation
        - profiles.smoke.transfer.${item.env}
        - profiles.paper.evaluation
        - profiles.paper.transfer.${item.env}
        - results/experts/${item.env}/metrics.json:
            - train.expert_return
            - train.random_return
            - val.expert_return
            - val.random_return
            - test.expert_return
            - test.random_return
      outs:
        - data/online/${key}
        - results/online/${key}/summary_rows.json:
            cache: false
      metrics:
        - results/online/${key}/metrics.json:
            cache: false
      plots:
        - results/online/${key}/curves.csv:
            cache: false
            x: step
            y: cross_entropy

  transfer:
    foreach:
      gridworld-evil: {env: gridworld}
      gridworld-bc: {env: gridworld}
      gridworld-airl: {env: gridworld}
      reacher-evil: {env: reacher}
      reacher-bc: {env: reacher}
      reacher-airl: {env: reacher}
    do:
      cmd: python -m pipeline.transfer ${key}
      deps:
        - pipeline/transfer.py
        - pipeline/methods.py
        - pipeline/judge.py
        - pipeline/online.py
        - pipeline/common.py
        - pipeline/resumable.py
        - evil/contract.py
        - evil/config.py
        - evil/params.py
        - evil/schema.py
        - evil/io.py
        - evil/checkpoint.py
        - pipeline/reward_maps.py
        - evil/ppo.py
        - evil/networks.py
        - evil/rewards.py
        - evil/demos.py
        - evil/evaluate.py
        - evil/transfer.py
        - evil/envs/__init__.py
        - evil/envs/registry.py
        - evil/envs/cartpole.py
        - evil/envs/gridworld.py
        - evil/envs/pointmass.py
        - evil/envs/reacher.py
        - data/online/${key}
        - results/online/${key}/metrics.json
        - data/experts/${item.env}
      params:
        - scale
        - seeds
        - evaluation
        - envs.${item.env}
        - transfer.${item.env}
        - baselines.${item.env}.bc
        - profiles.smoke.evaluation
        - profiles.smoke.transfer.${item.env}
        - profiles.paper.evaluation
        - profiles.paper.transfer.${item.env}
        - results/experts/${item.env}/metrics.json:
            - train.expert_return
            - train.random_return
            - val.expert_return
            - val.random_return
            - test.expert_return
            - test.random_return
      outs:
        - results/transfer/${key}/summary_rows.json:
            cache: false
      metrics:
        - results/transfer/${key}/metrics.json:
            cache: false

  underspecified:
    foreach: [obstacle, no-obstacle]
    do:
      cmd: python -m pipeline.underspecified ${item}
      deps:
        - pipeline/underspecified.py
        - pipeline/common.py
        - pipeline/resumable.py
        - pipeline/judge.py
        - evil/recovery.py
        - evil/transitions.py
        - evil/es.py
        - evil/strategies.py
        - evil/runner.py
        - evil/ppo.py
        - evil/rewards.py
        - evil/networks.py
        - evil/fitness.py
        - evil/fitness_health.py
        - evil/distill.py
        - evil/sharding.py
        - evil/checkpoint.py
        - evil/transfer.py
        - evil/evaluate.py
        - evil/demos.py
        - evil/demo_checks.py
        - evil/contract.py
        - evil/config.py
        - evil/params.py
        - evil/schema.py
        - evil/io.py
        - evil/envs/__init__.py
        - evil/envs/registry.py
        - evil/envs/cartpole.py
        - evil/envs/gridworld.py
        - evil/envs/pointmass.py
        - evil/envs/reacher.py
        - data/experts/pointmass
      params:
        - scale
        - seeds
        - evaluation
        - envs.pointmass
        - recovery.pointmass
        - transfer.pointmass
        - profiles.smoke.recovery.pointmass
        - profiles.smoke.evaluation
        - profiles.smoke.transfer.pointmass
        - results/experts/pointmass/recovery_sets.json:
            - transfer.expert_return
            - transfer.random_return
      outs:
        - data/underspecified/${item}
        - results/underspecified/${item}/recovered.json:
            cache: false
        - results/underspecified/${item}/arena.npz:
            cache: false
        - results/underspecified/${item}/summary_rows.json:
            cache: false
      metrics:
        - results/underspecified/${item}/metrics.json:
            cache: false
      plots:
        - results/underspecified/${item}/trajectory.csv:
            cache: false
            x: generation

  gravity:
    foreach: [cartpole]
    do:
      cmd: python -m pipeline.gravity ${item}
      deps:
        - pipeline/gravity.py
        - pipeline/common.py
        - pipeline/resumable.py
        - evil/recovery_gravity.py
        - evil/recovery.py
        - evil/transitions.py
        - evil/es.py
        - evil/strategies.py
        - evil/runner.py
        - evil/fitness.py
        - evil/fitness_health.py
        - evil/checkpoint.py
        - evil/ppo.py
        - evil/networks.py
        - evil/rewards.py
        - evil/distill.py
        - evil/demos.py
        - evil/demo_checks.py
        - evil/evaluate.py
        - evil/sharding.py
        - evil/baselines
        - evil/envs/__init__.py
        - evil/envs/registry.py
        - evil/envs/cartpole.py
        - evil/envs/gridworld.py
        - evil/envs/pointmass.py
        - evil/envs/reacher.py
        - evil/contract.py
        - evil/config.py
        - evil/params.py
        - evil/schema.py
        - evil/io.py
        - data/experts/${item}
      params:
        - scale
        - seeds
        - recovery.${item}
        - profiles.smoke.recovery.${item}
      outs:
        - results/gravity/${item}/recovered.json:
            cache: false
        - results/gravity/${item}/summary_rows.json:
            cache: false
      metrics:
        - results/gravity/${item}/metrics.json:
            cache: false
      plots:
        - results/gravity/${item}/trajectory.csv:
            cache: false
            x: generation
            y: gravity

  family:
    # An env's validation and test families of dynamics and each member's references (random, oracle, the
    # true-reward judge); what every transfer_family@<env>-<method> normalises against.
    foreach: [gridworld, reacher]
    do:
      cmd: python -m pipeline.family ${item}
      deps:
        - pipeline/family.py
        - pipeline/judge.py
        - pipeline/common.py
        - pipeline/resumable.py
        - evil/contract.py
        - evil/config.py
        - evil/params.py
        - evil/schema.py
        - evil/io.py
        - evil/ppo.py
        - evil/networks.py
        - evil/demos.py
        - evil/evaluate.py
        - evil/oracles.py
        - evil/families.py
        - evil/family_judge.py
        - evil/envs/__init__.py
        - evil/envs/registry.py
        - evil/envs/cartpole.py
        - evil/envs/gridworld.py
        - evil/envs/pointmass.py
        - evil/envs/reacher.py
      params:
        - scale
        - evaluation
        - envs.${item}
        - transfer.${item}
        - families.${item}
        - profiles.smoke.evaluation
        - profiles.smoke.transfer.${item}
        - profiles.smoke.families.${item}
        - profiles.paper.evaluation
        - profiles.paper.transfer.${item}
        - profiles.paper.families.${item}
      outs:
        - results/family/${item}/members.json:
            cache: false
        - results/family/${item}/summary_rows.json:
            cache: false
        - results/family/${item}/paths.npz:
            cache: false
      metrics:
        - results/family/${item}/metrics.json:
            cache: false

  transfer_family:
    # Every seed's recovered reward (EvIL, AIRL) or policy (BC) judged on every member of both families.
    foreach:
      gridworld-evil: {env: gridworld}
      gridworld-bc: {env: gridworld}
      gridworld-airl: {env: gridworld}
      reacher-evil: {env: reacher}
      reacher-bc: {env: reacher}
      reacher-airl: {env: reacher}
    do:
      cmd: python -m pipeline.transfer_family ${key}
      deps:
        - pipeline/transfer_family.py
        - pipeline/family.py
        - pipeline/judge.py
        - pipeline/common.py
        - pipeline/resumable.py
        - evil/contract.py
        - evil/config.py
        - evil/params.py
        - evil/schema.py
        - evil/io.py
        - evil/ppo.py
        - evil/networks.py
        - evil/demos.py
        - evil/evaluate.py
        - evil/oracles.py
        - evil/families.py
        - evil/family_judge.py
        - evil/envs/__init__.py
        - evil/envs/registry.py
        - evil/envs/cartpole.py
        - evil/envs/gridworld.py
        - evil/envs/pointmass.py
        - evil/envs/reacher.py
        - evil/rewards.py
        - evil/transfer.py
        - data/online/${key}
        - data/experts/${item.env}
        - results/family/${item.env}/members.json
      params:
        - scale
        - seeds
        - evaluation
        - envs.${item.env}
        - transfer.${item.env}
        - families.${item.env}
        - profiles.smoke.evaluation
        - profiles.smoke.transfer.${item.env}
        - profiles.smoke.families.${item.env}
        - profiles.paper.evaluation
        - profiles.paper.transfer.${item.env}
        - profiles.paper.families.${item.env}
      outs:
        - results/transfer_family/${key}/summary_rows.json:
            cache: false
        - results/transfer_family/${key}/paths.npz:
            cache: false
      metrics:
        - results/transfer_family/${key}/metrics.json:
            cache: false

  offline:
    # Offline EvIL from one Pointmass trajectory: 2a-2f (evil.offline, evil.envs.learned) and the BC baseline.
    foreach: [2a, 2b, 2c, 2d, 2e, 2f, bc]
    do:
      cmd: python -m pipeline.offline ${item}
      deps:
        - pipeline/offline.py
        - pipeline/common.py
        - pipeline/resumable.py
        - pipeline/judge.py
        - evil/offline.py
        - evil/envs/learned.py
        - evil/recovery.py
        - evil/es.py
        - evil/strategies.py
        - evil/runner.py
        - evil/ppo.py
        - evil/rewards.py
        - evil/networks.py
        - evil/fitness.py
        - evil/fitness_health.py
        - evil/distill.py
        - evil/sharding.py
        - evil/checkpoint.py
        - evil/transfer.py
        - evil/evaluate.py
        - evil/demos.py
        - evil/demo_checks.py
        - evil/obs_stats.py
        - evil/baselines/bc.py
        - evil/contract.py
        - evil/config.py
        - evil/params.py
        - evil/schema.py
        - evil/io.py
        - evil/envs/__init__.py
        - evil/envs/registry.py
        - evil/envs/cartpole.py
        - evil/envs/gridworld.py
        - evil/envs/pointmass.py
        - evil/envs/reacher.py
        - data/experts/pointmass
      params:
        - scale
        - seeds
        - evaluation
        - envs.pointmass
        - offline
        - transfer.pointmass
        - profiles.smoke.offline
        - profiles.smoke.evaluation
        - profiles.smoke.transfer.pointmass
        - results/experts/pointmass/metrics.json:
            - train.expert_return
            - train.random_return
        - results/experts/pointmass/recovery_sets.json:
            - obstacle.expert_return
            - obstacle.random_return
            - no-obstacle.expert_return
            - no-obstacle.random_return
            - transfer.expert_return
            - transfer.random_return
      metrics:
        - results/offline/${item}/metrics.json:
            cache: false
      outs:
        - results/offline/${item}/summary_rows.json:
            cache: false
        - results/offline/${item}/rollouts.npz:
            cache: false
      plots:
        - results/offline/${item}/curves.csv:
            cache: false
            x: step

  # Issue 16: the ablations (paper Fig. 4, App. D.3), each a setting of the one ES loop, never a code path. A setting
  # is params.yaml under the ablations' common base (vars `ablate_base`: `share` x evil.gridworld.generations, so
  # every scale profile keeps its proportions, and `set`) and its own `set` of overrides, checked by the one loader
  # (evil.params) like any command-line override. `budget: equal`: the reference's PPO updates (generations to fit).
  # What a setting *is* comes from its effective config (evil.ablations.roles), not from its name. `\${...}` is an
  # OmegaConf interpolation the loader resolves under the selected profile (full = the judge's training length).
  ablate:
    foreach:
      reference: {group: reference, budget: own, set: ""}
      l1-1e-3: {group: regulariser, budget: own, set: "evil.gridworld.distill.enabled=false evil.gridworld.l1_lambda=0.001"}
      l1-1e-2: {group: regulariser, budget: own, set: "evil.gridworld.distill.enabled=false evil.gridworld.l1_lambda=0.01"}
      neither: {group: regulariser, budget: own, set: "evil.gridworld.distill.enabled=false"}
      grow-every2: {group: schedule, budget: equal, set: "evil.gridworld.inner.every=2"}
      fixed-kmax: {group: schedule, budget: equal, set: "'evil.gridworld.inner.fixed=\\${evil.gridworld.inner.max}'"}
      full: {group: schedule, budget: equal, set: "'evil.gridworld.inner.fixed=\\${transfer.gridworld.num_updates}' 'evil.gridworld.inner.max=\\${transfer.gridworld.num_updates}' evil.gridworld.restarts.count=1"}
      warm-previous: {group: warm_start, budget: own, set: "evil.gridworld.warm_start_every=1"}
      warm-w5: {group: warm_start, budget: own, set: "evil.gridworld.warm_start_every=5"}
      warm-w10: {group: warm_start, budget: own, set: "evil.gridworld.warm_start_every=10"}
      warm-bc: {group: warm_start, budget: own, set: "evil.gridworld.init_policy=bc"}
    do:
      cmd: >-
        python -m pipeline.ablate ${key} --group ${item.group} --budget ${item.budget}
        --share ${ablate_base.share} --base ${ablate_base.set} --set ${item.set}
      deps:
        - pipeline/ablate.py
        - pipeline/common.py
        - pipeline/judge.py
        - pipeline/methods.py
        - pipeline/online.py
        - pipeline/resumable.py
        - pipeline/reward_maps.py
        - evil/__init__.py
        - evil/_xla.py
        - evil/ablations.py
        - evil/baselines
        - evil/checkpoint.py
        - evil/config.py
        - evil/contract.py
        - evil/demo_checks.py
        - evil/demos.py
        - evil/distill.py
        - evil/envs/__init__.py
        - evil/envs/cartpole.py
        - evil/envs/gridworld.py
        - evil/envs/learned.py
        - evil/envs/pointmass.py
        - evil/envs/reacher.py
        - evil/envs/registry.py
        - evil/es.py
        - evil/evaluate.py
        - evil/families.py
        - evil/fitness.py
        - evil/fitness_health.py
        - evil/io.py
        - evil/networks.py
        - evil/obs_stats.py
        - evil/offline.py
        - evil/oracles.py
        - evil/params.py
        - evil/ppo.py
        - evil/rewards.py
        - evil/runner.py
        - evil/schema.py
        - evil/sharding.py
        - evil/strategies.py
        - evil/transfer.py
        - data/experts/gridworld
      params:
        - scale
        - seeds
        - evaluation
        - envs.gridworld
        - transfer.gridworld
        - evil.gridworld
        - profiles.smoke.evil.gridworld
        - profiles.paper.evil.gridworld
        - profiles.smoke.evaluation
        - profiles.smoke.transfer.gridworld
        - profiles.paper.evaluation
        - profiles.paper.transfer.gridworld
        - results/experts/gridworld/metrics.json:
            - train.expert_return
            - train.random_return
            - val.expert_return
            - val.random_return
            - test.expert_return
            - test.random_return
      outs:
        - data/ablate/${key}
        - results/ablate/${key}/summary_rows.json:
            cache: false
      metrics:
        - results/ablate/${key}/metrics.json:
            cache: false
      plots:
        - results/ablate/${key}/curves.csv:
            cache: false
            x: step
            y: cross_entropy

  # Issue 16 item 3: the ES gradient's signal against k and the population, at EvIL's initial mean (train demos).
  ablate_signal:
    foreach: [gridworld]
    do:
      cmd: python -m pipeline.ablate_signal ${item} --k 1 2 4 8 --population 16 64 --pairs 4
      deps:
        - pipeline/ablate_signal.py
        - pipeline/common.py
        - pipeline/judge.py
        - pipeline/resumable.py
        - evil/es_signal.py
        - evil/es.py
        - evil/ppo.py
        - evil/networks.py
        - evil/rewards.py
        - evil/fitness.py
        - evil/distill.py
        - evil/strategies.py
        - evil/sharding.py
        - evil/demos.py
        - evil/evaluate.py
        - evil/obs_stats.py
        - evil/baselines
        - evil/config.py
        - evil/params.py
        - evil/schema.py
        - evil/io.py
        - evil/envs/__init__.py
        - evil/envs/registry.py
        - evil/envs/gridworld.py
        - data/experts/${item}
      params:
        - seeds
        - envs.${item}
        - evil.${item}
        - scale
        - profiles.smoke.evil.${item}
        - profiles.paper.evil.${item}
      metrics:
        - results/ablate_signal/${item}/metrics.json:
            cache: false
      outs:
        - results/ablate_signal/${item}/signal.csv:
            cache: false

  # Issue 16 item 5: an evolved potential Phi(s) that makes a recovered reward faster to learn (fitness: the area
  # under r's OWN learning curve, never the true reward). Both rewards are the online stage's
  # (pipeline.shaping.SOURCES). The search is smaller than the reported runs: 8 members, 4 generations, curves of a
  # third of the judge's updates; the reported agents train the judge's whole length.
  shaping:
    foreach:
      gridworld-evil: {source: data/online/gridworld-evil}
      gridworld-airl: {source: data/online/gridworld-airl}
    do:
      cmd: python -m pipeline.shaping ${key} --generations 4 --population 8 --search-share 0.34
      deps:
        - pipeline/__init__.py
        - pipeline/shaping.py
        - pipeline/common.py
        - pipeline/judge.py
        - pipeline/methods.py
        - pipeline/online.py
        - pipeline/resumable.py
        - pipeline/reward_maps.py
        - evil/__init__.py
        - evil/_xla.py
        - evil/baselines/__init__.py
        - evil/baselines/airl.py
        - evil/baselines/bc.py
        - evil/checkpoint.py
        - evil/config.py
        - evil/contract.py
        - evil/demo_checks.py
        - evil/demos.py
        - evil/distill.py
        - evil/envs/__init__.py
        - evil/envs/cartpole.py
        - evil/envs/gridworld.py
        - evil/envs/learned.py
        - evil/envs/pointmass.py
        - evil/envs/reacher.py
        - evil/envs/registry.py
        - evil/es.py
        - evil/evaluate.py
        - evil/families.py
        - evil/fitness.py
        - evil/fitness_health.py
        - evil/io.py
        - evil/networks.py
        - evil/obs_stats.py
        - evil/offline.py
        - evil/oracles.py
        - evil/params.py
        - evil/ppo.py
        - evil/rewards.py
        - evil/runner.py
        - evil/schema.py
        - evil/shaping.py
        - evil/sharding.py
        - evil/strategies.py
        - evil/transfer.py
        - ${item.source}
        - data/experts/gridworld
      params:
        - scale
        - seeds
        - evaluation
        - envs.gridworld
        - transfer.gridworld
        - evil.gridworld.population
        - profiles.smoke.seeds
        - profiles.smoke.evaluation
        - profiles.smoke.transfer.gridworld
        - profiles.smoke.evil.gridworld.population
        - profiles.paper.evaluation
        - profiles.paper.transfer.gridworld
        - profiles.paper.evil.gridworld.population
        - results/experts/gridworld/metrics.json:
            - train.expert_return
            - train.random_return
            - val.expert_return
            - val.random_return
            - test.expert_return
            - test.random_return
      outs:
        - results/shaping/${key}/summary_rows.json:
            cache: false
      metrics:
        - results/shaping/${key}/metrics.json:
            cache: false
      plots:
        - results/shaping/${key}/curves.csv:
            cache: false
            x: env_steps
            y: normalized_return

  report:
    cmd: python -m pipeline.report
    deps:
      - params.yaml  # its digest is recorded in results/provenance.json
      - pipeline/report.py
      - pipeline/claims.py
      - pipeline/claim_kit.py
      - pipeline/claims_ablate.py
      - pipeline/claims_shaping.py
      - evil/contract.py
      - results/experts/gridworld/summary_rows.json
      - results/experts/pointmass/summary_rows.json
      - results/experts/reacher/summary_rows.json
      - results/experts/cartpole/summary_rows.json
      - results/experts/gridworld/metrics.json
      - results/experts/pointmass/metrics.json
      - results/experts/reacher/metrics.json
      - results/experts/cartpole/metrics.json
      - results/online/gridworld-evil/summary_rows.json
      - results/online/gridworld-bc/summary_rows.json
      - results/online/gridworld-airl/summary_rows.json
      - results/online/reacher-evil/summary_rows.json
      - results/online/reacher-bc/summary_rows.json
      - results/online/reacher-airl/summary_rows.json
      - results/transfer/gridworld-evil/summary_rows.json
      - results/transfer/gridworld-bc/summary_rows.json
      - results/transfer/gridworld-airl/summary_rows.json
      - results/transfer/reacher-evil/summary_rows.json
      - results/transfer/reacher-bc/summary_rows.json
      - results/transfer/reacher-airl/summary_rows.json
      - results/online/reacher-evil/curves.csv
      - results/underspecified/obstacle/summary_rows.json
      - results/underspecified/obstacle/recovered.json
      - results/underspecified/no-obstacle/summary_rows.json
      - results/underspecified/no-obstacle/recovered.json
      - results/underspecified/no-obstacle/arena.npz
      - results/gravity/cartpole/summary_rows.json
      - results/gravity/cartpole/recovered.json
      - results/family/gridworld/summary_rows.json
      - results/family/reacher/summary_rows.json
      - results/transfer_family/gridworld-evil/summary_rows.json
      - results/transfer_family/gridworld-bc/summary_rows.json
      - results/transfer_family/gridworld-airl/summary_rows.json
      - results/transfer_family/reacher-evil/summary_rows.json
      - results/transfer_family/reacher-bc/summary_rows.json
      - results/transfer_family/reacher-airl/summary_rows.json
      - results/offline/2a/summary_rows.json
      - results/offline/2b/summary_rows.json
      - results/offline/2c/summary_rows.json
      - results/offline/2d/summary_rows.json
      - results/offline/2e/summary_rows.json
      - results/offline/2f/summary_rows.json
      - results/offline/bc/summary_rows.json
      - results/ablate/reference/summary_rows.json
      - results/ablate/reference/metrics.json
      - results/ablate/reference/curves.csv
      - results/ablate/l1-1e-3/summary_rows.json
      - results/ablate/l1-1e-3/metrics.json
      - results/ablate/l1-1e-3/curves.csv
      - results/ablate/l1-1e-2/summary_rows.json
      - results/ablate/l1-1e-2/metrics.json
      - results/ablate/l1-1e-2/curves.csv
      - results/ablate/neither/summary_rows.json
      - results/ablate/neither/metrics.json
      - results/ablate/neither/curves.csv
      - results/ablate/grow-every2/summary_rows.json
      - results/ablate/grow-every2/metrics.json
      - results/ablate/grow-every2/curves.csv
      - results/ablate/fixed-kmax/summary_rows.json
      - results/ablate/fixed-kmax/metrics.json
      - results/ablate/fixed-kmax/curves.csv
      - results/ablate/full/summary_rows.json
      - results/ablate/full/metrics.json
      - results/ablate/full/curves.csv
      - results/ablate/warm-previous/summary_rows.json
      - results/ablate/warm-previous/metrics.json
      - results/ablate/warm-previous/curves.csv
      - results/ablate/warm-w5/summary_rows.json
      - results/ablate/warm-w5/metrics.json
      - results/ablate/warm-w5/curves.csv
      - results/ablate/warm-w10/summary_rows.json
      - results/ablate/warm-w10/metrics.json
      - results/ablate/warm-w10/curves.csv
      - results/ablate/warm-bc/summary_rows.json
      - results/ablate/warm-bc/metrics.json
      - results/ablate/warm-bc/curves.csv
      - results/ablate_signal/gridworld/metrics.json
      - results/shaping/gridworld-evil/summary_rows.json
      - results/shaping/gridworld-evil/metrics.json
      - results/shaping/gridworld-evil/curves.csv
      - results/shaping/gridworld-airl/summary_rows.json
      - results/shaping/gridworld-airl/metrics.json
      - results/shaping/gridworld-airl/curves.csv
    outs:
      - results/summary.json:
          cache: false
      - results/claims.json:
          cache: false
      - results/provenance.json:
          cache: false
