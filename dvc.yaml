# EvIL pipeline. Each stage is a thin script in pipeline/ over the core library evil/, configured by params.yaml.
# A stage lists exactly the params it reads, so changing one knob reruns only what depends on it.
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
        - results/experts/${item.env}/metrics.json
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
        - results/experts/${item.env}/metrics.json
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
        - results/experts/pointmass/recovery_sets.json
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
        - results/experts/pointmass/metrics.json
        - results/experts/pointmass/recovery_sets.json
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

  report:
    cmd: python -m pipeline.report
    deps:
      - params.yaml  # its digest is recorded in results/provenance.json
      - pipeline/report.py
      - pipeline/claims.py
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
    outs:
      - results/summary.json:
          cache: false
      - results/claims.json:
          cache: false
      - results/provenance.json:
          cache: false
