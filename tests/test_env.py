"""synthcap/MocapReplay-v0: Gymnasium API (check_env, vector env), reward, episodes, options,
determinism, rendering, optional keys. Takes are tiny (64 x 36 pixels, 1 s procedural motions)."""

from __future__ import annotations

import os
import warnings

os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from gymnasium.error import ResetNeeded  # noqa: E402
from gymnasium.utils.env_checker import check_env  # noqa: E402

from synthcap.data.sample import select_joints  # noqa: E402
from synthcap.synth.synthesis import TakeSpec, TakeSynthesizer  # noqa: E402
from synthcap.envs import ENTRY_POINT, ENV_ID, MAX_EPISODE_STEPS, register_envs  # noqa: E402
from synthcap.envs.mocap_replay import (  # noqa: E402
    ESTIMATE_COLOUR,
    GT_COLOUR,
    MocapReplayEnv,
)
from synthcap.errors import ConfigError, InputFormatError  # noqa: E402
from synthcap.eval.metrics import joint_distances, mpjpe  # noqa: E402
from synthcap.eval.plots import joint_set_bones  # noqa: E402
from synthcap.motion.joint_sets import TC17  # noqa: E402

SHORT = ("procedural:random?seconds=1&seed=0", "procedural:random?seconds=1&seed=1")
TINY = dict(motions=SHORT, width=64, height=36)


@pytest.fixture
def env():
    e = MocapReplayEnv(**TINY)
    yield e
    e.close()


def test_registration_is_idempotent_and_points_at_the_env():
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # gymnasium warns when an id is registered twice
        register_envs()
        register_envs()
    spec = gymnasium.spec(ENV_ID)
    assert spec.entry_point == ENTRY_POINT
    assert spec.max_episode_steps == MAX_EPISODE_STEPS


def test_the_env_draws_the_bones_of_eval_a_tree_rooted_at_the_hips():
    bones = dict(joint_set_bones("tc17"))  # what render() draws: eval.plots' bones, not a copy
    assert len(bones) == len(TC17) - 1 and TC17.index("Hips") not in bones
    assert TC17[bones[TC17.index("LeftForeArm")]] == "LeftArm"
    assert TC17[bones[TC17.index("Neck")]] == "Spine3"


def test_reward_and_info_mpjpe_are_the_metres_mpjpe_of_the_action_against_the_scored_truth(env):
    """The env scores with eval.metrics' joint distances: -mean |action - truth| over the 17
    root-relative joints, exactly (the value the env computed before it shared the code)."""
    rng = np.random.default_rng(5)
    _, info = env.reset(seed=2)
    for _ in range(5):
        truth = info["joints_tc17"]
        action = (truth + rng.normal(0.0, 0.08, truth.shape)).astype(np.float32)
        _, reward, _, _, info = env.step(action)
        expected = float(np.linalg.norm(action.astype(np.float64) - truth, axis=-1).mean())
        assert info["mpjpe"] == expected and reward == -expected
        assert reward == -joint_distances(action, truth).mean()
        # the evaluation MPJPE (mm, over the joints as given) agrees to rounding
        assert mpjpe(action[None], truth[None], root_relative_errors=False) == pytest.approx(1000 * expected, rel=1e-12)


def test_check_env_passes_without_warnings():
    register_envs()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        env = gymnasium.make(ENV_ID, **TINY)
        check_env(env.unwrapped)  # with a spec: also the render-mode and close checks
        env.close()
    assert [str(w.message) for w in caught] == []


def test_reward_is_minus_mpjpe_and_episode_ends_with_the_motion(tmp_path):
    # An IMU preset with frequent dropouts: NaN readings must reach the agent as 0 + imu_valid.
    preset = tmp_path / "dropouts.toml"
    preset.write_text("[dropouts]\nburst_rate_per_min = 600.0\nburst_mean_s = 0.05\n")
    env = MocapReplayEnv(**TINY, imu_presets=(str(preset),))
    obs, info = env.reset(seed=5)
    spec = TakeSpec.from_dict(info["take"])
    offset = np.array([0.1, 0.0, 0.0])
    frames, dropped = [info["frame"]], 0
    obs, reward, terminated, truncated, info = env.step(info["joints_tc17"] + offset)
    assert reward == pytest.approx(-0.1, abs=1e-6) and info["mpjpe"] == pytest.approx(0.1, abs=1e-6)
    assert info["scored_frame"] == 0 and info["frame"] == 1
    while not terminated:
        dropped += int((obs["imu_valid"] == 0).sum())
        for key in ("imu_orientation", "imu_acceleration", "imu_gyro"):
            assert np.isfinite(obs[key]).all()
            assert (obs[key][obs["imu_valid"] == 0] == 0).all()
        frames.append(info["frame"])
        obs, reward, terminated, truncated, info = env.step(info["joints_tc17"].astype(np.float32))
        assert reward == pytest.approx(0.0, abs=1e-6)  # float32 rounding of the exact answer
        assert not truncated
    assert frames == list(range(60)) and info["scored_frame"] == 59 and info["frame"] == 59
    assert dropped > 0
    with pytest.raises(ResetNeeded):
        env.step(np.zeros((17, 3), np.float32))
    # The ground truth in info is the synthesizer's, frame for frame.
    with TakeSynthesizer(spec) as synth:
        truth = synth.sample(59)
    np.testing.assert_array_equal(info["joints_world"], truth.joints)
    np.testing.assert_array_equal(info["joints_tc17"], select_joints(truth.joints, "tc17", root_relative=True))
    np.testing.assert_array_equal(obs["mattes"], truth.mattes)
    env.close()


def test_time_limit_truncates():
    register_envs()
    env = gymnasium.make(ENV_ID, max_episode_steps=3, **TINY)
    env.reset(seed=0)
    flags = [env.step(env.action_space.sample())[2:4] for _ in range(3)]
    assert flags == [(False, False), (False, False), (False, True)]
    env.close()


def test_same_seed_same_observations_other_seed_other_take():
    a, b = MocapReplayEnv(**TINY), MocapReplayEnv(**TINY)
    actions = np.random.default_rng(0).uniform(-1, 1, (3, 17, 3)).astype(np.float32)
    runs = []
    for env in (a, b):
        obs, info = env.reset(seed=11)
        steps = [obs] + [env.step(act)[0] for act in actions]
        runs.append((steps, info["take"]))
    for x, y in zip(*(r[0] for r in runs)):
        assert x.keys() == y.keys()
        for key in x:
            np.testing.assert_array_equal(x[key], y[key], err_msg=key)
    assert runs[0][1] == runs[1][1]
    other, info = a.reset(seed=12)
    assert info["take"]["seed"] != runs[0][1]["seed"]
    assert not np.array_equal(other["imu_acceleration"], runs[0][0][0]["imu_acceleration"])
    a.close()
    b.close()


def test_options_fix_the_choices(env):
    obs, info = env.reset(seed=0, options={"motion": SHORT[1], "body": "female", "take_seed": 77, "imu_preset": "ideal"})
    take = info["take"]
    assert (take["motion"], take["body"], take["seed"], take["imu_preset"]) == (SHORT[1], "female", 77, "ideal")
    assert obs in env.observation_space
    with pytest.raises(ConfigError, match="unknown options"):
        env.reset(options={"speed": 2})
    with pytest.raises(ConfigError, match="views"):
        env.reset(options={"rig": "human36m"})  # 4 views; the space has totalcapture's 8


def test_procedural_sources_without_seed_get_a_drawn_one():
    env = MocapReplayEnv(motions=("procedural:random?seconds=1",), width=64, height=36)
    seeds = {env.reset(seed=s)[1]["take"]["motion"] for s in (0, 1)}
    assert len(seeds) == 2 and all("&seed=" in m for m in seeds)
    env.close()


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(rigs=("totalcapture", "human36m")), "same number of views"),
        (dict(rigs=("random",)), "random number of views"),
        (dict(rigs=("nowhere",)), "unknown rig"),
        (dict(imu_presets=("nowhere",)), "nowhere"),
        (dict(faults=("nowhere",)), "nowhere"),
        (dict(bodies=("nowhere",)), "nowhere"),
        (dict(motions=()), "motions"),
        (dict(motions=("nowhere/clip.bvh",)), r"MocapReplayEnv.motions: nowhere/clip.bvh: no such motion file"),
        (dict(width=0), "width and height"),
        (dict(semantic_mode="nowhere"), "semantic"),
        (dict(detector="nowhere"), "nowhere"),
        (dict(render_mode="human"), "render_mode"),
        (dict(render_view=8), "render_view"),
    ],
)
def test_bad_constructor_arguments_raise_config_errors(kwargs, match):
    with pytest.raises(ConfigError, match=match):
        MocapReplayEnv(**{**TINY, **kwargs})


def test_bad_actions_and_order(env):
    with pytest.raises(ResetNeeded):
        env.step(np.zeros((17, 3), np.float32))
    env.reset(seed=0)
    with pytest.raises(InputFormatError, match="shape"):
        env.step(np.zeros((16, 3), np.float32))
    with pytest.raises(InputFormatError, match="finite"):
        env.step(np.full((17, 3), np.nan, np.float32))


def test_render_draws_truth_and_estimate_over_the_view():
    env = MocapReplayEnv(motions=SHORT, width=160, height=90, include_rgb=True, render_mode="rgb_array", render_view=1)
    obs, info = env.reset(seed=3)
    raw, camera = obs["rgb"][1], info["cameras"][1]
    truth_only = env.render()  # before any action: frame 0 with the ground truth
    estimate = info["joints_tc17"] + np.array([0.0, 0.0, 0.4])  # 40 cm up: clear of the truth
    env.step(estimate.astype(np.float32))
    both = env.render()  # the scored frame (frame 0) with both skeletons
    assert both.shape == raw.shape and both.dtype == np.uint8

    def colours_at(image, joints):
        projection = camera.project(joints)
        assert projection.in_image.all()
        uv = np.round(projection.pixels).astype(int)
        return image[uv[:, 1], uv[:, 0]]

    assert (colours_at(truth_only, info["joints_world_tc17"]) == GT_COLOUR).all()
    assert (colours_at(both, estimate + info["root"]) == ESTIMATE_COLOUR).all()  # drawn last
    for image in (truth_only, both):
        changed = (image != raw).any(axis=-1)
        assert 0 < changed.mean() < 0.2
    untouched = ~(truth_only != raw).any(axis=-1) & ~(both != truth_only).any(axis=-1)
    np.testing.assert_array_equal(both[untouched], raw[untouched])
    env.close()


def test_optional_keys_and_spaces():
    env = MocapReplayEnv(**TINY, include_rgb=True, include_magnetometer=True, include_pvh=True)
    obs, info = env.reset(seed=0)
    assert set(obs) == {"mattes", "semantic", "imu_orientation", "imu_acceleration", "imu_gyro", "imu_magnetometer",
                        "imu_valid", "rgb", "pvh", "pvh_centre"}
    assert obs in env.observation_space
    assert obs["pvh"].shape == (1 + 5, 30, 30, 30) and obs["pvh"][0].max() > 0.01
    assert np.linalg.norm(obs["pvh_centre"][:2] - info["root"][:2]) < 0.3  # centred from the mattes
    env.close()
    bare = MocapReplayEnv(**TINY, semantic_mode=None)
    assert set(bare.observation_space.spaces) == {"mattes", "imu_orientation", "imu_acceleration", "imu_gyro", "imu_valid"}
    bare.close()


def test_async_vector_env_with_two_workers():
    register_envs()
    single = MocapReplayEnv(**TINY)
    reference, _ = single.reset(seed=3)
    single.close()
    # "spawn": this process has rendered already, and a forked child cannot reuse its EGL
    # state. make_vec hands the workers the registered spec (a spawned worker has no registry).
    venv = gymnasium.make_vec(ENV_ID, num_envs=2, vectorization_mode="async", vector_kwargs={"context": "spawn"}, **TINY)
    assert isinstance(venv, gymnasium.vector.AsyncVectorEnv)
    try:
        obs, info = venv.reset(seed=[3, 4])
        assert obs["mattes"].shape == (2, 8, 36, 64) and info["joints_tc17"].shape == (2, 17, 3)
        np.testing.assert_array_equal(obs["mattes"][0], reference["mattes"])
        for _ in range(3):
            obs, reward, terminated, truncated, info = venv.step(venv.action_space.sample())
            assert np.isfinite(reward).all() and (reward < 0).all()
        assert info["frame"].tolist() == [3, 3]
        assert len(info["cameras"][0]) == 8
        # a worker's error crosses the process boundary as itself (the workers end with it)
        with pytest.raises(ConfigError, match=r"take_seed must be a whole number in \[0, 4294967295\], got -1"):
            venv.reset(seed=0, options={"take_seed": -1})
    finally:
        venv.close()
