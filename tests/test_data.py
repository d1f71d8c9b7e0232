"""OGBench-format loading (both formats), relabelling, generated files, bad files, and the replay buffer."""

import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjx_o2o.data import buffer as replay
from mjx_o2o.data.datasets import ACTION_CLIP, DatasetError, read_npz, relabel, to_transitions


def _episodes(num=3, length=5, obs_dim=4):
    """States numbered 0..num*length-1 so shifts are easy to check; the last step of each episode is terminal."""
    count = num * length
    obs = np.arange(count, dtype=np.float32)[:, None].repeat(obs_dim, 1)
    terminals = np.zeros(count, bool)
    terminals[length - 1::length] = True
    actions = np.linspace(-2, 2, count * 2, dtype=np.float32).reshape(count, 2)
    qpos = obs[:, :2].copy()
    return {"observations": obs, "actions": actions, "terminals": terminals, "qpos": qpos, "qvel": qpos * 0}


def test_default_format_pairs_each_state_with_its_successor():
    raw = _episodes()
    data = to_transitions(raw)
    assert len(data["observations"]) == 3 * 4  # each episode loses its last state
    np.testing.assert_array_equal(data["next_observations"][:, 0], data["observations"][:, 0] + 1)
    np.testing.assert_array_equal(np.flatnonzero(data["terminals"]), [3, 7, 11])  # last transition per episode
    assert np.abs(data["actions"]).max() == pytest.approx(ACTION_CLIP)
    assert data["qpos"].shape == (12, 2)


def test_compact_format_marks_valids_and_two_terminals():
    data = to_transitions(_episodes(), compact=True)
    assert len(data["observations"]) == 15
    np.testing.assert_array_equal(np.flatnonzero(data["valids"] == 0), [4, 9, 14])
    np.testing.assert_array_equal(np.flatnonzero(data["terminals"]), [3, 4, 8, 9, 13, 14])


def test_relabel_uses_env_success_on_each_state(pointmass):
    raw = _episodes()
    raw["qpos"][2] = [0.6, 0.4]  # task 1's goal
    data = relabel(to_transitions(raw), pointmass)
    expected_success = np.zeros(12)
    expected_success[2] = 1
    np.testing.assert_array_equal(data["masks"], 1 - expected_success)
    np.testing.assert_array_equal(data["rewards"], expected_success - 1)


def test_generated_dataset_is_ogbench_format(pointmass_dataset, data_dir):
    dataset, path = pointmass_dataset
    raw = read_npz(path)
    assert raw["observations"].dtype == np.float32 and raw["actions"].dtype == np.float32
    assert raw["terminals"].dtype == bool and raw["terminals"].sum() == 200
    assert np.all(np.diff(np.flatnonzero(raw["terminals"])) == 201)  # 200 episodes of 201 steps
    val = read_npz(path.with_name(path.stem + "-val.npz"))
    assert val["terminals"].sum() == 20  # 10 % validation episodes
    manifest = json.loads(path.with_name("pointmass-noisy-v0.manifest.json").read_text())
    assert manifest["num_episodes"] == 200 and len(manifest["config_hash"]) == 16
    assert set(manifest["timing"]) == {"collect_s", "call_s", "transitions_per_s_after_compile", "train_write_s",
                                       "val_write_s"}
    assert len(manifest["timing"]["call_s"]) == 1 and manifest["timing"]["transitions_per_s_after_compile"] is None
    assert manifest["episodes_per_batch"] == 220  # both splits in one call of the 256 allowed, nothing padded
    train_starts = raw["observations"][np.flatnonzero(raw["terminals"])[:-1] + 1]
    assert not (train_starts == val["observations"][0]).all(axis=1).any()  # val's episodes are new ones
    assert 0.0 < (dataset["rewards"] == 0).mean() < 0.2  # the goal is visited, but rarely
    np.testing.assert_array_equal(dataset["observations"][:, :2], dataset["qpos"])  # obs = qpos ‖ qvel


def test_even_batches_pad_at_most_one_episode_per_call():
    from mjx_o2o.data.generate import even_batch_size

    assert [even_batch_size(1100, cap) for cap in (512, 1100, 4096, 256)] == [367, 1100, 1100, 220]
    assert even_batch_size(7, 1) == 1


def test_generation_never_overwrites(data_dir, pointmass_dataset):
    from mjx_o2o.data.generate import generate_dataset

    with pytest.raises(FileExistsError, match="--overwrite"):
        generate_dataset("pointmass", data_dir)


@pytest.mark.parametrize("damage, message", [
    (lambda d: d.pop("actions"), "lacks keys"),
    (lambda d: d.update(actions=d["actions"][:-1]), "different lengths"),
    (lambda d: d.update(terminals=np.zeros_like(d["terminals"])), "truncated"),
    (lambda d: d["observations"].__setitem__((0, 0), np.nan), "NaN"),
])
def test_bad_datasets_name_the_problem(tmp_path, damage, message):
    raw = _episodes()
    damage(raw)
    np.savez(tmp_path / "bad.npz", **raw)
    with pytest.raises(DatasetError, match=message):
        read_npz(tmp_path / "bad.npz")


def test_missing_and_corrupt_files(tmp_path):
    with pytest.raises(DatasetError, match="does not exist.*data generate"):
        read_npz(tmp_path / "nothing.npz")
    (tmp_path / "corrupt.npz").write_bytes(b"not a zip file")
    with pytest.raises(DatasetError, match="unreadable"):
        read_npz(tmp_path / "corrupt.npz")


def _transitions(start, count):
    values = jnp.arange(start, start + count, dtype=jnp.float32)
    return {"observations": values[:, None].repeat(3, 1), "actions": values[:, None].repeat(2, 1),
            "rewards": values, "next_observations": values[:, None].repeat(3, 1), "masks": values,
            "terminals": values}


def test_buffer_is_circular():
    buffer = replay.empty(3, 2, capacity=5)
    buffer = jax.jit(replay.insert)(buffer, _transitions(0, 4))
    assert int(buffer.size) == 4 and int(buffer.insert_index) == 4
    buffer = jax.jit(replay.insert)(buffer, _transitions(4, 3))  # 4, 5, 6: 5 and 6 overwrite rows 0, 1
    assert int(buffer.size) == 5 and int(buffer.insert_index) == 2
    np.testing.assert_array_equal(buffer.data["rewards"], [5, 6, 2, 3, 4])


def test_buffer_samples_only_valid_rows():
    buffer = replay.insert(replay.empty(3, 2, capacity=100), _transitions(1, 7))
    batch = jax.jit(replay.sample, static_argnums=2)(buffer, jax.random.PRNGKey(0), 4096)
    values = np.asarray(batch["rewards"])
    assert set(np.unique(values)) == set(range(1, 8))  # rows 0..6 only, all of them


def test_mixture_takes_the_offline_fraction():
    offline = replay.insert(replay.empty(3, 2, capacity=10), _transitions(100, 10))
    online = replay.insert(replay.empty(3, 2, capacity=10), _transitions(0, 10))
    batch = replay.sample_mixture(offline, online, jax.random.PRNGKey(1), 256, 0.25)
    assert int((np.asarray(batch["rewards"]) >= 100).sum()) == 64


def test_from_arrays_refuses_overflow():
    with pytest.raises(ValueError, match="capacity"):
        replay.from_arrays({k: np.asarray(v) for k, v in _transitions(0, 8).items()}, capacity=4)


def test_dataset_of_another_env_is_rejected(tmp_path, pointmass):
    from mjx_o2o.data.datasets import load_for_env

    raw = _episodes(obs_dim=6)
    np.savez(tmp_path / "other.npz", **raw)
    with pytest.raises(DatasetError, match="obs/action dims 6/2 but the env expects 4/2"):
        load_for_env("pointmass", pointmass, dataset_path=tmp_path / "other.npz")


def test_the_batch_size_that_shapes_mjx_data_is_in_its_config_hash(tmp_path):
    """Each collector call's key folds in its first episode, so batches of 2 and of 4 episodes give different
    data; the manifests' config hashes must tell them apart."""
    from mjx_o2o.data.generate import generate_dataset

    made = {}
    for cap in (2, 4):
        train, _ = generate_dataset("pointmass-noisy-v0", tmp_path / str(cap), num_episodes=3, steps_per_episode=5,
                                    episodes_per_batch=cap, backend="mjx")
        made[cap] = read_npz(train), json.loads(train.with_name("pointmass-noisy-v0.manifest.json").read_text())
    assert [made[cap][1]["episodes_per_batch"] for cap in (2, 4)] == [2, 4]  # 3 + 1 val episodes
    assert not np.array_equal(made[2][0]["observations"], made[4][0]["observations"])
    assert made[2][1]["config_hash"] != made[4][1]["config_hash"]
