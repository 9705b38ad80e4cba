"""Reading `params.yaml` into an `evil.config.Config`: the one loader, for the boundary only.

`load_config(path, overrides)` reads the YAML, checks it against the dataclass schema (an unknown key or a wrong
type fails naming the key), overlays the profile named by `scale` (`profiles.<scale>`), applies command-line
overrides in OmegaConf dotlist form (`evil.gridworld.population=64`, the `key=value` subset of Hydra's override
grammar), then checks every value's range (`evil.schema`) and the rules between values. Every failure is a
`ConfigError` that names the file, the key, what was expected and what was found — before any computation starts.

The pipeline stages, the CLIs, benchmarks and tests import this module; the core library (`evil.es`, `evil.ppo`,
the baselines, ...) takes the resulting dataclasses and never sees OmegaConf.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException

from evil.config import SCALES, Config
from evil.schema import ConfigError, validate

__all__ = ["ConfigError", "load_config"]


def _explain(exc: OmegaConfBaseException, where: str, prefix: str = "") -> ConfigError:
    key = getattr(exc, "full_key", None) or "?"
    if prefix:
        key = f"{prefix}.{key}"
    msg = str(exc).split("\n")[0]
    return ConfigError(f"{where}: key '{key}': {msg}")


def _writable(node):
    """A structured config of frozen dataclasses is read-only, node by node; merging needs it writable."""
    OmegaConf.set_readonly(node, None)
    for key in node.keys() if isinstance(node, DictConfig) else ():
        child = node._get_node(key)
        if isinstance(child, DictConfig):
            _writable(child)
    return node


def _validate_semantics(cfg: Config, where: str) -> None:
    if not cfg.seeds:
        raise ConfigError(f"{where}: key 'seeds': expected a non-empty list of integers, got []")
    g = cfg.envs.gridworld
    for name in ("test_wall_row", "test_door_col"):
        if getattr(g, name) >= g.size:
            raise ConfigError(
                f"{where}: key 'envs.gridworld.{name}': expected a value < size={g.size}, got {getattr(g, name)}"
            )
    for section, configs in (("experts", cfg.experts), ("evil", cfg.evil), ("transfer", cfg.transfer)):
        for f in dataclasses.fields(configs):
            sub = getattr(configs, f.name)
            ppo = sub.ppo
            if ppo.num_envs * ppo.num_steps % ppo.num_minibatches:
                raise ConfigError(
                    f"{where}: key '{section}.{f.name}.ppo.num_minibatches': expected a divisor of "
                    f"num_envs*num_steps={ppo.num_envs * ppo.num_steps}, got {ppo.num_minibatches}"
                )
    for f in dataclasses.fields(cfg.evil):
        inner = getattr(cfg.evil, f.name).inner
        restarts = getattr(cfg.evil, f.name).restarts
        if restarts.window > restarts.select_at:
            raise ConfigError(
                f"{where}: key 'evil.{f.name}.restarts.window': expected <= restarts.select_at "
                f"({restarts.select_at}), got {restarts.window}"
            )
        if max(inner.start, inner.fixed) > inner.max:
            raise ConfigError(
                f"{where}: key 'evil.{f.name}.inner.max': expected >= inner.start and inner.fixed "
                f"({max(inner.start, inner.fixed)}), got {inner.max}"
            )


def load_config(path: str | Path = "params.yaml", overrides: list[str] | tuple[str, ...] = ()) -> Config:
    """Load, overlay the scale profile, apply overrides and validate. Raises ConfigError."""
    path = Path(path)
    where = str(path)
    if not path.is_file():
        raise ConfigError(f"{where}: config file not found")
    schema = _writable(OmegaConf.structured(Config))
    try:
        raw = OmegaConf.load(path)
    except Exception as exc:  # yaml errors come in several types
        raise ConfigError(f"{where}: not valid YAML: {exc}") from exc
    if not isinstance(raw, DictConfig):
        raise ConfigError(f"{where}: expected a mapping at the top level, got {type(raw).__name__}")
    try:
        cfg = OmegaConf.merge(schema, raw)
    except OmegaConfBaseException as exc:
        raise _explain(exc, where) from exc
    try:
        cli = OmegaConf.from_dotlist(list(overrides))
    except Exception as exc:
        raise ConfigError(f"command-line overrides {list(overrides)}: {exc}") from exc
    # The scale may itself come from the command line; profiles are overlaid before the other overrides.
    scale = cli.get("scale", cfg.scale)
    if scale not in SCALES:
        raise ConfigError(f"{where}: key 'scale': expected one of {list(SCALES)}, got {scale!r}")
    profile = cfg.profiles.get(scale)
    if profile is not None:
        try:
            cfg = OmegaConf.merge(cfg, profile)
        except OmegaConfBaseException as exc:
            raise _explain(exc, where, prefix=f"profiles.{scale}") from exc
    try:
        cfg = OmegaConf.merge(cfg, cli)
    except OmegaConfBaseException as exc:
        raise _explain(exc, "command-line override") from exc
    if overrides:
        where = f"{where} (with overrides {' '.join(overrides)})"
    # Ranges first, on the merged tree: the dataclasses are then built from values already known to be valid.
    validate(Config, cfg, where)
    obj: Config = OmegaConf.to_object(cfg)
    _validate_semantics(obj, where)
    return obj
