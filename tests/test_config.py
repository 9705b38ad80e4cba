"""params.yaml validation: every bad key, type or value fails before any work, naming file and key."""

from pathlib import Path

import pytest

from evil.params import ConfigError, load_config

REPO = Path(__file__).resolve().parent.parent


def write(tmp_path, text: str) -> Path:
    p = tmp_path / "params.yaml"
    p.write_text(text)
    return p


def test_repo_params_load_at_every_scale():
    for scale in ("cpu", "smoke", "paper"):
        cfg = load_config(REPO / "params.yaml", [f"scale={scale}"])
        assert cfg.scale == scale
    paper = load_config(REPO / "params.yaml", ["scale=paper"])
    assert paper.evil.gridworld.population == 128
    assert paper.evil.gridworld.ppo.num_envs == 256
    assert paper.evil.gridworld.generations == 20000


def test_profile_overlays_base_and_overrides_win(tmp_path):
    p = write(
        tmp_path,
        "experts:\n  gridworld:\n    num_updates: 50\nprofiles:\n  smoke:\n    experts:\n      gridworld:\n"
        "        num_updates: 5\n",
    )
    assert load_config(p).experts.gridworld.num_updates == 50
    assert load_config(p, ["scale=smoke"]).experts.gridworld.num_updates == 5
    assert load_config(p, ["scale=smoke", "experts.gridworld.num_updates=7"]).experts.gridworld.num_updates == 7


@pytest.mark.parametrize(
    "text, key, expected",
    [
        ("experts:\n  gridworld:\n    num_updatez: 3\n", "experts.gridworld.num_updatez", "not in"),
        ("experts:\n  gridworld:\n    num_updates: many\n", "experts.gridworld.num_updates", "Integer"),
        ("evil:\n  gridworld:\n    population: 15\n", "evil.gridworld.population", "even"),
        ("evil:\n  gridworld:\n    population: 0\n", "evil.gridworld.population", ">= 2"),
        ("evil:\n  reacher:\n    sigma: 0.0\n", "evil.reacher.sigma", "> 0"),
        ("evil:\n  reacher:\n    sigma: -1.0\n", "evil.reacher.sigma", "> 0"),
        ("evil:\n  gridworld:\n    strategy: adam\n", "evil.gridworld.strategy", "open_es"),
        ("scale: huge\n", "scale", "cpu"),
        ("envs:\n  mujoco: {}\n", "envs.mujoco", "not in"),
        ("experts:\n  gridworld:\n    ppo:\n      gamma: 1.5\n", "experts.gridworld.ppo.gamma", "<= 1"),
        ("experts:\n  gridworld:\n    ppo:\n      activation: swish\n", "experts.gridworld.ppo.activation", "tanh"),
        (
            "experts:\n  cartpole:\n    ppo:\n      num_minibatches: 7\n",
            "experts.cartpole.ppo.num_minibatches",
            "divisor",
        ),
        ("envs:\n  gridworld:\n    test_door_col: 9\n", "envs.gridworld.test_door_col", "< size"),
        ("seeds: []\n", "seeds", "non-empty"),
        ("evil:\n  gridworld:\n    restarts: {count: 0}\n", "evil.gridworld.restarts.count", ">= 1"),
        (
            "evil:\n  reacher:\n    restarts: {select_at: 4, window: 5}\n",
            "evil.reacher.restarts.window",
            "<= restarts.select_at",
        ),
        ("profiles:\n  smoke:\n    evil:\n      gridworld:\n        popsize: 4\n", "profiles.smoke", "popsize"),
    ],
)
def test_bad_values_fail_naming_file_and_key(tmp_path, text, key, expected):
    p = write(tmp_path, text)
    scale = ["scale=smoke"] if text.startswith("profiles") else []
    with pytest.raises(ConfigError) as err:
        load_config(p, scale)
    msg = str(err.value)
    assert str(p) in msg and key in msg and expected in msg, msg


def test_bad_override_names_key():
    with pytest.raises(ConfigError, match="evil.gridworld.population.*even"):
        load_config(REPO / "params.yaml", ["evil.gridworld.population=3"])
    with pytest.raises(ConfigError, match="evil.gridworld.nope"):
        load_config(REPO / "params.yaml", ["evil.gridworld.nope=3"])


def test_missing_and_malformed_files(tmp_path):
    with pytest.raises(ConfigError, match="not found"):
        load_config(tmp_path / "absent.yaml")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_config(write(tmp_path, "experts: [unclosed\n"))
    with pytest.raises(ConfigError, match="mapping"):
        load_config(write(tmp_path, "- a\n- b\n"))


def test_pipeline_cli_reports_config_errors_without_traceback(tmp_path):
    import subprocess
    import sys

    p = write(tmp_path, "evil:\n  gridworld:\n    population: 3\n")
    out = subprocess.run(
        [sys.executable, "-m", "pipeline.experts", "gridworld", "--params", str(p)],
        capture_output=True,
        text=True,
        cwd=REPO,
    )
    assert out.returncode == 2
    assert "evil.gridworld.population" in out.stderr and "Traceback" not in out.stderr


@pytest.mark.parametrize(
    "text, key, expected",
    [
        ("evil:\n  gridworld:\n    init_policy: expert\n", "evil.gridworld.init_policy", "random"),
        ("evil:\n  gridworld:\n    critic_warmup: -1\n", "evil.gridworld.critic_warmup", ">= 0"),
        ("evil:\n  reacher:\n    fitness: mse\n", "evil.reacher.fitness", "action_mse"),
        ("evil:\n  reacher:\n    obs_stats: frozen\n", "evil.reacher.obs_stats", "demos"),
        ("evil:\n  reacher:\n    distill: {optimizer: rmsprop}\n", "evil.reacher.distill.optimizer", "sgd"),
        ("evil:\n  reacher:\n    bc: {epochs: 0}\n", "evil.reacher.bc.epochs", ">= 1"),
    ],
)
def test_evil_options_are_validated_naming_the_key(tmp_path, text, key, expected):
    with pytest.raises(ConfigError) as err:
        load_config(write(tmp_path, text))
    msg = str(err.value)
    assert key in msg and expected in msg, msg


def test_evil_options_default_to_the_original_algorithm_and_load():
    cfg = load_config(REPO / "params.yaml").evil.reacher
    assert (cfg.init_policy, cfg.critic_warmup, cfg.fitness, cfg.obs_stats) == ("random", 0, "cross_entropy", "running")
    assert cfg.distill.optimizer == "adam"
    over = ["evil.reacher.init_policy=bc", "evil.reacher.critic_warmup=3", "evil.reacher.fitness=action_mse"]
    cfg = load_config(REPO / "params.yaml", over + ["evil.reacher.distill.optimizer=sgd"]).evil.reacher
    assert (cfg.init_policy, cfg.critic_warmup, cfg.fitness, cfg.distill.optimizer) == ("bc", 3, "action_mse", "sgd")
