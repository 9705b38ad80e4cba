"""Reading `params.yaml` into an `evil.config.Config`: the one loader, for the boundary only.

`load_config(path, overrides)` reads the YAML and checks the whole file before building anything: every key
against the dataclass schema (an unknown key, or a scalar where a section belongs, fails naming the key and the
keys known there), every profile's name (`profiles.<scale>`, one of `evil.config.PROFILES`), then the base alone
and the base under *every* profile, each against the types, ranges (`evil.schema`) and the rules between values.
The profile named by `scale` is overlaid, then the command-line overrides in OmegaConf dotlist form
(`evil.gridworld.population=64`, the `key=value` subset of Hydra's override grammar) are applied and the result is
checked again. An override of a profile (`profiles.smoke.seeds=[0,1]`) edits the file's profile as if written
there, before any overlay, so it takes effect. Every failure is a `ConfigError` that names the file, the key, what
was expected and what was found — before any computation starts (pipeline CLIs exit 2 on it).

The pipeline stages, the CLIs, benchmarks and tests import this module; the core library (`evil.es`, `evil.ppo`,
the baselines, ...) takes the resulting dataclasses and never sees OmegaConf.
"""

from __future__ import annotations

import dataclasses
import functools
import typing
from pathlib import Path

from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException

from evil.config import PROFILES, SCALES, Config
from evil.families import FAMILY_RANGES
from evil.schema import ConfigError, validate

__all__ = ["PROFILES", "ConfigError", "load_config"]

_NOT_IN_PROFILE = ("scale", "profiles")  # a profile overlays values; it cannot pick a scale or hold profiles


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


@functools.cache
def _schema() -> DictConfig:
    # Built once (the slowest step of a load); OmegaConf.merge copies its first argument, never changes it.
    return _writable(OmegaConf.structured(Config))


@functools.cache
def _fields(cls: type) -> dict[str, type]:
    hints = typing.get_type_hints(cls)
    return {f.name: hints[f.name] for f in dataclasses.fields(cls)}


def _found(value) -> str:
    return f"{type(value).__name__} {value!r}"


def _check_keys(cls: type, node, where: str, path: str, overlay: bool = False) -> None:
    """Every key of the plain tree `node` is a field of `cls`; a section (nested dataclass) is a mapping."""
    if not isinstance(node, dict):
        raise ConfigError(f"{where}: key '{path}': expected a mapping of {cls.__name__} keys, got {_found(node)}")
    fields = _fields(cls)
    for key, value in node.items():
        full = f"{path}.{key}" if path else str(key)
        if overlay and cls is Config and key in _NOT_IN_PROFILE:
            known = sorted(set(fields) - set(_NOT_IN_PROFILE))
            raise ConfigError(
                f"{where}: key '{full}': a profile cannot set '{key}'; expected one of {known}, got {key!r}"
            )
        if key not in fields:
            raise ConfigError(
                f"{where}: key '{full}': unknown key, not in {cls.__name__}; expected one of {sorted(fields)}, "
                f"got {key!r}"
            )
        if dataclasses.is_dataclass(fields[key]):
            _check_keys(fields[key], value, where, full)
        elif cls is Config and key == "profiles":
            _check_profiles(value, where)


def _check_profiles(profiles, where: str) -> None:
    if not isinstance(profiles, dict):
        raise ConfigError(
            f"{where}: key 'profiles': expected a mapping of profile names {list(PROFILES)} to overlays, "
            f"got {_found(profiles)}"
        )
    for name, overlay in profiles.items():
        if name not in PROFILES:
            raise ConfigError(
                f"{where}: key 'profiles.{name}': unknown profile; expected one of {list(PROFILES)} "
                f"(cpu is the base itself), got {name!r}"
            )
        if not isinstance(overlay, dict):
            raise ConfigError(
                f"{where}: key 'profiles.{name}': expected a mapping of overrides ({{}} for none), "
                f"got {_found(overlay)}"
            )
        _check_keys(Config, overlay, where, f"profiles.{name}", overlay=True)


def _has(tree: dict, dotted: str) -> bool:
    for part in dotted.split("."):
        if not isinstance(tree, dict) or part not in tree:
            return False
        tree = tree[part]
    return True


def _names(section: str) -> list[str]:
    """The per-env keys of a top-level section (`experts` -> gridworld, pointmass, ...)."""
    return list(_fields(_fields(Config)[section]))


def _validate_semantics(cfg, where: str) -> None:
    """The rules between values, on a `Config` or on the merged tree laid out like one (attribute access only)."""
    if not cfg.seeds:
        raise ConfigError(f"{where}: key 'seeds': expected a non-empty list of integers, got []")
    if min(cfg.seeds) < 0:
        raise ConfigError(f"{where}: key 'seeds': expected integers >= 0, got {list(cfg.seeds)}")
    g = cfg.envs.gridworld
    for name in ("test_wall_row", "test_door_col", "val_wall_row", "val_door_col"):
        if getattr(g, name) >= g.size:
            raise ConfigError(
                f"{where}: key 'envs.gridworld.{name}': expected a value < size={g.size}, got {getattr(g, name)}"
            )
    for name in _names("experts"):
        e = getattr(cfg.experts, name)
        if any(n < 1 or n > e.demos for n in e.demo_subsets):
            raise ConfigError(
                f"{where}: key 'experts.{name}.demo_subsets': expected sizes in [1, demos={e.demos}], "
                f"got {list(e.demo_subsets)}"
            )
    for section in ("experts", "evil", "transfer"):
        for name in _names(section):
            ppo = getattr(getattr(cfg, section), name).ppo
            if ppo.num_envs * ppo.num_steps % ppo.num_minibatches:
                raise ConfigError(
                    f"{where}: key '{section}.{name}.ppo.num_minibatches': expected a divisor of "
                    f"num_envs*num_steps={ppo.num_envs * ppo.num_steps}, got {ppo.num_minibatches}"
                )
    for name, pairs in FAMILY_RANGES.items():
        fam = getattr(cfg.families, name)
        for low, high in pairs:
            if not getattr(fam, low) < getattr(fam, high):
                raise ConfigError(
                    f"{where}: key 'families.{name}.{high}': expected a value > {low}={getattr(fam, low)}, "
                    f"got {getattr(fam, high)}"
                )
        if fam.val_seed < fam.test_seed + fam.members and fam.test_seed < fam.val_seed + fam.members:
            raise ConfigError(
                f"{where}: key 'families.{name}.test_seed': the validation members' seeds [{fam.val_seed}, "
                f"{fam.val_seed + fam.members}) and the test members' [{fam.test_seed}, "
                f"{fam.test_seed + fam.members}) overlap; got test_seed={fam.test_seed}"
            )
    cells, density = cfg.envs.gridworld.size**2, cfg.families.gridworld.density_high
    if round(density * cells) > cells - 3:  # agent, goal 1 and goal 2 need free cells
        raise ConfigError(
            f"{where}: key 'families.gridworld.density_high': expected at most {(cells - 3) / cells:.2f} (3 of the "
            f"{cells} cells stay free), got {density}"
        )
    for name in _names("evil"):
        inner, restarts = getattr(cfg.evil, name).inner, getattr(cfg.evil, name).restarts
        if restarts.window > restarts.select_at:
            raise ConfigError(
                f"{where}: key 'evil.{name}.restarts.window': expected <= restarts.select_at "
                f"({restarts.select_at}), got {restarts.window}"
            )
        if max(inner.start, inner.fixed) > inner.max:
            raise ConfigError(
                f"{where}: key 'evil.{name}.inner.max': expected >= inner.start and inner.fixed "
                f"({max(inner.start, inner.fixed)}), got {inner.max}"
            )


def _merge(base, other, where: str, prefix: str = "") -> DictConfig:
    try:
        return OmegaConf.merge(base, other)
    except OmegaConfBaseException as exc:
        raise _explain(exc, where, prefix) from exc


def _checked(cfg: DictConfig, where: str, show=None, build: bool = True) -> Config | None:
    """Ranges first, on the tree: the dataclasses are then built (`build`) from values already known to be valid."""
    try:
        validate(Config, cfg, where, show=show)
        _validate_semantics(cfg, where)
        return OmegaConf.to_object(cfg) if build else None
    except OmegaConfBaseException as exc:  # e.g. an interpolation `${...}` that does not resolve
        raise _explain(exc, where) from exc


def _read(path: Path) -> DictConfig:
    where = str(path)
    if not path.is_file():
        raise ConfigError(f"{where}: config file not found" + (" (it is a directory)" if path.is_dir() else ""))
    try:
        raw = OmegaConf.load(path)
    except OSError as exc:
        raise ConfigError(f"{where}: cannot read the file: {exc}") from exc
    except Exception as exc:  # yaml errors come in several types
        raise ConfigError(f"{where}: not valid YAML: {exc}") from exc
    if not isinstance(raw, DictConfig):
        raise ConfigError(f"{where}: expected a mapping at the top level, got {type(raw).__name__}")
    if not raw:
        # Schema defaults are not a configuration anyone chose: an empty file is a mistake, not "use defaults".
        raise ConfigError(
            f"{where}: the file is empty (or only comments); expected a mapping with the top-level keys "
            f"{sorted(_fields(Config))}, got no keys"
        )
    return raw


def _parse_overrides(overrides: list[str], path: Path) -> dict:
    where = f"command-line override ({' '.join(overrides)}) on {path}"
    try:
        cli = OmegaConf.from_dotlist(overrides)
        plain = OmegaConf.to_container(cli, resolve=False)
    except Exception as exc:  # the dotlist parser raises several types
        raise ConfigError(f"{where}: expected key=value items, got {overrides}: {exc}") from exc
    _check_keys(Config, plain, where, "")
    return plain


def load_config(path: str | Path = "params.yaml", overrides: list[str] | tuple[str, ...] = ()) -> Config:
    """Check the whole file (base and every profile), overlay the scale's profile, apply overrides, check again.

    Raises ConfigError."""
    path, overrides = Path(path), list(overrides)
    where = file_where = str(path)
    raw = _read(path)
    _check_keys(Config, OmegaConf.to_container(raw, resolve=False), where, "")
    cli = _parse_overrides(overrides, path)
    cli_profiles = cli.pop("profiles", None)
    if cli_profiles:
        # `profiles.<p>.<key>=v` edits the profile before it is overlaid (and checked) like the file's own lines.
        where = f"{where} (with overrides {' '.join(overrides)})"
        raw = _merge(raw, {"profiles": cli_profiles}, where)
    plain = OmegaConf.to_container(raw, resolve=False)
    profiles = plain.get("profiles", {})
    _check_scale(plain.get("scale", "cpu"), where, path, profiles)
    if "scale" in cli:
        _check_scale(cli["scale"], f"command-line override on {path}", path, profiles)
    scale = cli.get("scale", plain.get("scale", "cpu"))
    # The base alone, then the base under each profile: a bad base value must not hide behind the selected
    # profile, and a broken profile must not wait until someone selects it.
    base = _merge(_schema(), raw, where)
    # Only the selected one is built into dataclasses (the slow step); every other is checked on the tree.
    built = {"cpu": (base, _checked(base, where, build=not cli and scale == "cpu"))}
    for name, overlay in profiles.items():
        w = f"{where} (profile {name}: profiles.{name} over the base)"
        cfg = _merge(base, base.profiles[name], w, prefix=f"profiles.{name}")
        show = functools.partial(_shown, overlay, f"profiles.{name}")
        built[name] = (cfg, _checked(cfg, w, show, build=not cli and scale == name))
    cfg, obj = built[scale]
    if not cli:
        return obj
    cfg = _merge(cfg, cli, f"command-line override ({' '.join(overrides)}) on {file_where}")
    return _checked(cfg, f"{file_where} (with overrides {' '.join(overrides)})")


def _check_scale(scale, where: str, path: Path, profiles: dict) -> None:
    if scale not in SCALES:
        raise ConfigError(f"{where}: key 'scale': expected one of {list(SCALES)}, got {scale!r}")
    if scale != "cpu" and scale not in profiles:
        raise ConfigError(
            f"{where}: key 'scale': expected cpu or a scale with a profile in {path} "
            f"(profiles: {list(profiles)}), got {scale!r}: profiles.{scale} is missing"
        )


def _shown(overlay: dict, prefix: str, key: str) -> str:
    """A value the profile sets is named by its line in the profile; any other by its base key."""
    return f"{prefix}.{key}" if _has(overlay, key) else key
