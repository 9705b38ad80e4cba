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
    import os
    import subprocess
    import sys

    # A profile typo (issue 18: it used to run the cpu scale): exit 2 before any work, nothing written.
    p = write(tmp_path, (REPO / "params.yaml").read_text().replace("\n  smoke:", "\n  smok:"))
    out = subprocess.run(
        [sys.executable, "-m", "pipeline.experts", "gridworld", "--params", str(p)],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        env={**os.environ, "PYTHONPATH": str(REPO)},
    )
    assert out.returncode == 2, out.stderr
    assert "profiles.smok" in out.stderr and str(p) in out.stderr and "Traceback" not in out.stderr
    assert [x.name for x in tmp_path.iterdir()] == ["params.yaml"]  # no data/, no results/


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


# --- issue 18: profiles, the base, empty files and profile overrides ------------------------------------------
BASE_AND_SMOKE = (
    "evil:\n  gridworld:\n    population: {base}\nprofiles:\n  smoke:\n    evil:\n      gridworld:\n"
    "        population: {smoke}\n"
)


def fails(p, overrides=(), *needles):
    with pytest.raises(ConfigError) as err:
        load_config(p, list(overrides))
    msg = str(err.value)
    assert str(p) in msg and all(n in msg for n in needles), msg
    return msg


@pytest.mark.parametrize("scale", [[], ["scale=smoke"], ["scale=paper"]])
def test_profile_name_typo_fails_naming_it_and_the_known_ones(tmp_path, scale):
    p = write(tmp_path, "profiles:\n  smok:\n    seeds: [0]\n  paper: {}\n")
    fails(p, scale, "profiles.smok", "unknown profile", "'smoke'", "'paper'")


def test_scale_naming_a_missing_profile_fails(tmp_path):
    p = write(tmp_path, "scale: paper\nprofiles:\n  smoke: {}\n")
    fails(p, [], "key 'scale'", "profiles.paper", "'paper'")
    fails(p, ["scale=smoke"], "key 'scale'", "profiles.paper")  # the file itself is broken, whatever is selected
    p = write(tmp_path, "profiles:\n  smoke: {}\n")
    fails(p, ["scale=paper"], "command-line", "key 'scale'", "profiles.paper")
    assert load_config(p, ["scale=smoke"]).scale == "smoke"


def test_base_is_validated_before_the_profile_overlay(tmp_path):
    p = write(tmp_path, BASE_AND_SMOKE.format(base=-16, smoke=4))
    fails(p, ["scale=smoke"], "key 'evil.gridworld.population'", ">= 2", "-16")
    p = write(
        tmp_path,
        "experts:\n  cartpole:\n    ppo: {num_minibatches: 7}\nprofiles:\n  smoke:\n    experts:\n"
        "      cartpole: {ppo: {num_minibatches: 4}}\n",
    )
    fails(p, ["scale=smoke"], "experts.cartpole.ppo.num_minibatches", "divisor")


@pytest.mark.parametrize("scale", ["cpu", "smoke"])
def test_every_profile_is_validated_not_only_the_selected_one(tmp_path, scale):
    p = write(tmp_path, BASE_AND_SMOKE.format(base=16, smoke=4) + "  paper:\n    evil: {gridworld: {population: 3}}\n")
    fails(p, [f"scale={scale}"], "key 'profiles.paper.evil.gridworld.population'", "even", "3")
    p = write(tmp_path, BASE_AND_SMOKE.format(base=16, smoke=4) + "  paper:\n    evil: {reacher: {sigma: abc}}\n")
    fails(p, [f"scale={scale}"], "profiles.paper.evil.reacher.sigma", "Float", "abc")


@pytest.mark.parametrize(
    "text, needles",
    [
        ("profiles:\n  smoke:\n    scale: paper\n", ("profiles.smoke.scale", "cannot set")),
        ("profiles:\n  smoke:\n    profiles: {}\n", ("profiles.smoke.profiles", "cannot set")),
        ("profiles:\n  smoke:\n", ("profiles.smoke", "expected a mapping", "None")),
        ("profiles: [smoke]\n", ("key 'profiles'", "expected a mapping", "list")),
        ("profiles:\n  smoke:\n    experts: 3\n", ("profiles.smoke.experts", "ExpertsConfig", "3")),
        ("experts:\n  gridworld: 3\n", ("key 'experts.gridworld'", "expected a mapping", "ExpertConfig", "3")),
        ("experts:\n  gridworld:\n    num_updatez: 3\n", ("experts.gridworld.num_updatez", "'num_updates'")),
        ("envs:\n  pointmass:\n    goal_x: .nan\n", ("envs.pointmass.goal_x", "finite", "nan")),
        ("envs:\n  gridworld:\n    val_wall_row: 5\n", ("envs.gridworld.val_wall_row", "< size=5", "5")),
        ("experts:\n  cartpole:\n    demo_subsets: [11]\n", ("experts.cartpole.demo_subsets", "demos=10", "11")),
        ("seeds: [0, -1]\n", ("key 'seeds'", ">= 0", "-1")),
        ("experts:\n  gridworld:\n    num_updates: ${nowhere}\n", ("experts.gridworld.num_updates", "nowhere")),
    ],
)
def test_structure_profiles_and_values_fail_naming_file_and_key(tmp_path, text, needles):
    fails(write(tmp_path, text), [], *needles)


@pytest.mark.parametrize("text", ["", "\n\n", "# only a comment\n# and another\n"])
def test_empty_params_file_fails_instead_of_running_defaults(tmp_path, text):
    fails(write(tmp_path, text), [], "empty", "expected a mapping", "got no keys")


def test_cli_profile_override_takes_effect_and_is_validated(tmp_path):
    params = REPO / "params.yaml"
    over = "profiles.smoke.evil.gridworld.population=8"
    assert load_config(params, ["scale=smoke", over]).evil.gridworld.population == 8
    assert load_config(params, ["scale=smoke"]).evil.gridworld.population == 4
    assert load_config(params, [over]).evil.gridworld.population == 16  # cpu: the smoke profile is not overlaid
    # A base override still wins over the profile; a profile override is checked like the file's own lines.
    both = ["scale=smoke", over, "evil.gridworld.population=6"]
    assert load_config(params, both).evil.gridworld.population == 6
    fails(params, ["profiles.paper.evil.gridworld.population=3"], "profiles.paper.evil.gridworld.population", "even")
    with pytest.raises(ConfigError, match=r"profiles\.smok'.*unknown profile.*'smoke'"):
        load_config(params, ["profiles.smok.seeds=[0]"])
    with pytest.raises(ConfigError, match=r"key 'scale'.*got 'smok'"):
        load_config(params, ["scale=smok"])


@pytest.mark.parametrize(
    "text, overrides, needles",
    [
        ("profiles:\n  smok: {}\n", [], ("profiles.smok", "unknown profile")),
        (BASE_AND_SMOKE.format(base=-16, smoke=4), ["scale=smoke"], ("evil.gridworld.population", "-16")),
        ("# nothing\n", [], ("empty",)),
        ("profiles:\n  smoke: {}\n", ["profiles.smoke.seeds=[]"], ("seeds", "non-empty")),
    ],
)
def test_pipeline_parse_args_exits_2_naming_file_and_key(tmp_path, capsys, text, overrides, needles):
    from pipeline.common import parse_args

    p = write(tmp_path, text)
    with pytest.raises(SystemExit) as exit_:
        parse_args("experts", ["gridworld"], ["gridworld", *overrides, "--params", str(p)])
    assert exit_.value.code == 2
    err = capsys.readouterr().err
    assert str(p) in err and all(n in err for n in needles) and "Traceback" not in err, err
