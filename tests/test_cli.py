"""The command line: one registry in pipeline order, help everywhere, and errors that are one
line with an exit status instead of a traceback."""

from __future__ import annotations

import errno
import subprocess
import sys

import pytest

from paper_repro import cli
from paper_repro.errors import ReproError


def test_commands_in_pipeline_order_and_help(capsys):
    assert list(cli.COMMANDS) == ["sdf", "data", "train", "sample", "evaluate"]
    assert cli.main(["--help"]) == 0
    out = capsys.readouterr().out
    assert [c for c in cli.COMMANDS if c in out] == list(cli.COMMANDS)
    for name in cli.COMMANDS:
        assert cli.main([name, "--help"]) == 0
        assert f"paper-repro {name}" in capsys.readouterr().out


def test_no_command_and_unknown_command(capsys):
    assert cli.main([]) == 2
    assert cli.main(["fly"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "invalid choice: 'fly'" in err[0]


def test_bad_argument_is_one_line(capsys):
    assert cli.main(["train", "lfg", "--steps", "many"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--steps" in err[0] and "paper-repro train --help" in err[0]


@pytest.fixture
def failing(monkeypatch):
    """Make ``paper-repro sdf`` raise what the test asks."""
    def use(exc):
        monkeypatch.setattr(cli.COMMANDS["sdf"], "run", lambda args: (_ for _ in ()).throw(exc))
    return use


def test_user_error_is_a_message_and_exit_2(failing, capsys):
    failing(ReproError("mesh.obj: no such file"))
    assert cli.main(["sdf", "mesh.obj", "--out", "o"]) == 2
    assert capsys.readouterr().err == "paper-repro sdf: error: mesh.obj: no such file\n"


def test_environment_fault_is_exit_1(failing, capsys):
    failing(OSError(errno.ENOSPC, "No space left on device"))
    assert cli.main(["sdf", "mesh.obj", "--out", "o"]) == 1
    assert "environment error" in capsys.readouterr().err


def test_debug_shows_the_traceback(failing):
    failing(ReproError("boom"))
    with pytest.raises(ReproError, match="boom"):
        cli.main(["--debug", "sdf", "mesh.obj", "--out", "o"])


def test_a_bug_is_not_hidden(failing):
    failing(ZeroDivisionError("bug"))
    with pytest.raises(ZeroDivisionError):
        cli.main(["sdf", "mesh.obj", "--out", "o"])


def test_module_entry_point():
    proc = subprocess.run([sys.executable, "-m", "paper_repro", "--help"], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0 and "evaluate" in proc.stdout


@pytest.mark.parametrize("argv, target", [
    (["data", "--category", "chair"], ("paper_repro.data.build", "build_dataset")),
    (["train", "lfg", "--category", "chair", "--monitor", "0"], ("paper_repro.training", "train")),
    (["evaluate", "--categories", "chair"], ("paper_repro.evaluation", "evaluate")),
])
def test_set_reaches_the_library_in_the_one_profile(argv, target, monkeypatch, capsys):
    """``--set`` is applied once, at the command line, and the library gets that Profile."""
    import importlib

    from paper_repro.config import Profile

    seen = []

    def fake(*args, **kwargs):
        seen.append([a for a in (*args, *kwargs.values()) if isinstance(a, (Profile, int))])
        raise ReproError("stopped here")

    monkeypatch.setattr(importlib.import_module(target[0]), target[1], fake)
    assert cli.main([*argv, "--profile", "smoke", "--set", "data.resolution=32", "--set", "lfg.channels=[8, 8, 8]",
                     "--set", "voxel.channels=[8, 8, 8]"]) == 2
    assert "stopped here" in capsys.readouterr().err
    found = seen[0]
    profiles = [a for a in found if isinstance(a, Profile)]
    if argv[0] == "data":  # the data command hands the data section on, setting by setting
        assert 32 in found
    else:
        assert profiles and profiles[0].name == "smoke" and profiles[0].data.resolution == 32


def test_set_takes_floats_in_exponent_form():
    from paper_repro.cli.args import setting

    assert setting("train.lr_d=1e-4") == (["train", "lr_d"], 1e-4)
    assert setting("train.lr_d=1.0e-4") == (["train", "lr_d"], 1e-4)


def test_a_bad_set_is_one_line(capsys):
    assert cli.main(["data", "--profile", "smoke", "--set", "data.nope=1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "data.nope" in err[0]
