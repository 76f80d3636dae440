"""Sampling: stages, symmetry, latent walks, batching, checkpoints and the command line."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from torch import nn

from paper_repro.training import FORMAT_VERSION, WEIGHTS_FORMAT, save_checkpoint
from paper_repro.paths import WEIGHTS_NAME
from paper_repro.cli import main as cli_main
from paper_repro.config import load_profile, profile_to_dict
from paper_repro.grid import grid_points
from paper_repro.models import build_models
from paper_repro.render import gl_unavailable_reason
from paper_repro.sampling import (
    Sampler,
    Stages,
    VoxelSampler,
    interpolate_latents,
    latent_arithmetic,
    symmetrize,
)
from paper_repro.sample_files import resolve_checkpoints, write_samples
from paper_repro.spectral import lowpass

SMOKE = load_profile("smoke")  # 16^3, z_dim 16, cutoff 2
RES, ZDIM = SMOKE.data.resolution, SMOKE.lfg.z_dim
DEVICES = ["cpu"] + (["cuda"] if torch.cuda.is_available() else [])


class SphereLFG(nn.Module):
    """Stand-in LFG: a tanh sphere whose radius and off-axis bump depend on z (not symmetric)."""

    def __init__(self):
        super().__init__()
        self.register_buffer("points", torch.from_numpy(grid_points(RES)).float())
        self.seen_training = []

    def forward(self, z):  # (B, z_dim) -> (B, 1, R, R, R)
        self.seen_training.append((self.training, torch.is_grad_enabled()))
        radius = 0.25 + 0.1 * z[:, :1]  # (B, 1)
        dist = (self.points[None] - torch.tensor([0.1, 0.0, 0.0], device=z.device) * z[:, 1:2, None]).norm(dim=-1)
        sdf = (radius - dist) / 0.1 + 0.3 * z[:, 2:3] * self.points[None, :, 0]  # x-dependent: breaks symmetry
        return torch.tanh(sdf).reshape(-1, 1, RES, RES, RES)


class RippleHFG(nn.Module):
    """Stand-in HFG: a high-frequency ripple scaled by the input (asymmetric in x)."""

    def __init__(self):
        super().__init__()
        x = torch.arange(RES, dtype=torch.float32)
        self.register_buffer("ripple", 0.05 * torch.sin(2.7 * x)[:, None, None] * torch.cos(1.9 * x)[None, None, :])

    def forward(self, low):  # (B, 1, R, R, R) -> (B, 1, R, R, R)
        return self.ripple * (1 + low)


def sampler(symmetry="none", hfg=True, device="cpu", batch_size=3):
    return Sampler(SphereLFG(), RippleHFG() if hfg else None, profile=SMOKE, device=device,
                   symmetry=symmetry, batch_size=batch_size)


@pytest.mark.parametrize("device", DEVICES)
def test_stages_sum_to_the_final_field(device):
    s = sampler("none", device=device)
    st = s.sample(5, seed=1)
    assert st.final.shape == st.raw.shape == (5, RES, RES, RES) and st.final.dtype == np.float32
    assert st.z.shape == (5, ZDIM)
    np.testing.assert_array_equal(st.final, st.low + st.detail)
    ref_low = lowpass(torch.from_numpy(st.raw)[:, None], SMOKE.spectral.cutoff, SMOKE.spectral.mask)
    np.testing.assert_allclose(st.low, ref_low[:, 0].numpy(), atol=1e-5)
    np.testing.assert_allclose(st.detail, RippleHFG()(torch.from_numpy(st.low)[:, None])[:, 0].numpy(), atol=1e-6)
    assert all(not training and not grad for training, grad in s.lfg.seen_training)  # eval, no autograd


def test_without_hfg_final_is_the_low_pass():
    st = sampler("average", hfg=False).sample(2, seed=0)
    assert st.detail is None
    np.testing.assert_array_equal(st.final, st.low)


@pytest.mark.parametrize("mode", ["average", "copy"])
def test_symmetry_is_exact_after_enforcement(mode):
    free = sampler("none").sample(4, seed=2)
    sym = sampler(mode).sample(4, seed=2)
    assert not np.array_equal(free.final, free.final[:, ::-1])  # the stand-ins are asymmetric
    for name in ("raw", "low", "detail", "final"):
        field = sym.stage(name)
        np.testing.assert_array_equal(field, field[:, ::-1])  # x -> -x is array axis 0 of (R, R, R)
    np.testing.assert_array_equal(sym.final, sym.low + sym.detail)
    half = RES // 2
    if mode == "copy":
        np.testing.assert_array_equal(sym.final[:, :half], free.final[:, :half])  # x < 0 kept
    else:
        np.testing.assert_allclose(sym.final, (free.final + free.final[:, ::-1]) / 2, atol=1e-6)


@pytest.mark.parametrize("mode", ["average", "copy"])
@pytest.mark.parametrize("n", [6, 7])
def test_symmetrize_numpy_and_torch(mode, n):
    field = np.random.default_rng(0).normal(size=(2, 1, n, n, n)).astype(np.float32)
    for axis in (0, 1, 2):
        out_np = symmetrize(field, axis, mode)
        out_t = symmetrize(torch.from_numpy(field), axis, mode).numpy()
        np.testing.assert_array_equal(out_np, np.flip(out_np, 2 + axis))
        np.testing.assert_allclose(out_np, out_t, atol=1e-7)
    assert symmetrize(field, 0, "none") is field
    with pytest.raises(ValueError, match="symmetry"):
        symmetrize(field, 0, "mirror")


@pytest.mark.parametrize("method", ["linear", "slerp"])
def test_interpolation_ends_are_the_end_samples(method):
    s = sampler("average")
    z = s.sample_z(2, seed=4)
    walk = s.interpolate(z[0], z[1], n=5, method=method)
    ends = s.run(z)
    assert len(walk) == 5
    np.testing.assert_array_equal(walk.z[[0, -1]], z.numpy())
    np.testing.assert_allclose(walk.final[[0, -1]], ends.final, atol=1e-6)


def test_latent_paths():
    a, b = torch.rand(8) * 2 - 1, torch.rand(8) * 2 - 1
    lin = interpolate_latents(a, b, 3)
    torch.testing.assert_close(lin[1], (a + b) / 2)
    u, v = torch.tensor([1.0, 0.0]), torch.tensor([0.0, 1.0])
    arc = interpolate_latents(u, v, 7, "slerp")
    torch.testing.assert_close(arc.norm(dim=1), torch.ones(7))  # stays on the circle
    assert interpolate_latents(u, u, 3, "slerp").shape == (3, 2)  # parallel ends: linear fallback
    with pytest.raises(ValueError):
        interpolate_latents(a, b, 1)
    c = torch.rand(8)
    torch.testing.assert_close(latent_arithmetic(a, b, c), a - b + c)
    za, zb, zc = (torch.rand(ZDIM) * 2 - 1 for _ in range(3))
    st = sampler().arithmetic(za, zb, zc)
    np.testing.assert_allclose(st.z, torch.stack([za, zb, zc, za - zb + zc]).numpy())


def test_seeds_and_chunking():
    one = sampler(batch_size=7).sample(5, seed=3)
    other = sampler(batch_size=2).sample(5, seed=3)  # three chunks
    np.testing.assert_array_equal(one.z, other.z)
    np.testing.assert_allclose(one.final, other.final, atol=1e-6)
    assert not np.array_equal(one.z, sampler().sample(5, seed=4).z)
    assert len(one.select(2)) == 1 and len(one.select(slice(1, 4))) == 3
    with pytest.raises(ValueError, match="z must be"):
        sampler().run(torch.zeros(2, ZDIM + 1))


def test_final_field_meshes_outward():
    st = sampler("average").run(torch.zeros(1, ZDIM))
    mesh = st.mesh(0)
    assert mesh.volume > 0
    with pytest.raises(ValueError, match="residual"):
        st.mesh(0, "detail")


def test_real_smoke_generators_and_voxel_baseline():
    lfg, _ = build_models("lfg", SMOKE)
    hfg, _ = build_models("hfg", SMOKE)
    st = Sampler(lfg, hfg, profile=SMOKE).sample(3, seed=0)
    assert st.final.shape == (3, RES, RES, RES) and np.isfinite(st.final).all()
    vox, _ = build_models("voxel", SMOKE)
    occ = VoxelSampler(vox, profile=SMOKE).sample(2, seed=0)
    assert occ.representation == "voxel" and occ.low is None and occ.final.shape == (2, RES, RES, RES)
    assert 0 <= occ.final.min() and occ.final.max() <= 1
    filled = np.zeros((RES,) * 3, np.float32)
    filled[3:6, 3:9, 4:7] = 0.9
    cubes = Stages(z=np.zeros((1, ZDIM), np.float32), raw=filled[None], low=None, detail=None,
                   final=filled[None], representation="voxel").mesh(0)
    assert cubes.volume == pytest.approx(3 * 6 * 3 / RES**3)


def write_weights(path, kind, profile):
    generator, _ = build_models(kind, profile)
    save_checkpoint(path / kind / WEIGHTS_NAME, {
        "format": WEIGHTS_FORMAT, "format_version": FORMAT_VERSION, "kind": kind, "step": 0,
        "generator": generator.state_dict(), "profile": profile_to_dict(profile), "category": "chair",
        "manifest_hash": "test", "git_rev": "test",
    })


@pytest.fixture
def category_dir(tmp_path):
    root = tmp_path / "checkpoints" / "chair"
    for kind in ("lfg", "hfg", "voxel"):
        write_weights(root, kind, SMOKE)
    return root


def test_from_checkpoints(category_dir):
    paths = resolve_checkpoints("chair", checkpoint=category_dir)
    s = Sampler.from_checkpoints(paths["lfg"], paths["hfg"])
    assert s.hfg is not None and s.cutoff == SMOKE.spectral.cutoff and s.meta["hfg"]["kind"] == "hfg"
    assert len(s.sample(2, seed=0)) == 2
    with pytest.raises(FileNotFoundError, match="--no-hfg"):
        resolve_checkpoints("chair", checkpoint=category_dir, hfg=category_dir / "nowhere")
    assert resolve_checkpoints("chair", checkpoint=category_dir, use_hfg=False)["hfg"] is None


def test_command_line(category_dir, tmp_path):
    out = tmp_path / "out"
    formats = "obj,ply" + ("" if gl_unavailable_reason() else ",png")
    args = ["sample", "--class", "chair", "--checkpoint", str(category_dir), "--n", "3", "--seed", "0",
            "--out", str(out), "--save-fields", "--formats", formats, "--quiet", "--device", "cpu",
            "--batch-size", "2"]
    assert cli_main(args) == 0
    manifest = json.loads((out / "samples.json").read_text())
    assert manifest["n"] == 3 and manifest["symmetry"] == "copy" and manifest["seed"] == 0
    assert np.load(out / "z.npy").shape == (3, ZDIM)
    for i in range(3):
        for stage in ("raw", "low", "detail", "final"):
            assert np.load(out / f"{i:03d}_{stage}.npy").shape == (RES, RES, RES)
    meshed = {e["index"] for e in manifest["empty"]} ^ set(range(3))  # random weights may give no surface
    for i in meshed:
        for ext in formats.split(","):
            assert (out / f"{i:03d}_final.{ext}").is_file()
    assert cli_main(["sample", "--checkpoint", str(tmp_path / "missing"), "--out", str(out), "--quiet"]) == 2
    voxel_out = tmp_path / "vox"
    assert cli_main(["sample", "--model", "voxel", "--checkpoint", str(category_dir), "--n", "2",
                     "--out", str(voxel_out), "--formats", "obj", "--quiet", "--device", "cpu"]) == 0
    assert json.loads((voxel_out / "samples.json").read_text())["symmetry"] == "none"


def test_command_line_set_changes_the_low_pass_only(category_dir, tmp_path, capsys):
    out = tmp_path / "cut"
    base = ["sample", "--category", "chair", "--checkpoint", str(category_dir), "--n", "1", "--formats", "obj",
            "--quiet", "--device", "cpu"]
    assert cli_main([*base, "--out", str(out), "--set", "spectral.cutoff=3"]) == 0
    manifest = json.loads((out / "samples.json").read_text())
    assert manifest["spectral"]["cutoff"] == 3 != SMOKE.spectral.cutoff
    capsys.readouterr()
    for refused, extra in ((tmp_path / "z", ["--set", "lfg.z_dim=8"]),
                           (tmp_path / "v", ["--representation", "voxel", "--set", "spectral.cutoff=2"])):
        assert cli_main([*base, "--out", str(refused), *extra]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "--set" in err[0] and not refused.exists()


def test_cli_spells_the_settings_of_the_library():
    from paper_repro import mesh, sample_files, sampling
    from paper_repro.cli import sample as sample_cli

    assert sample_cli.SYMMETRY_MODES == sampling.SYMMETRY_MODES
    assert sample_cli.DEFAULT_SYMMETRY == sampling.DEFAULT_SYMMETRY == "copy"
    assert sample_cli.MESH_FORMATS == mesh.MESH_FORMATS
    assert sample_cli.MESHABLE_STAGES == sample_files.MESHABLE_STAGES


def test_write_samples_checks_settings_before_writing(tmp_path):
    s = sampler()
    for kwargs, message in (({"view": "bogus"}, "unknown view"), ({"size": (0, 64)}, "image size"),
                            ({"formats": ("obj", "fbx")}, "unknown output format 'fbx'"),
                            ({"stages": ("detail",)}, "cannot be meshed")):
        with pytest.raises(ValueError, match=message):
            write_samples(s, s.sample_z(2, 0), tmp_path / "out", progress=False, **kwargs)
    with pytest.raises(ValueError, match=r"z must be \(B, 16\)"):
        write_samples(s, torch.zeros(2, 3), tmp_path / "out", formats=("obj",), progress=False)
    assert not (tmp_path / "out").exists()


def test_contact_sheet_tiles_every_sample_in_order():
    from paper_repro.sample_files import contact_sheet

    red, blue = np.zeros((4, 4, 3), np.uint8), np.zeros((4, 4, 3), np.uint8)
    red[..., 0], blue[..., 2] = 200, 200
    sheet = contact_sheet([red, None, blue, red, blue])  # 5 tiles: 3 columns, 2 rows
    assert sheet.shape == (8, 12, 3) and sheet.dtype == np.uint8
    assert (sheet[:4, :4] == red).all() and (sheet[:4, 4:8] == 230).all() and (sheet[:4, 8:] == blue).all()
    assert (sheet[4:, :4] == red).all() and (sheet[4:, 4:8] == blue).all() and (sheet[4:, 8:] == 255).all()
    assert contact_sheet([None, None]).shape[0] > 0  # no surface anywhere: still one image


@pytest.mark.skipif(gl_unavailable_reason() is not None, reason="no offscreen GL")
def test_sample_writes_one_contact_sheet_of_its_renders(category_dir, tmp_path):
    from PIL import Image

    from paper_repro.sample_files import CONTACT_SHEET_NAME

    out = tmp_path / "sheet"
    assert cli_main(["sample", "--checkpoint", str(category_dir), "--n", "5", "--out", str(out), "--formats",
                     "png", "--size", "64", "--quiet", "--device", "cpu"]) == 0
    sheet = np.asarray(Image.open(out / CONTACT_SHEET_NAME))
    side = sheet.shape[0] // 2
    assert sheet.shape[:2] == (2 * side, 3 * side)  # 5 samples: 3 columns, 2 rows
    empty = {e["index"] for e in json.loads((out / "samples.json").read_text())["empty"]}
    for i in range(5):
        r, c = divmod(i, 3)
        tile = sheet[r * side:(r + 1) * side, c * side:(c + 1) * side, :3]
        if i in empty:
            assert (tile == 230).all()
        else:  # the tile is sample i's own render, shrunk
            own = np.asarray(Image.open(out / f"{i:03d}_final.png").convert("RGB").resize((side, side), Image.LANCZOS))
            assert np.abs(tile.astype(int) - own.astype(int)).max() <= 1
    # --overwrite clears the old sheet with the other sample files
    assert cli_main(["sample", "--checkpoint", str(category_dir), "--n", "1", "--out", str(out), "--formats", "obj",
                     "--quiet", "--device", "cpu", "--overwrite"]) == 0
    assert not (out / CONTACT_SHEET_NAME).exists()
