"""Faults and bad arguments of ``paper-repro train`` and ``paper-repro sample``.

Each case runs the command line in-process (``paper_repro.cli.main``) and checks three
things: the exit status, a one-line message naming the file or argument and the problem (no
traceback), and that nothing was lost or half-written: a trained ``generator.pt`` or
``log.csv`` is never replaced, a refused ``--out`` is never created. Disk full is a real
file-size limit (``RLIMIT_FSIZE``) in a child process, and an ``ENOSPC`` from ``fsync``.
"""

from __future__ import annotations

import errno
import os
import shutil
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
import torch

from test_locks import lock_held_elsewhere
from paper_repro import cli
from paper_repro.config import load_profile
from paper_repro.data import ensure_dataset
from paper_repro.paths import CHECKPOINT_NAME, LOCK_NAME, LOG_NAME, REPO_ROOT, WEIGHTS_NAME
from paper_repro.training import load_checkpoint, save_checkpoint

SMOKE = load_profile("smoke")
NO_CUDA = pytest.mark.skipif(torch.cuda.is_available(), reason="this machine has CUDA")


@pytest.fixture(scope="module")
def dataset(tmp_path_factory) -> Path:
    """The smoke dataset folder (chair only), built once."""
    return ensure_dataset(SMOKE, ["chair"], root=tmp_path_factory.mktemp("data"), workers=1, progress=False)


@pytest.fixture(scope="module")
def trained(tmp_path_factory, dataset) -> Path:
    """A voxel run of 2 steps: checkpoint.pt (step 2), generator.pt, log.csv, config.yaml."""
    out = tmp_path_factory.mktemp("trained") / "run"
    assert cli.main(train_args(out, dataset, "--steps", "2")) == 0
    return out


@pytest.fixture
def run(tmp_path, trained) -> Path:
    """A copy of the trained run folder, free to damage."""
    return Path(shutil.copytree(trained, tmp_path / "run"))


def train_args(out, dataset, *extra) -> list[str]:
    return ["train", "voxel", "--profile", "smoke", "--class", "chair", "--out", str(out), "--dataset-dir",
            str(dataset), "--device", "cpu", "--no-progress", *extra]


def sample_args(model, out, *extra) -> list[str]:
    return ["sample", "--model", "voxel", "--lfg", str(model), "--n", "2", "--out", str(out), "--formats", "obj",
            "--quiet", *extra]


def error_line(capsys, command: str) -> str:
    """The one line the failed command printed on stderr (no traceback, nothing else)."""
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"paper-repro {command}: ") and "\n" not in err and "Traceback" not in err, err
    return err


def snapshot(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir()) if p.is_file()}


# --------------------------------------------------------------------------- resume / overwrite
@pytest.mark.filterwarnings("ignore:quality monitor:UserWarning")  # smoke data: too few val shapes, as warned
def test_resume_with_nothing_to_resume_names_the_folder(tmp_path, trained, dataset, capsys):
    typo = tmp_path / "rnu"
    assert cli.main(train_args(typo, dataset, "--resume")) == 2
    assert f"run folder {typo}: nothing to resume, the folder does not exist" in error_line(capsys, "train")
    assert not typo.exists()
    killed_early = tmp_path / "killed"  # a run killed before its first checkpoint: only a log
    killed_early.mkdir()
    shutil.copy(trained / LOG_NAME, killed_early / LOG_NAME)
    assert cli.main(train_args(killed_early, dataset, "--resume")) == 2
    assert f"holds no {CHECKPOINT_NAME}" in error_line(capsys, "train")
    assert snapshot(killed_early) == {LOG_NAME: (trained / LOG_NAME).read_bytes()}


@pytest.mark.parametrize("kept", [(CHECKPOINT_NAME, WEIGHTS_NAME, LOG_NAME), (WEIGHTS_NAME,), (LOG_NAME,)])
def test_new_run_over_an_existing_one_needs_overwrite(run, dataset, capsys, kept):
    for path in run.iterdir():
        if path.name not in kept:
            path.unlink()
    before = snapshot(run)
    assert cli.main(train_args(run, dataset, "--steps", "1")) == 1
    err = error_line(capsys, "train")
    assert f"run folder {run} holds a run ({', '.join(kept)})" in err and "--overwrite" in err
    assert snapshot(run) == before, "nothing trained is replaced or cut"


@pytest.mark.filterwarnings("ignore:quality monitor:UserWarning")  # smoke data: too few val shapes, as warned
def test_overwrite_starts_afresh(run, dataset):
    assert cli.main(train_args(run, dataset, "--steps", "1", "--overwrite")) == 0
    assert load_checkpoint(run / CHECKPOINT_NAME)["step"] == 1
    assert (run / LOG_NAME).read_text().splitlines()[1:] and len((run / LOG_NAME).read_text().splitlines()) == 2


# --------------------------------------------------------------------------- one writer
@pytest.mark.filterwarnings("ignore:quality monitor:UserWarning")  # smoke data: too few val shapes, as warned
def test_second_writer_is_refused_and_a_stale_lock_taken_over(run, dataset, capsys):
    before = snapshot(run)
    with lock_held_elsewhere(run) as holder:
        assert cli.main(train_args(run, dataset, "--resume", "--steps", "3")) == 2
        assert f"run folder {run} is in use: process {holder.pid}" in error_line(capsys, "train")
        assert snapshot(run) == {**before, LOCK_NAME: f"{holder.pid}\n".encode()}
        holder.send_signal(signal.SIGKILL)
        holder.wait(timeout=30)
    assert (run / LOCK_NAME).read_text() == f"{holder.pid}\n"  # stale: its holder is dead
    assert cli.main(train_args(run, dataset, "--resume", "--steps", "3")) == 0
    assert load_checkpoint(run / CHECKPOINT_NAME)["step"] == 3 and not (run / LOCK_NAME).exists()


# --------------------------------------------------------------------------- dataset, --out, device
def test_missing_dataset_folder(tmp_path, capsys):
    out = tmp_path / "run"
    assert cli.main(train_args(out, tmp_path / "nowhere")) == 2
    assert f"dataset folder {tmp_path / 'nowhere'} does not exist" in error_line(capsys, "train")
    assert not out.exists()


def test_failed_dataset_build(tmp_path, monkeypatch, capsys):
    from paper_repro.training import loop

    from paper_repro.data import DatasetError

    def fails(*args, **kwargs):
        raise DatasetError("dataset x: classes ['chair'] could not be built (see the messages above)")

    monkeypatch.setattr(loop, "ensure_dataset", fails)
    out = tmp_path / "run"
    argv = ["train", "voxel", "--profile", "smoke", "--out", str(out), "--data-root", str(tmp_path), "--no-progress"]
    assert cli.main(argv) == 2
    assert "dataset x: classes ['chair'] could not be built" in error_line(capsys, "train")
    assert not out.exists()


def unusable_outs(tmp_path: Path) -> dict[str, tuple[Path, str]]:
    a_file = tmp_path / "notes.txt"
    a_file.write_text("not a folder")
    cases = {
        "file": (a_file, "it is a file, not a folder"),
        "under a file": (a_file / "run", f"{a_file} is a file, not a folder"),
        "too long": (tmp_path / ("r" * 300), "is 300 bytes long"),
    }
    if sys.platform.startswith("linux"):
        cases["not creatable"] = (Path("/proc/paper-repro-test/run"), "cannot write into it")
    return cases


@pytest.mark.parametrize("command", ["train", "sample"])
def test_unusable_out_is_refused_up_front(tmp_path, trained, dataset, capsys, command):
    for name, (out, reason) in unusable_outs(tmp_path).items():
        argv = train_args(out, dataset) if command == "train" else sample_args(trained, out)
        assert cli.main(argv) == 2, name
        err = error_line(capsys, command)
        assert str(out)[:60] in err and reason in err, (name, err)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.txt"]
    assert (tmp_path / "notes.txt").read_text() == "not a folder"


@NO_CUDA
def test_cuda_without_cuda_is_an_argument_error(tmp_path, trained, dataset, capsys):
    assert cli.main(train_args(tmp_path / "run", dataset)[:-3] + ["--device", "cuda", "--no-progress"]) == 2
    assert "device 'cuda' asked for, but CUDA is not available" in error_line(capsys, "train")
    assert cli.main(sample_args(trained, tmp_path / "s", "--device", "cuda:0")) == 2
    assert "CUDA is not available" in error_line(capsys, "sample")
    assert sorted(tmp_path.iterdir()) == []


# --------------------------------------------------------------------------- sample arguments
@pytest.mark.parametrize("extra, message", [
    (("--n", "-5"), "--n must be >= 1, got -5"),
    (("--batch-size", "0"), "--batch-size must be >= 1, got 0"),
    (("--size", "0"), "--size must be >= 1, got 0"),
    (("--smooth-steps", "-1"), "--smooth-steps must be >= 0, got -1"),
    (("--view", "bogus"), "unknown view 'bogus' (known: three_quarter"),
])
def test_bad_sample_arguments_write_nothing(tmp_path, trained, capsys, extra, message):
    out = tmp_path / "samples"
    assert cli.main(sample_args(trained, out, *extra)) == 2
    assert message in error_line(capsys, "sample")
    assert not out.exists(), "no partial output"


def damaged_models(tmp_path: Path, trained: Path) -> dict[str, tuple[Path, str, int]]:
    """Bad model files and folders: (path, message, exit status: 1 for a file's content, 2 for
    a bad argument)."""
    data = (trained / WEIGHTS_NAME).read_bytes()
    truncated = tmp_path / "truncated.pt"
    truncated.write_bytes(data[: len(data) // 2])
    state = torch.load(trained / WEIGHTS_NAME, weights_only=True)
    state["generator"] = {k: v.to(torch.int64) if v.is_floating_point() else v for k, v in state["generator"].items()}
    integer = save_checkpoint(tmp_path / "integer.pt", state)
    state = torch.load(trained / WEIGHTS_NAME, weights_only=True)
    hfg = save_checkpoint(tmp_path / "hfg.pt", {**state, "kind": "hfg"})
    return {
        "truncated": (truncated, f"{truncated}: truncated or corrupt checkpoint", 1),
        "integer tensors": (integer, "weights hold integer tensors where floats are expected: ", 1),
        "wrong kind": (hfg, "wrong kind, it holds a 'hfg' model but 'voxel' was asked for", 2),
        "missing": (tmp_path / "nothing.pt", "no such checkpoint file", 2),
        "empty folder": (tmp_path, f"holds neither {CHECKPOINT_NAME} nor {WEIGHTS_NAME}", 2),
    }


def test_bad_checkpoints_are_one_line_errors(tmp_path, trained, capsys):
    models = tmp_path / "models"
    models.mkdir()
    for name, (path, message, status) in damaged_models(models, trained).items():
        out = tmp_path / f"out-{name.replace(' ', '-')}"
        assert cli.main(sample_args(path, out)) == status, name
        assert message in error_line(capsys, "sample"), name
        assert not out.exists(), name


def test_resume_from_a_checkpoint_with_integer_weights(run, dataset, capsys):
    state = torch.load(run / CHECKPOINT_NAME, weights_only=True)
    state["generator"] = {k: v.to(torch.int32) if v.is_floating_point() else v for k, v in state["generator"].items()}
    save_checkpoint(run / CHECKPOINT_NAME, state)
    before = snapshot(run)
    assert cli.main(train_args(run, dataset, "--resume", "--steps", "3")) == 1  # bad data
    assert "generator weights hold integer tensors where floats are expected" in error_line(capsys, "train")
    assert snapshot(run) == before


# --------------------------------------------------------------------------- disk full
FSIZE_CHILD = textwrap.dedent(
    """
    import resource, signal, sys
    from paper_repro import cli

    limit = int(sys.argv[1])
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a write past the limit fails with EFBIG
    resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
    sys.exit(cli.main(sys.argv[2:]))
    """
)


@pytest.mark.filterwarnings("ignore:quality monitor:UserWarning")  # smoke data: too few val shapes, as warned
def test_file_size_limit_while_checkpointing_keeps_the_previous_checkpoint(run, dataset):
    before = (run / CHECKPOINT_NAME).read_bytes()
    weights = (run / WEIGHTS_NAME).read_bytes()
    env = {**os.environ, "PYTHONPATH": str(REPO_ROOT), "OMP_NUM_THREADS": "1"}
    limit = len(before) // 2  # the checkpoint cannot be written, the small files can
    proc = subprocess.run([sys.executable, "-c", FSIZE_CHILD, str(limit),
                           *train_args(run, dataset, "--resume", "--steps", "4")],
                          capture_output=True, text=True, timeout=300, env=env)
    assert proc.returncode == 1, proc.stderr[-2000:]
    err = proc.stderr.strip()
    assert "\n" not in err and err.startswith("paper-repro train: environment error: "), err
    assert f"{run / CHECKPOINT_NAME}: writing it failed (File too large); the previous file is kept" in err
    assert (run / CHECKPOINT_NAME).read_bytes() == before and (run / WEIGHTS_NAME).read_bytes() == weights
    assert sorted(p.name for p in run.iterdir() if p.name.startswith(".")) == [], "no temporary file, no lock"
    assert cli.main(train_args(run, dataset, "--resume", "--steps", "4")) == 0  # room again: it goes on
    assert load_checkpoint(run / CHECKPOINT_NAME)["step"] == 4


def test_disk_full_at_fsync_keeps_the_previous_checkpoint(run, dataset, monkeypatch, capsys):
    from paper_repro.training import checkpoint

    def full(fd):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    before = snapshot(run)
    monkeypatch.setattr(checkpoint.os, "fsync", full)
    assert cli.main(train_args(run, dataset, "--resume", "--steps", "4")) == 1
    err = error_line(capsys, "train")
    assert "environment error: [Errno 28]" in err and "No space left on device); the previous file is kept" in err
    after = snapshot(run)
    assert after[CHECKPOINT_NAME] == before[CHECKPOINT_NAME] and after[WEIGHTS_NAME] == before[WEIGHTS_NAME]
    assert not [p for p in run.iterdir() if p.name.startswith(".")]


def test_a_checkpoint_with_nan_weights_is_refused(tmp_path):
    import torch

    from paper_repro.training import CheckpointError, load_module_state

    module = torch.nn.Linear(2, 2)
    state = {k: v.clone() for k, v in module.state_dict().items()}
    state["weight"][0, 0] = float("nan")
    with pytest.raises(CheckpointError, match="NaN or infinite.*weight"):
        load_module_state(module, state, tmp_path / "generator.pt", "lfg")
