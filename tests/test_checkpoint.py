"""The one chunked-checkpoint mechanism (evil.checkpoint): resume is exact, other settings raise, a damaged file
is discarded with a message and the run starts afresh; expert training resumes through it."""

import jax
import numpy as np
import pytest

from evil.checkpoint import ForeignCheckpoint, load_checkpoint, remove_checkpoint, run_chunked, save_checkpoint
from evil.demos import train_expert
from evil.envs import make_env
from evil.ppo import PPOConfig


class Interrupt(Exception):
    pass


def init():
    return {"x": np.linspace(0.0, 1.0, 4, dtype=np.float32), "done": np.asarray(0, np.int32)}


def step(state, end):
    x = np.array(state["x"])
    for i in range(int(state["done"]), end):
        x = np.float32(1.5) * x + np.float32(i)
    return {"x": x, "done": np.asarray(end, np.int32)}


def count(path=None, meta=None, on_chunk=None, on_resume=None):
    return run_chunked(step, init, 10, 3, path, meta, on_chunk=on_chunk, on_resume=on_resume)


def interrupt_after(n):
    calls = []

    def on_chunk(state, done):
        calls.append(done)
        if len(calls) == n:
            raise Interrupt

    return on_chunk


def test_an_interrupted_run_resumes_exactly_and_keeps_its_checkpoint(tmp_path):
    full = count()
    path, meta = tmp_path / "run.msgpack", {"seed": 1}
    with pytest.raises(Interrupt):
        count(path, meta, on_chunk=interrupt_after(2))
    resumed_at, seen = [], []
    out = count(path, meta, on_chunk=lambda s, done: seen.append(done), on_resume=resumed_at.append)
    assert resumed_at == [6] and seen == [9, 10]
    np.testing.assert_array_equal(out["x"], full["x"])
    assert int(out["done"]) == 10
    # The checkpoint stays until its owner removes it: a rerun returns at once.
    assert path.exists()
    again = count(path, meta, on_chunk=lambda s, done: pytest.fail("nothing left to run"))
    np.testing.assert_array_equal(again["x"], full["x"])
    remove_checkpoint(path)
    assert not path.exists()
    remove_checkpoint(path)  # removing a missing checkpoint is fine


def test_a_checkpoint_of_other_settings_raises_naming_the_file_and_the_setting(tmp_path):
    path = tmp_path / "run.msgpack"
    with pytest.raises(Interrupt):
        count(path, {"seed": 1, "config": {"lr": 0.1}}, on_chunk=interrupt_after(1))
    with pytest.raises(ForeignCheckpoint, match=r"run\.msgpack: checkpoint was written with a different config"):
        count(path, {"seed": 1, "config": {"lr": 0.2}})
    assert path.exists()  # not discarded: it may be exactly what the user meant to resume


@pytest.mark.parametrize(
    "damage",
    ["garbage", "truncated", "other shapes", "no meta", "a changed byte"],
)
def test_a_damaged_checkpoint_is_discarded_with_a_message_and_the_run_starts_afresh(tmp_path, capsys, damage):
    path, meta = tmp_path / "run.msgpack", {"seed": 1}
    if damage == "garbage":
        path.write_bytes(b"not a checkpoint")
    elif damage == "truncated":
        save_checkpoint(path, step(init(), 3), meta)
        path.write_bytes(path.read_bytes()[:-7])
    elif damage == "other shapes":
        save_checkpoint(path, {"x": np.zeros(5, np.float32), "done": np.asarray(3, np.int32)}, meta)
    elif damage == "a changed byte":  # still parses: only the digest tells
        save_checkpoint(path, step(init(), 3), meta)
        blob = bytearray(path.read_bytes())
        at = blob.index(np.asarray(step(init(), 3)["x"]).tobytes())
        blob[at] ^= 0x40
        path.write_bytes(bytes(blob))
    else:  # a bare state, as an older format wrote it
        from evil.io import save_params

        save_params(path, step(init(), 3))
    resumed = []
    out = count(path, meta, on_resume=resumed.append)
    assert resumed == []
    np.testing.assert_array_equal(out["x"], count()["x"])
    err = capsys.readouterr().err
    assert str(path) in err and "discarding the damaged checkpoint" in err and "starting afresh" in err
    # The fresh run wrote a good checkpoint in its place.
    np.testing.assert_array_equal(load_checkpoint(path, init(), meta)["x"], out["x"])


def test_expert_training_resumes_from_its_checkpoint_bit_identically(tmp_path):
    spec = make_env("cartpole")
    cfg = PPOConfig(num_envs=4, num_steps=8, num_minibatches=2, update_epochs=1, hidden=8, layers=1)
    key = jax.random.PRNGKey(4)
    train = lambda **kw: train_expert(cfg, spec.env, spec.train_params, key, 5, chunk=2, **kw)
    agent, curve = train()
    path = tmp_path / "expert.msgpack"
    with pytest.raises(Interrupt):
        train(checkpoint=path, on_chunk=interrupt_after(1))
    assert path.exists()
    resumed = []
    agent2, curve2 = train(checkpoint=path, on_resume=resumed.append)
    assert resumed == [2] and not path.exists()  # the finished run removed its checkpoint
    for name in curve:
        np.testing.assert_array_equal(curve2[name], curve[name], err_msg=name)
    for a, b in zip(jax.tree.leaves(agent2), jax.tree.leaves(agent), strict=True):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
