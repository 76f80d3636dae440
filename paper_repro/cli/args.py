"""Argument types and options shared by several commands (argparse ``type=`` callables, and
the ``--profile`` / ``--set`` pair that :func:`resolve_profile` turns into one
:class:`~paper_repro.config.Profile`)."""

from __future__ import annotations

import argparse

from ..config import CATEGORIES, DEFAULT_PROFILE, PROFILES, ConfigError, check_category, check_profile_name, load_yaml

__all__ = [
    "CATEGORY_HELP",
    "category_name",
    "category_list",
    "profile_name",
    "non_negative_int",
    "setting",
    "settings_overrides",
    "add_profile_arguments",
    "resolve_profile",
]

CATEGORY_HELP = (f"shape category: {', '.join(CATEGORIES)}, or the name of a category built from your own meshes "
                 "(`paper-repro data --source meshes`)")


def category_name(text: str) -> str:
    """One category name (:func:`paper_repro.config.check_category`), as an argparse type."""
    try:
        return check_category(text)
    except ConfigError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def category_list(text: str) -> list[str]:
    """Comma-separated category names, as an argparse type."""
    names = [category_name(t.strip()) for t in text.split(",") if t.strip()]
    if not names:
        raise argparse.ArgumentTypeError("expected at least one class name")
    return names


def profile_name(text: str) -> str:
    """A profile *name* (:func:`paper_repro.config.check_profile_name`: never a path), as an
    argparse type: for options that name shipped checkpoints or output folders."""
    try:
        return check_profile_name(text)
    except ConfigError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def non_negative_int(text: str) -> int:
    """An integer >= 0, as an argparse type."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {value}")
    return value


def setting(text: str) -> tuple[list[str], object]:
    """``SECTION.KEY=VALUE`` (the value read as YAML: ``0.125``, ``[64, 32]``, ``true``), as an
    argparse type; returns the key path and the value."""
    key, sep, value = text.partition("=")
    path = key.strip().split(".")
    if not sep or len(path) != 2 or not all(path):
        raise argparse.ArgumentTypeError(f"expected SECTION.KEY=VALUE (e.g. data.truncation=0.125), got {text!r}")
    try:
        return path, load_yaml(value, f"--set {key.strip()[:60]}")
    except ConfigError as exc:  # bad YAML, or an alias bomb: one short line
        raise argparse.ArgumentTypeError(str(exc)) from None


def settings_overrides(settings: list[tuple[list[str], object]] | None) -> dict[str, dict[str, object]]:
    """``--set`` values as the nested overrides :func:`paper_repro.config.load_profile` takes."""
    out: dict[str, dict[str, object]] = {}
    for (section, key), value in settings or ():
        out.setdefault(section, {})[key] = value
    return out


def add_profile_arguments(parser: argparse.ArgumentParser, *, help: str, set_help: str,
                          example: str = "data.truncation=0.125", explicit: bool = False) -> None:
    """``--profile NAME_OR_YAML`` (default :data:`~paper_repro.config.DEFAULT_PROFILE`) and the
    repeatable ``--set SECTION.KEY=VALUE`` of a command; ``help`` says what the profile is for.
    ``explicit``: ``args.profile`` stays None when the option is not given (for a command that
    says so), and :func:`resolve_profile` still resolves the default."""
    parser.add_argument("--profile", default=None if explicit else DEFAULT_PROFILE,
                        help=f"{help}: {', '.join(PROFILES)} or a YAML path (default: {DEFAULT_PROFILE})")
    parser.add_argument("--set", dest="settings", type=setting, action="append", metavar="SECTION.KEY=VALUE",
                        help=f"override one profile setting, e.g. --set {example} (repeatable; {set_help})")


def resolve_profile(args: argparse.Namespace):
    """The one :class:`~paper_repro.config.Profile` of a command: ``--profile`` (or
    :data:`~paper_repro.config.DEFAULT_PROFILE`) with every ``--set`` applied. The library receives this object."""
    from ..config import load_profile

    return load_profile(args.profile or DEFAULT_PROFILE, **settings_overrides(args.settings))
