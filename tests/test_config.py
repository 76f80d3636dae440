"""Profiles: paper defaults, overrides, and errors that name the offending key."""

import dataclasses

import pytest

from paper_repro.config import (
    CATEGORIES,
    PROFILES,
    ConfigError,
    Profile,
    classes_for,
    load_profile,
    load_yaml,
    profile_from_dict,
    profile_to_dict,
)


def test_defaults_are_the_papers():
    p = Profile()
    assert p.lfg.z_dim == 200 and p.lfg.channels == (512, 256, 128, 64) and p.lfg.kernel_size == 5
    assert p.lfg.resolution == 64 == p.data.resolution
    assert (p.train.lr_d, p.train.lr_g, p.train.d_skip_accuracy) == (2e-4, 5e-4, 0.8)
    assert (p.spectral.cutoff, p.spectral.mask) == (8, "box")


@pytest.mark.parametrize("name", PROFILES)
def test_shipped_profiles_load_and_round_trip(name):
    p = load_profile(name)
    assert p.name == name
    assert p.lfg.resolution == p.data.resolution
    assert profile_from_dict(profile_to_dict(p)) == p
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.train.steps = 1  # type: ignore[misc]


def test_cutoff_scales_with_resolution():
    for name in PROFILES:
        p = load_profile(name)
        assert p.spectral.cutoff / p.data.resolution == pytest.approx(8 / 64)


def test_unknown_key_is_named():
    with pytest.raises(ConfigError, match=r"'train\.lr'"):
        load_profile("cpu", train={"lr": 1e-3})
    with pytest.raises(ConfigError, match=r"'bogus'"):
        profile_from_dict({"bogus": 1})


def test_wrong_type_and_inconsistency_are_errors():
    with pytest.raises(ConfigError, match=r"train\.steps"):
        profile_from_dict({"train": {"steps": "many"}})
    with pytest.raises(ConfigError, match="data.resolution"):
        profile_from_dict({"data": {"resolution": 32}})  # paper LFG widths give 64^3
    with pytest.raises(ConfigError, match="no profile"):
        load_profile("does-not-exist")


def test_overrides_apply():
    p = load_profile("smoke", train={"steps": 7})
    assert p.train.steps == 7 and p.train.batch_size == load_profile("smoke").train.batch_size
    assert load_profile("cpu", lfg={"channels": [128, 64, 32]}).lfg.channels == (128, 64, 32)


@pytest.mark.parametrize("section, key, value", [
    ("train", "checkpoint_every", 0), ("train", "log_every", 0), ("train", "batch_size", 0),
    ("train", "lr_g", float("nan")), ("train", "lr_d", float("inf")), ("train", "beta1", 1.0),
    ("data", "padding", 0.7), ("data", "resolution", 1024), ("data", "count", 0), ("hfg", "dropout", 1.0),
])
def test_out_of_range_values_are_refused_naming_the_key(section, key, value):
    with pytest.raises(ConfigError, match=rf"{section}\.{key} must be a finite number in"):
        load_profile("smoke", **{section: {key: value}})


def test_classes_for_all_is_every_category_and_one_name_is_itself():
    assert classes_for("all") == CATEGORIES
    assert classes_for("chair") == ("chair",)
    assert classes_for("my_sofa-2") == ("my_sofa-2",)  # any folder-safe class name, not only CATEGORIES
    with pytest.raises(ConfigError, match="bad class name"):
        classes_for("../chair")


def test_floats_read_as_yaml_1_2_reads_them():
    """PyYAML reads ``1e-4`` as a string (YAML 1.1 wants ``1.0e-4``); a user types both."""
    values = load_yaml("a: 1e-4\nb: 5E3\nc: 1.0e-4\nd: -2e-3\ne: 12\nf: 1e\ng: 0.5\n", "test")
    assert values == {"a": 1e-4, "b": 5000.0, "c": 1e-4, "d": -2e-3, "e": 12, "f": "1e", "g": 0.5}
    assert isinstance(values["b"], float) and isinstance(values["e"], int)
    assert load_profile("smoke", train=load_yaml("lr_d: 1e-4", "test")).train.lr_d == 1e-4


def test_a_bad_override_is_named_as_the_override():
    with pytest.raises(ConfigError) as info:
        load_profile("smoke", train={"lr_d": "fast"})
    message = str(info.value)
    assert message.startswith("train.lr_d: expected float") and "an override of train.lr_d" in message
    with pytest.raises(ConfigError, match=r"unknown config key 'train\.nope'.*an override of train\.nope"):
        load_profile("smoke", train={"nope": 1})
