"""Chosen shapes of a profile's dataset (:func:`paper_repro.data.ensure_shapes`) without building
the rest: the same bytes as the rows of a full build, found by shape index or by position within
a split exactly as the merge orders them, cached in the ``shapes/`` files a full build resumes
from, and read from ``sdf.npy`` once the class is merged.

Everything runs on the ``smoke`` profile (16^3) with 6 cars, whose splits are train = shapes
0, 2, 3, 4, val = 1, test = 5, so that every split and the ``"all"`` order are exercised.
"""

from __future__ import annotations

import numpy as np
import pytest

from paper_repro import geometry, paths
from paper_repro.config import load_profile
from paper_repro.data import build as B
from paper_repro.data import ensure_dataset, ensure_shapes, load_manifest, load_rows, load_split
from paper_repro.data.dataset import DatasetError
from paper_repro.data.plan import assign_split
from paper_repro.locks import FolderLockedError, folder_lock

from test_dataset import tree_bytes

CLASS = "car"
PROFILE = load_profile("smoke", data={"count": 6})
#: Positions asked for, per split ("all" too), in an order that is not sorted and with a repeat.
ASKED = {"train": [3, 1, 3], "val": [0], "test": [0], "all": [5, 4]}


def class_dir(root):
    return root / "procedural" / f"r{PROFILE.data.resolution}" / CLASS


def built_indices(root) -> list[int]:
    return sorted(int(p.stem) for p in (class_dir(root) / paths.SHAPES_DIRNAME).glob("*.json"))


def test_the_splits_are_the_ones_this_module_is_written_for():
    assert [assign_split(CLASS, f"{i:05d}", PROFILE.data.seed, PROFILE.data.split) for i in range(6)] == \
        ["train", "val", "train", "train", "train", "test"]


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """A full build of the class (the dataset folder)."""
    return ensure_dataset(PROFILE, [CLASS], root=tmp_path_factory.mktemp("full"), workers=1, progress=False)


@pytest.fixture(scope="module")
def partial(tmp_path_factory):
    """The chosen shapes from a folder where nothing was built: what came back, and what the
    folder held afterwards (taken now: a later test completes the class there)."""
    root = tmp_path_factory.mktemp("partial")
    got = {split: ensure_shapes(PROFILE, CLASS, js, split=split, root=root) for split, js in ASKED.items()}
    got["index"] = ensure_shapes(PROFILE, CLASS, [5, 2], root=root)  # by shape index, already built
    return {"root": root, "got": got, "built": built_indices(root),
            "merged": (class_dir(root) / paths.MANIFEST_NAME).exists() or (class_dir(root) / paths.SDF_NAME).exists()}


def test_chosen_shapes_are_the_rows_of_a_full_build_bit_for_bit(reference, partial):
    got = partial["got"]
    for split, positions in ASKED.items():
        want = np.asarray(load_split(reference, CLASS, split))[positions]
        assert got[split].dtype == np.float32 and got[split].shape == want.shape
        assert got[split].tobytes() == want.tobytes(), split
    rows = {e["index"]: e["row"] for e in load_manifest(reference, CLASS)["shapes"]}
    all_rows = np.asarray(load_split(reference, CLASS, "all"))
    assert got["index"].tobytes() == all_rows[[rows[5], rows[2]]].tobytes()
    assert not np.array_equal(got["train"][0], got["train"][1]), "different shapes, different fields"


def test_only_the_chosen_shapes_are_built_and_nothing_is_merged(partial):
    # train positions 3, 1 -> shapes 4, 2; val 0 -> 1; test 0 -> 5; all 5, 4 -> shapes 5, 1.
    assert partial["built"] == [1, 2, 4, 5]
    assert not partial["merged"]


def test_a_full_build_reuses_the_chosen_shapes_and_is_the_same_dataset(reference, partial):
    shapes = class_dir(partial["root"]) / paths.SHAPES_DIRNAME
    stamps = {i: (shapes / f"{i:05d}.npy").stat().st_mtime_ns for i in partial["built"]}
    folder = ensure_dataset(PROFILE, [CLASS], root=partial["root"], workers=1, progress=False)
    assert {i: (shapes / f"{i:05d}.npy").stat().st_mtime_ns for i in stamps} == stamps, "reused, not rebuilt"
    assert tree_bytes(folder, CLASS) == tree_bytes(reference, CLASS), \
        "the same sdf.npy bytes and manifest_hash as a build from scratch"


def test_a_merged_class_is_read_from_its_array_and_never_built(reference, monkeypatch):
    def no_build(*args, **kwargs):
        raise AssertionError("a merged class builds nothing")

    monkeypatch.setattr(B, "_run_tasks", no_build)
    for split, positions in ASKED.items():
        want = np.asarray(load_split(reference, CLASS, split))[positions]
        assert ensure_shapes(PROFILE, CLASS, positions, split=split, dataset=reference).tobytes() == want.tobytes()
    assert load_rows(reference, CLASS, [4, 0, 4]).tobytes() == np.asarray(load_split(reference, CLASS, "all"))[[4, 0, 4]].tobytes()
    with pytest.raises(IndexError, match="val split of 1"):
        ensure_shapes(PROFILE, CLASS, [1], split="val", dataset=reference)
    with pytest.raises(IndexError, match="no shape 6"):
        ensure_shapes(PROFILE, CLASS, [6], dataset=reference)
    with pytest.raises(IndexError, match="outside the 6 rows"):
        load_rows(reference, CLASS, [6])


def test_bad_positions_and_splits_are_refused_before_anything_is_built(tmp_path):
    with pytest.raises(IndexError, match="no shape 6 among its 6"):
        ensure_shapes(PROFILE, CLASS, [6], root=tmp_path)
    with pytest.raises(IndexError, match="test split of 1"):
        ensure_shapes(PROFILE, CLASS, [0, 1], split="test", root=tmp_path)
    with pytest.raises(ValueError, match="unknown split"):
        ensure_shapes(PROFILE, CLASS, [0], split="dev", root=tmp_path)
    assert not class_dir(tmp_path).exists()


def test_a_chosen_shape_that_does_not_build_is_an_error_and_the_split_skips_it(reference, tmp_path, monkeypatch):
    real = B.procedural.make_shape

    def broken(category, index, *args, **kwargs):
        if index == 2:
            raise geometry.MeshError("procedural car #2: made broken by the test")
        return real(category, index, *args, **kwargs)

    monkeypatch.setattr(B.procedural, "make_shape", broken)
    with pytest.raises(DatasetError, match="shape 2 did not build.*made broken by the test.*whole class"):
        ensure_shapes(PROFILE, CLASS, [1], split="train", root=tmp_path)  # train position 1 is shape 2
    with pytest.raises(DatasetError, match="shape 2 has no field"):
        ensure_shapes(PROFILE, CLASS, [2], root=tmp_path)
    # Recorded as skipped, shape 2 is in no split now (as the merge leaves it out): train
    # position 1 is shape 3, the row a full build with that shape skipped would give there.
    got = ensure_shapes(PROFILE, CLASS, [1], split="train", root=tmp_path)
    rows = {e["index"]: e["row"] for e in load_manifest(reference, CLASS)["shapes"]}
    assert got.tobytes() == np.asarray(load_split(reference, CLASS, "all"))[[rows[3]]].tobytes()


def test_shapes_to_build_need_the_class_lock_and_built_ones_do_not(partial, tmp_path):
    fresh = class_dir(tmp_path)
    with folder_lock(fresh, what="dataset class folder", name=paths.LOCK_NAME):
        with pytest.raises(FolderLockedError):
            ensure_shapes(PROFILE, CLASS, [0], root=tmp_path)
    assert built_indices(tmp_path) == []
    with folder_lock(class_dir(partial["root"]), what="dataset class folder", name=paths.LOCK_NAME):
        assert ensure_shapes(PROFILE, CLASS, [0], split="val", root=partial["root"]).tobytes() == \
            partial["got"]["val"].tobytes()
