"""Output folders: the up-front writability check and the one-writer lock (two processes,
a stale lock left by a killed holder)."""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import textwrap

import pytest

from paper_repro.locks import FolderLockedError, OutputFolderError, check_writable, folder_lock, lock_holder
from paper_repro.paths import LOCK_NAME, REPO_ROOT

HOLDER = textwrap.dedent(
    """
    import sys
    from paper_repro.locks import folder_lock

    with folder_lock(sys.argv[1], what="test folder"):
        print("held", flush=True)
        sys.stdin.read()  # hold until the parent closes our stdin (or kills us)
    """
)


@contextlib.contextmanager
def lock_held_elsewhere(folder):
    """A child process that holds ``folder``'s lock until its stdin is closed; yields it."""
    env = {**os.environ, "PYTHONPATH": str(REPO_ROOT)}
    proc = subprocess.Popen([sys.executable, "-c", HOLDER, str(folder)], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, text=True, env=env)
    try:
        assert proc.stdout.readline().strip() == "held"
        yield proc
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.wait(timeout=30)


@pytest.fixture
def holder(tmp_path):
    """(folder, process): ``tmp_path / "run"`` locked by another process."""
    with lock_held_elsewhere(tmp_path / "run") as proc:
        yield tmp_path / "run", proc


def test_second_writer_is_refused_with_the_holders_pid(holder):
    folder, proc = holder
    assert lock_holder(folder) == proc.pid
    with pytest.raises(FolderLockedError, match=rf"test folder {folder} is in use: process {proc.pid}") as info:
        with folder_lock(folder, what="test folder"):
            pass
    assert info.value.pid == proc.pid
    proc.stdin.close()  # the holder leaves its with-block: the lock is released and its file removed
    assert proc.wait(timeout=30) == 0
    assert not (folder / LOCK_NAME).exists()
    with folder_lock(folder) as path:
        assert path.read_text() == f"{os.getpid()}\n"


def test_lock_of_a_killed_holder_is_taken_over(holder):
    folder, proc = holder
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)
    assert lock_holder(folder) == proc.pid  # the file still names the dead holder
    with folder_lock(folder) as path:
        assert lock_holder(folder) == os.getpid() and path == folder / LOCK_NAME
    assert not path.exists()


def test_one_writer_within_a_process_too(tmp_path):
    with folder_lock(tmp_path / "a"):
        with pytest.raises(FolderLockedError, match=f"process {os.getpid()}"):
            with folder_lock(tmp_path / "a"):
                pass
        with folder_lock(tmp_path / "b"):  # another folder is another lock
            pass
    with folder_lock(tmp_path / "a"):  # released on leaving, also after an error inside
        pass


def test_lock_is_released_when_the_block_raises(tmp_path):
    with pytest.raises(KeyError):
        with folder_lock(tmp_path):
            raise KeyError("boom")
    assert not (tmp_path / LOCK_NAME).exists()
    with folder_lock(tmp_path):
        pass


def test_check_writable_names_the_problem_and_creates_nothing(tmp_path):
    a_file = tmp_path / "notes.txt"
    a_file.write_text("x")
    assert check_writable(tmp_path / "new" / "deeper") == tmp_path / "new" / "deeper"
    assert not (tmp_path / "new").exists()
    with pytest.raises(OutputFolderError, match=r"notes\.txt: it is a file, not a folder"):
        check_writable(a_file)
    with pytest.raises(OutputFolderError, match=r"notes\.txt is a file, not a folder"):
        check_writable(a_file / "run")
    with pytest.raises(OutputFolderError, match=r"is 300 bytes long, more than the \d+ allowed"):
        check_writable(tmp_path / ("x" * 300))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.txt"]


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write into any folder")
def test_check_writable_refuses_a_read_only_folder(tmp_path):
    locked = tmp_path / "ro"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        with pytest.raises(OutputFolderError, match="ro is not writable"):
            check_writable(locked / "run")
    finally:
        locked.chmod(0o700)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="uses /proc, where nobody may create folders")
def test_folder_that_cannot_be_created_is_an_output_error():
    with pytest.raises(OutputFolderError, match="/proc/paper-repro-test: cannot write into it"):
        with folder_lock("/proc/paper-repro-test"):
            pass
