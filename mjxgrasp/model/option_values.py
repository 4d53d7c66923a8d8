"""The value checks of the command-line options (model/options.py): each parses an option's
text or raises ValueError, which arg() turns into an argparse error naming the option."""

from __future__ import annotations

import argparse
from pathlib import Path

from mjxgrasp.hands.resolve import HANDS
from mjxgrasp.model.objects import SHAPES, mesh_source
from mjxgrasp.model.sizespec import parse_float, parse_size_token, unique_rows


def arg(parse, name: str):
    """argparse type= wrapper: turns ValueError into an argparse error for that option."""
    def f(text):
        try:
            return parse(text)
        except ValueError as e:
            raise argparse.ArgumentTypeError(str(e)) from None
    f.__name__ = name
    return f


def int_at_least(lo: int):
    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise ValueError(f"{text!r} is not an integer") from None
        if v < lo:
            raise ValueError(f"must be >= {lo}, got {v}")
        return v
    return parse


positive_int = int_at_least(1)
nonneg_int = int_at_least(0)


def seed_start(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise ValueError(f"{text!r} is not an integer") from None
    if not 0 <= v < 2**31:
        raise ValueError(f"must be in [0, 2**31), got {v}")
    return v


def nonneg_float(text: str) -> float:
    v = parse_float(text, "value")
    if v < 0:
        raise ValueError(f"must be >= 0, got {v:g}")
    return v


def positive_float(text: str) -> float:
    v = parse_float(text, "value")
    if v <= 0:
        raise ValueError(f"must be > 0, got {v:g}")
    return v


def object_mass(text: str) -> float:
    """--mass: kg, > 0 (GraspConfig.object_mass)."""
    try:
        return positive_float(text)
    except ValueError as e:
        raise ValueError(f"object_mass {e}") from None


def object_arg(text: str) -> str:
    """--object: a shape, a shipped mesh or a mesh file (checked to exist)."""
    if text not in SHAPES:
        mesh_source(text)
    return text


def hand_arg(text: str) -> str:
    """--hand's value: a shipped hand's name, or a hand MJCF / table file as an absolute path
    (ValueError if it is neither)."""
    if text in HANDS:
        return text
    if not Path(text).is_file():
        raise ValueError(f"{text!r} is neither a shipped hand ({', '.join(HANDS)}) nor a file")
    return str(Path(text).resolve())


def size_arg(text: str):
    """A --sizes / --size token: a shape parameter spec (NAME=VALUES,..., parsed once --object
    is known) is kept as text, anything else parsed now (parse_size_token)."""
    if "=" in text and not text.strip().startswith("grid:"):
        return text
    return parse_size_token(text)


def sizes_of(tokens, default) -> "np.ndarray":
    """Box sizes (N, 3) m from --sizes tokens (size_arg's; None: `default` (3,)), duplicates
    dropped; ValueError for a shape's parameter spec (a box-only command)."""
    import numpy as np  # noqa: PLC0415

    if tokens is None:
        return np.asarray(default, np.float64).reshape(1, 3)
    text = [t for t in tokens if isinstance(t, str)]
    if text:
        raise ValueError(f"argument --sizes: {text[0]!r} is a shape's parameters; this command "
                         "takes box sizes X,Y,Z, 'cracker' or grid specs")
    return unique_rows([r for t in tokens for r in t])
