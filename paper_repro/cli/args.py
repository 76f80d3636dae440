"""Argument types shared by several commands (argparse ``type=`` callables)."""

from __future__ import annotations

import argparse

from ..config import CATEGORIES, ConfigError, check_category

__all__ = ["CLASS_HELP", "class_name", "class_list", "non_negative_int"]

CLASS_HELP = (f"shape class: {', '.join(CATEGORIES)}, or the name of a class built from your own meshes "
              "(`paper-repro data --source meshes`)")


def class_name(text: str) -> str:
    """One class name (:func:`paper_repro.config.check_category`), as an argparse type."""
    try:
        return check_category(text)
    except ConfigError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def class_list(text: str) -> list[str]:
    """Comma-separated class names, as an argparse type."""
    names = [class_name(t.strip()) for t in text.split(",") if t.strip()]
    if not names:
        raise argparse.ArgumentTypeError("expected at least one class name")
    return names


def non_negative_int(text: str) -> int:
    """An integer >= 0, as an argparse type."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {value}")
    return value
