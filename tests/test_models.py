"""The networks: Table 1 convnet, LSTMs, fusion (shapes for both presets), augmentation
geometry, configs and their errors."""

from __future__ import annotations

import dataclasses
import math

import pytest
import torch

from synthcap.errors import ConfigError, InputFormatError
from synthcap.models import (AveragedFusion, DenseFusion, FusedPoseModel, FusionConfig, JointLSTM, PVHNet,
                             model_preset)
from synthcap.models.augment import random_vertical_rotation, rotate_joints, rotate_volume, vertical_rotations
from synthcap.models.config import TemporalConfig, stage_config_from_dict

G = 30  # voxels per axis
VOXEL = 2.0 / G  # metres


pytestmark = pytest.mark.usefixtures("one_torch_thread")


def _pvh_net(size: str, channels: int = 6, **override) -> PVHNet:
    return PVHNet(dataclasses.replace(model_preset(size, "pvh_net"), in_channels=channels, **override))


def _lstm(size: str, dim: int = 51) -> JointLSTM:
    return JointLSTM(dataclasses.replace(model_preset(size, "temporal"), input_dim=dim))


def test_small_convnet_maps_a_batch_of_volumes_to_joints():
    net = _pvh_net("small")
    assert net(torch.rand(3, 6, G, G, G)).shape == (3, 17, 3)


def test_paper_convnet_follows_table_1():
    net = _pvh_net("paper")
    convs = [m for m in net.features if isinstance(m, torch.nn.Conv3d)]
    assert [(c.out_channels, c.kernel_size[0], c.stride[0]) for c in convs] == [(64, 5, 2), (96, 3, 1), (96, 3, 1), (96, 3, 1)]
    pools = [m for m in net.features if isinstance(m, torch.nn.MaxPool3d)]
    assert len(pools) == 2
    fcs = [m for m in net.head if isinstance(m, torch.nn.Linear)]
    assert [f.out_features for f in fcs] == [1024, 1024, 51]
    assert fcs[0].in_features == 96 * 3**3  # 'same' padding: 30 -> 15 -> 7 -> 3
    with torch.no_grad():
        assert net(torch.rand(1, 6, G, G, G)).shape == (1, 17, 3)


def test_valid_padding_reduces_to_one_voxel():
    net = _pvh_net("small", 1, padding="valid")
    assert [m for m in net.head if isinstance(m, torch.nn.Linear)][0].in_features == 32
    assert net(torch.rand(2, 1, G, G, G)).shape == (2, 17, 3)


def test_batch_norm_convnet_normalises_every_conv_and_is_per_frame_in_eval():
    net = _pvh_net("small", batch_norm=True)
    kinds = [type(m).__name__ for m in net.features]
    assert kinds.count("BatchNorm3d") == 4 and kinds.count("Conv3d") == 4
    assert all(m.bias is None for m in net.features if isinstance(m, torch.nn.Conv3d))
    assert all(kinds[i + 1] == "BatchNorm3d" for i, k in enumerate(kinds) if k == "Conv3d")
    x = torch.rand(4, 6, G, G, G)
    net.train()
    net(x)  # one training batch moves the running statistics
    net.eval()
    with torch.no_grad():  # eval: each frame's output does not depend on the rest of the batch
        torch.testing.assert_close(net(x)[1:2], net(x[1:2]))
    assert [m for m in _pvh_net("small").features if isinstance(m, torch.nn.BatchNorm3d)] == []


def test_convnet_rejects_a_volume_of_the_wrong_shape():
    with pytest.raises(InputFormatError, match=r"\(B, 6, 30, 30, 30\)"):
        _pvh_net("small")(torch.rand(2, 5, G, G, G))


@pytest.mark.parametrize("size,hidden", [("small", 128), ("paper", 1024)])
def test_lstm_two_layers_predict_the_current_frame(size, hidden):
    net = _lstm(size)
    assert (net.lstm.num_layers, net.lstm.hidden_size) == (2, hidden)
    with torch.no_grad():
        assert net(torch.rand(1 if size == "paper" else 4, 5, 51)).shape == (1 if size == "paper" else 4, 17, 3)


def test_lstm_streaming_steps_equal_the_window_forward():
    torch.manual_seed(0)
    net = _lstm("small", 52)  # raw IMU input: 13 quaternions
    window = torch.randn(2, 5, 52)
    state = None
    with torch.no_grad():
        for t in range(5):
            out, state = net.step(window[:, t], state)
        torch.testing.assert_close(out, net(window))


def test_residual_lstm_corrects_the_last_frame():
    torch.manual_seed(0)
    net = JointLSTM(dataclasses.replace(model_preset("small", "temporal"), input_dim=51, residual=True))
    window = torch.randn(2, 5, 51)
    with torch.no_grad():
        correction = net.readout(net.lstm(window)[0][:, -1]).view(2, 17, 3)
        torch.testing.assert_close(net(window), window[:, -1].view(2, 17, 3) + correction)
        net.readout.weight.zero_()
        net.readout.bias.zero_()
        torch.testing.assert_close(net(window), window[:, -1].view(2, 17, 3))  # starts from the stream's estimate
        state = None
        for t in range(5):
            out, state = net.step(window[:, t], state)
        torch.testing.assert_close(out, net(window))
    with pytest.raises(ConfigError, match="joint-vector input"):
        JointLSTM(dataclasses.replace(model_preset("small", "temporal"), input_dim=52, residual=True))
    solved = JointLSTM(dataclasses.replace(model_preset("small", "temporal"), input_dim=63, residual=True))
    with torch.no_grad():  # the IMU solve's 21 joints feeding a TC17 output: the TC17 subset is corrected
        solved.readout.weight.zero_()
        solved.readout.bias.zero_()
        tc21 = torch.randn(1, 5, 21, 3)
        from synthcap.motion.joint_sets import TC17, TC21

        torch.testing.assert_close(solved(tc21.view(1, 5, 63)), tc21[:, -1, [TC21.index(n) for n in TC17]])


def test_fusion_layers():
    vision, imu = torch.randn(4, 17, 3), torch.randn(4, 17, 3)
    torch.testing.assert_close(AveragedFusion()(vision, imu), 0.5 * (vision + imu))
    plain = DenseFusion(FusionConfig(residual=False))
    assert [m.out_features for m in plain.net if isinstance(m, torch.nn.Linear)] == [64, 51]
    assert plain(vision, imu).shape == (4, 17, 3)
    residual = DenseFusion(FusionConfig())
    for p in residual.net[-1].parameters():
        torch.nn.init.zeros_(p)
    torch.testing.assert_close(residual(vision, imu), 0.5 * (vision + imu))
    with pytest.raises(InputFormatError):
        plain(vision, imu[:, :16])


def test_learned_mix_fusion_starts_at_the_average_and_learns_the_vision_weight():
    vision, imu = torch.randn(4, 17, 3), torch.randn(4, 17, 3)
    fusion = DenseFusion(FusionConfig(mix="learned"))
    for p in fusion.net[-1].parameters():
        torch.nn.init.zeros_(p)
    torch.testing.assert_close(fusion(vision, imu), 0.5 * (vision + imu))
    (fusion(vision, imu) - imu).square().sum().backward()
    assert fusion.vision_weight.grad is not None and fusion.vision_weight.grad.abs().min() > 0
    with torch.no_grad():
        fusion.vision_weight.zero_()
    torch.testing.assert_close(fusion(vision, imu), imu)
    assert "vision_weight" not in DenseFusion(FusionConfig()).state_dict()
    with pytest.raises(ConfigError, match="mix"):
        FusionConfig(mix="median")
    with pytest.raises(ConfigError, match="residual"):
        FusionConfig(mix="learned", residual=False)


def test_fused_model_end_to_end_shape():
    model = FusedPoseModel(_pvh_net("small", 2), _lstm("small"), _lstm("small", 52), DenseFusion(FusionConfig()))
    out = model(torch.rand(2, 5, 2, G, G, G), torch.randn(2, 5, 52))
    assert out.shape == (2, 17, 3)
    out.square().sum().backward()
    assert model.pvh_net.features[0].weight.grad is not None


def _blob(centre_m: torch.Tensor, sigma_m: float = 0.1) -> torch.Tensor:
    """(1, 1, G, G, G) Gaussian blob at ``centre_m`` metres from the grid centre (world x, y, z axes)."""
    axis = (torch.arange(G, dtype=torch.float64) + 0.5 - G / 2) * VOXEL
    x, y, z = torch.meshgrid(axis, axis, axis, indexing="ij")
    d2 = (x - centre_m[0]) ** 2 + (y - centre_m[1]) ** 2 + (z - centre_m[2]) ** 2
    return torch.exp(-d2 / (2 * sigma_m**2))[None, None].float()


def _centroid(volume: torch.Tensor) -> torch.Tensor:
    axis = (torch.arange(G, dtype=torch.float64) + 0.5 - G / 2) * VOXEL
    x, y, z = torch.meshgrid(axis, axis, axis, indexing="ij")
    w = volume[0, 0].double()
    return torch.stack([(w * c).sum() / w.sum() for c in (x, y, z)])


@pytest.mark.parametrize("angle", [0.7, math.pi / 2, 4.0])
def test_volume_and_joints_turn_alike_about_the_vertical(angle):
    point = torch.tensor([0.45, -0.2, 0.3], dtype=torch.float64)
    r = vertical_rotations(torch.tensor([angle], dtype=torch.float64))
    turned = rotate_volume(_blob(point), r)
    expected = rotate_joints(point[None, None], r)[0, 0]
    assert torch.linalg.norm(_centroid(turned) - expected) < 0.01  # metres; voxels are 67 mm
    assert float(expected[2]) == pytest.approx(0.3)  # about the vertical axis: heights kept


def test_quarter_turn_is_an_exact_voxel_permutation():
    volume = torch.rand(1, 2, G, G, G)
    turned = rotate_volume(volume, vertical_rotations(torch.tensor([math.pi / 2])))
    # +90 deg about z: the voxel at (x, y) moves to (-y, x).
    torch.testing.assert_close(turned, torch.rot90(volume, 1, dims=(2, 3)), atol=1e-4, rtol=0)


def test_random_rotation_is_seeded_and_consistent():
    volume, joints = torch.rand(3, 1, G, G, G), torch.randn(3, 17, 3)
    a = random_vertical_rotation(volume, joints, torch.Generator().manual_seed(5))
    b = random_vertical_rotation(volume, joints, torch.Generator().manual_seed(5))
    torch.testing.assert_close(a[0], b[0])
    torch.testing.assert_close(a[1].norm(dim=-1), joints.norm(dim=-1))  # a rotation keeps lengths
    assert not torch.allclose(a[1], joints)


def _table(**extra):
    table = {"stage": "pvh_net", "size": "small", "out_dir": "out/x", "data": {"train": "d"}}
    table.update(extra)
    return table


def test_stage_config_from_a_table_with_overrides():
    c = stage_config_from_dict(_table(model={"pvh_net": {"fc": [64, 32]}}, optim={"lr": 1e-4, "steps": 3}), root="/r")
    assert c.pvh_net.fc == (64, 32) and c.pvh_net.conv == model_preset("small", "pvh_net").conv
    assert c.optim.lr == 1e-4 and c.data.train == "/r/d" and c.out_dir == "/r/out/x"
    assert c.temporal == model_preset("small", "temporal")


@pytest.mark.parametrize("extra,message", [
    ({"stage": "lstm"}, "stage must be one of"),
    ({"size": "huge"}, "unknown model size"),
    ({"optim": {"lr": "fast"}}, r"\[optim\]: lr must be a number"),
    ({"optim": {"learning_rate": 1.0}}, r"unknown key\(s\) learning_rate"),
    ({"optim": {"optimizer": "sgd"}}, r"optim.optimizer: expected one of \('rmsprop', 'adam'\)"),
    ({"model": {"pvh_net": {"conv": [8, 8]}}}, "conv must have 4 values"),
    ({"data": {"train": "d", "imu_input": "solved"}}, "solved_dir"),
    ({"data": {}}, "data.train"),
])
def test_bad_stage_configs_name_the_place(extra, message):
    with pytest.raises(ConfigError, match=message):
        stage_config_from_dict(_table(**extra), where="cfg.toml")


def test_unresolved_sizes_are_refused():
    with pytest.raises(ConfigError, match="in_channels"):
        PVHNet(model_preset("small", "pvh_net"))
    with pytest.raises(ConfigError, match="input_dim"):
        JointLSTM(TemporalConfig())


def test_shipped_stage_configs_load():
    from pathlib import Path

    from synthcap.synth.generate_config import load_config
    from synthcap.models.config import STAGES, load_stage_config

    root = Path(__file__).resolve().parents[1] / "training"
    for size in ("small", "paper"):
        for stage in STAGES:
            config = load_stage_config(str(root / size / f"{stage}.toml"))
            assert config.stage == stage and config.size == size
    for split in ("train", "val"):
        assert load_config(root / "small" / f"dataset_{split}.toml").output.store_pvh
