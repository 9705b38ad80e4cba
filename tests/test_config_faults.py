"""Property test (issue 18): random mutations of the committed params.yaml — a key deleted, an unknown key added, a
value of another type, an out-of-range number, a profile renamed — and a random scale never raise anything but
`ConfigError`, and its message names the file and the key that was mutated. Only the config is loaded (no JAX
work), with a modest number of examples, so the test stays a few seconds."""

import math
import tempfile
from pathlib import Path

import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from evil.config import Config
from evil.params import ConfigError, load_config

REPO = Path(__file__).resolve().parent.parent
VALID = yaml.safe_load((REPO / "params.yaml").read_text())


def _paths(tree, prefix=()):
    """Every key path of the tree, sections and leaves alike."""
    out = []
    for key, value in tree.items():
        out.append((*prefix, key))
        if isinstance(value, dict):
            out.extend(_paths(value, (*prefix, key)))
    return out


PATHS = _paths(VALID)


def _at(tree, path):
    for key in path:
        tree = tree[key]
    return tree


MAPPINGS = [()] + [p for p in PATHS if isinstance(_at(VALID, p), dict)]
NUMBERS = [p for p in PATHS if isinstance(_at(VALID, p), int | float) and not isinstance(_at(VALID, p), bool)]
OTHER_TYPES = st.sampled_from(["abc", [1, "x"], {"zz": 1}, True, None, 1.5, -3, "${nowhere}", ""])
OUT_OF_RANGE = st.sampled_from([-1, 0, -1e30, 1e30, 10**15, math.inf, -math.inf, math.nan, 1e-300, 3])
NEW_NAME = st.text(alphabet="abcdefghijklmnopqrstuvwxyz_", min_size=1, max_size=8).map(lambda s: "zz" + s)


def _copy(tree):
    return yaml.safe_load(yaml.safe_dump(tree))


@st.composite
def mutations(draw):
    """(mutated tree, the key its error must name)."""
    tree = _copy(VALID)
    kind = draw(st.sampled_from(["delete", "unknown", "type", "range", "rename"]))
    if kind == "delete":
        path = draw(st.sampled_from(PATHS))
        del _at(tree, path[:-1])[path[-1]]
        return kind, tree, str(path[-1])
    if kind == "unknown":
        parent, name = draw(st.sampled_from(MAPPINGS)), draw(NEW_NAME)
        _at(tree, parent)[name] = draw(st.one_of(OTHER_TYPES, st.just({"a": 1})))
        return kind, tree, ".".join(map(str, (*parent, name)))
    if kind == "rename":
        old = draw(st.sampled_from(sorted(tree["profiles"])))
        new = draw(st.one_of(NEW_NAME, st.sampled_from(["smok", "Smoke", "cpu", "papers"])))
        tree["profiles"][new] = tree["profiles"].pop(old)
        return kind, tree, new
    path = draw(st.sampled_from(PATHS if kind == "type" else NUMBERS))
    _at(tree, path[:-1])[path[-1]] = draw(OTHER_TYPES if kind == "type" else OUT_OF_RANGE)
    return kind, tree, str(path[-1])


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow], derandomize=True, database=None)
@given(mutation=mutations(), scale=st.sampled_from([None, "cpu", "smoke", "paper"]))
def test_mutated_params_raise_only_config_errors_naming_the_key(mutation, scale):
    kind, tree, key = mutation
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "params.yaml"
        path.write_text(yaml.safe_dump(tree))
        try:
            cfg = load_config(path, [f"scale={scale}"] if scale else [])
        except ConfigError as exc:
            msg = str(exc)
            assert str(path) in msg, msg
            assert key in msg, f"{kind} of {key!r}: {msg}"
        else:
            assert isinstance(cfg, Config)
