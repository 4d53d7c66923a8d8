"""Object-size specifications: `X,Y,Z`, `cracker` and `grid:AXIS=VALUES,...` texts -> (S, 3) arrays.

Used by the sweep's --sizes option and the experiments; every extent is checked against the
supported range [SIZE_MIN, SIZE_MAX] m.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from mjxgrasp.constants import AXES, CRACKER_BOX_SIZE, SIZE_MAX, SIZE_MIN
from mjxgrasp.errors import InputError


def parse_float(text: str, what: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise InputError(f"{what}: {text!r} is not a number") from None
    if not math.isfinite(v):
        raise InputError(f"{what}: {text!r} is not finite")
    return v


def check_extent(v: float, what: str) -> float:
    if not SIZE_MIN <= v <= SIZE_MAX:
        raise InputError(f"{what}: {v:g} m is outside the supported range [{SIZE_MIN}, {SIZE_MAX}] m "
                         "(sizes are full extents in metres)")
    return v


def _values(rhs: str, what: str) -> list[float]:
    """VALUES of a spec (to 1e-9 m): `START:STOP:N` (N evenly spaced, both ends included), `V`
    or `V1/V2/...`."""
    if ":" in rhs:
        fields = rhs.split(":")
        if len(fields) != 3:
            raise InputError(f"{what}: {rhs!r} is not START:STOP:N")
        start, stop = parse_float(fields[0], what), parse_float(fields[1], what)
        try:
            n = int(fields[2])
        except ValueError:
            raise InputError(f"{what}: count {fields[2]!r} in {rhs!r} is not an integer") from None
        if n < 1:
            raise InputError(f"{what}: count must be >= 1, got {n}")
        if n > 1000:
            raise InputError(f"{what}: count must be <= 1000, got {n}")
        if n == 1 and start != stop:
            raise InputError(f"{what}: START:STOP:1 needs START == STOP, got {rhs!r}")
        vals = np.linspace(start, stop, n).tolist()
    else:
        vals = [parse_float(v, what) for v in rhs.split("/")]
    return [round(v, 9) for v in vals]


def parse_grid(spec: str) -> np.ndarray:
    """Sizes (N, 3) m of a grid spec `grid:AXIS=VALUES,AXIS=VALUES,...`.

    AXIS is x, y or z; VALUES is `START:STOP:N` (N evenly spaced values, both ends included),
    a single value `V`, or a list `V1/V2/...`. Axes not named keep the cracker box's extent
    (0.060, 0.158, 0.210 m). The product is ordered x-major (x slowest, then y, then z).
    """
    if not spec.startswith("grid:"):
        raise InputError(f"grid spec must start with 'grid:', got {spec!r}")
    body = spec[len("grid:"):]
    if not body.strip():
        raise InputError("grid spec names no axis; e.g. grid:x=0.04:0.10:4")
    values = {a: [float(v)] for a, v in zip(AXES, CRACKER_BOX_SIZE)}
    seen = set()
    for part in body.split(","):
        axis, eq, rhs = part.strip().partition("=")
        axis = axis.strip().lower()
        if not eq or axis not in AXES:
            raise InputError(f"grid spec {spec!r}: {part!r} is not AXIS=VALUES with AXIS x, y or z")
        if axis in seen:
            raise InputError(f"grid spec {spec!r}: axis {axis} given twice")
        seen.add(axis)
        what = f"grid axis {axis}"
        values[axis] = [check_extent(v, what) for v in _values(rhs, what)]
    grid = np.array(np.meshgrid(values["x"], values["y"], values["z"], indexing="ij"))
    return grid.reshape(3, -1).T.astype(np.float64)


def parse_size(text: str) -> np.ndarray:
    """One size `X,Y,Z` (full extents, m) as a (3,) float64 array."""
    parts = text.split(",")
    if len(parts) != 3:
        raise InputError(f"size {text!r} is not X,Y,Z (three numbers in metres, comma separated)")
    return np.array([check_extent(parse_float(p, f"size {text!r}"), f"size {text!r} ({a})")
                     for p, a in zip(parts, AXES)], dtype=np.float64)


def unique_rows(rows) -> np.ndarray:
    """Sizes with duplicates (to 1e-9 m) dropped, first occurrence kept, as (N, 3) float64."""
    out, seen = [], set()
    for r in rows:
        key = tuple(np.round(np.asarray(r, dtype=np.float64), 9))
        if key not in seen:
            seen.add(key)
            out.append(key)
    if not out:
        raise InputError("no object size given")
    return np.array(out, dtype=np.float64).reshape(-1, 3)


def parse_size_token(token: str) -> np.ndarray:
    """Sizes (N, 3) m of one token: `X,Y,Z`, a grid spec (parse_grid) or `cracker`."""
    token = token.strip()
    if token.startswith("grid:"):
        return parse_grid(token)
    if token.lower() == "cracker":
        return np.array([CRACKER_BOX_SIZE], dtype=np.float64)
    return parse_size(token)[None]


def parse_sizes(tokens: str | Sequence[str]) -> np.ndarray:
    """Sizes (N, 3) m from tokens, each `X,Y,Z`, a grid spec (parse_grid) or `cracker`; a string
    is split on whitespace. Duplicates (to 1e-9 m) are dropped, first occurrence kept."""
    if isinstance(tokens, str):
        tokens = tokens.split()
    return unique_rows([r for t in tokens if t.strip() for r in parse_size_token(t)])


ALIASES = {"r": "radius", "h": "height", "x": "size_x", "y": "size_y", "z": "size_z"}


def parse_shape_sizes(token: str, shape) -> np.ndarray:
    """Extents (N, 3) m of a shape's parameter spec `NAME=VALUES,NAME=VALUES` (objects.Shape:
    a cylinder's or capsule's `radius=...,height=...` or `r=...,h=...`, a sphere's `r=...`,
    a box's `x=...,y=...,z=...`), VALUES as in parse_grid; every combination, the first
    parameter slowest. Parameters not named keep the shape's default size (objects.NOMINAL)."""
    from mjxgrasp.model.objects import NOMINAL  # noqa: PLC0415

    given = {}
    for part in token.split(","):
        name, eq, rhs = part.strip().partition("=")
        name = ALIASES.get(name.strip().lower(), name.strip().lower())
        if not eq or name not in shape.params:
            raise InputError(f"size spec {token!r}: {part!r} is not NAME=VALUES with NAME one of "
                             f"a {shape.name}'s parameters {shape.params}")
        if name in given:
            raise InputError(f"size spec {token!r}: {name} given twice")
        given[name] = _values(rhs, f"{shape.name} {name}")
    default = shape.values(np.asarray(NOMINAL[shape.name], np.float64))
    axes = [given.get(p, [float(default[p])]) for p in shape.params]
    combos = np.array(np.meshgrid(*axes, indexing="ij")).reshape(len(axes), -1)
    ext = shape.extents(**dict(zip(shape.params, combos)))
    for row in ext:
        for v, a in zip(row, AXES):
            check_extent(float(v), f"size spec {token!r} ({a} extent)")
    shape.check_extents(ext, f"size spec {token!r}")
    return ext
