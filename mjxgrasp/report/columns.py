"""Flattening a batched grasp result into flat CSV columns, and getting per-finger arrays back.

Column names (results.csv, docs/usage.md):
  size_x, size_y, size_z (m), seed, then every scalar field (B,) as `<field>`, per-finger fields
  (B, 5) as `<field>_<finger>`, per-finger vectors (B, 5, 3) as `<field>_<finger>_<axis>`
  (axis x/y/z), the force margins (B, 6) as `force_margin_<px|nx|py|ny|pz|nz>` (N, pushing along
  +x, -x, ... : directions.py's table), other (B, k) fields as `<field>_<i>`. Fields with more
  dimensions (the trajectory (B, T, 5, 3)) are not columns; they are returned separately.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping

import numpy as np

from mjxgrasp import directions
from mjxgrasp.constants import AXES
from mjxgrasp.report.stats import round_sizes

SIZE_COLUMNS = ("size_x", "size_y", "size_z")
KEY_COLUMNS = (*SIZE_COLUMNS, "seed")
# Columns a study of another shape than the box adds (model.objects.Shape.values, MeshShape):
# name -> (axis label, factor from the stored SI value, unit)
PARAMETER_COLUMNS = {"radius": ("radius", 1000.0, "mm"), "height": ("height", 1000.0, "mm"),
                     "scale": ("mesh scale", 1.0, "")}


def parameter_columns(rows) -> list[str]:
    """The shape parameter columns that rows (results.csv) hold, in PARAMETER_COLUMNS' order."""
    return [c for c in PARAMETER_COLUMNS if c in rows]

# Preferred column order for the known fields; unknown fields follow in the order given.
SCALAR_ORDER = (
    "success", "ik_converged", "ik_residual", "plan_usable", "contact_count", "contact_spread",
    "normal_sum_norm", "grasp_valid", "perturbation_passed", "max_displacement", "lift_passed",
    "diverged", "q1", "failure", "wrench_test_passed",
)
FINGER_ORDER = ("reach_success", "fingertip_error", "total_movement", "movement_efficiency")
FINGER_AXIS_ORDER = ("fingertip_error_xyz",)
DIRECTION_LABELS = directions.LABELS  # the sweep's force directions (directions.NAMES) in columns
NOT_COLUMNS = ("trajectory",)  # always kept out of the CSV, whatever its shape


def result_to_dict(result) -> dict[str, np.ndarray]:
    """A result as {field: np.ndarray}: accepts a mapping, a dataclass (e.g. GraspResult) or any
    object with attributes. None values are dropped."""
    if isinstance(result, Mapping):
        items = result.items()
    elif dataclasses.is_dataclass(result):
        items = ((f.name, getattr(result, f.name)) for f in dataclasses.fields(result))
    else:
        items = vars(result).items()
    return {str(k): np.asarray(v) for k, v in items if v is not None}


def _ordered(names, preferred) -> list[str]:
    return [n for n in preferred if n in names] + [n for n in names if n not in preferred]


def flatten_result(result, sizes, seeds, mask=None, *, fingers: tuple[str, ...]
                   ) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """Flatten one batch into columns.

    result: mapping/dataclass of arrays with leading dimension B (any subset or superset of the
      GraspResult fields). sizes: (B, 3) full box extents in m (stored rounded to 1e-9 m; pass the
      float64 sizes you requested, not a float32 copy). seeds: (B,) integers.
      mask: optional (B,) bool, rows to keep (e.g. to drop padding of the last batch).
      fingers: the hand's finger names (scene.hand.fingers), the `<field>_<finger>` columns.
    Returns (columns {name: (M,) array} in CSV order, arrays {name: (M, ...)} not in the CSV).
    """
    fields = result_to_dict(result)
    sizes = np.asarray(sizes, dtype=np.float64)
    seeds = np.asarray(seeds)
    if sizes.ndim != 2 or sizes.shape[1] != 3:
        raise ValueError(f"sizes must have shape (B, 3), got {sizes.shape}")
    b = sizes.shape[0]
    if seeds.shape != (b,):
        raise ValueError(f"seeds must have shape ({b},), got {seeds.shape}")
    if seeds.dtype.kind not in "iu":
        if seeds.dtype.kind != "f" or not np.all(np.isfinite(seeds) & (seeds == np.round(seeds))):
            raise ValueError("seeds must be integers")
    keep = np.ones(b, dtype=bool) if mask is None else np.asarray(mask, dtype=bool)
    if keep.shape != (b,):
        raise ValueError(f"mask must have shape ({b},), got {keep.shape}")

    scalar, finger, finger_axis, other, arrays = {}, {}, {}, {}, {}
    for name, a in fields.items():
        if a.ndim == 0 or a.shape[0] != b:
            raise ValueError(f"result field {name!r} has shape {a.shape}; leading dimension must be {b}")
        if name in NOT_COLUMNS or a.ndim > 3 or (a.ndim == 3 and a.shape[1:] != (len(fingers), 3)):
            arrays[name] = a[keep]
        elif a.ndim == 1:
            scalar[name] = a
        elif a.shape[1:] == (len(fingers),):
            finger[name] = a
        elif a.ndim == 3:
            finger_axis[name] = a
        else:
            other[name] = a

    rs = round_sizes(sizes)
    cols: dict[str, np.ndarray] = {c: rs[:, i] for i, c in enumerate(SIZE_COLUMNS)}
    cols["seed"] = seeds.astype(np.int64)
    for name in _ordered(scalar, SCALAR_ORDER):
        cols[name] = scalar[name]
    for name in _ordered(finger, FINGER_ORDER):
        for j, f in enumerate(fingers):
            cols[f"{name}_{f}"] = finger[name][:, j]
    for name in _ordered(finger_axis, FINGER_AXIS_ORDER):
        for j, f in enumerate(fingers):
            for k, ax in enumerate(AXES):
                cols[f"{name}_{f}_{ax}"] = finger_axis[name][:, j, k]
    for name, a in other.items():
        labels = DIRECTION_LABELS if name == "force_margin" and a.shape[1] == 6 else range(a.shape[1])
        for i, label in enumerate(labels):
            cols[f"{name}_{label}"] = a[:, i]
    return {k: v[keep] for k, v in cols.items()}, arrays


def format_column(a: np.ndarray) -> list[str]:
    """CSV text of a 1-D column: bools as True/False, integers as integers, floats as the shortest
    text that reads back to the same value of their dtype (nan, inf allowed)."""
    a = np.asarray(a)
    if a.dtype.kind == "b":
        return ["True" if v else "False" for v in a]
    if a.dtype.kind in "iu":
        return [str(int(v)) for v in a]
    return [str(v) for v in a]


def parse_column(texts: list[str]) -> np.ndarray:
    """Inverse of format_column: bool if every entry is True/False, int64 if every entry is an
    integer, else float64 (empty -> NaN); text that is none of these stays a str array."""
    if texts and all(t in ("True", "False") for t in texts):
        return np.array([t == "True" for t in texts], dtype=bool)
    try:
        if texts:
            return np.array([int(t) for t in texts], dtype=np.int64)
    except ValueError:
        pass
    try:
        return np.array([float(t) if t != "" else np.nan for t in texts], dtype=np.float64)
    except ValueError:
        return np.array(texts, dtype=str)


def fingers_of(rows: Mapping) -> tuple[str, ...]:
    """The finger names of a results table, in column order: from its `fingertip_error_<finger>`
    columns (any hand's); () for a table without per-finger columns."""
    pre = "fingertip_error_"
    names = tuple(c[len(pre):] for c in rows
                  if c.startswith(pre) and not c.startswith(pre + "xyz_"))
    return names


def finger_array(rows: Mapping, field: str) -> np.ndarray | None:
    """(N, F) array of a per-finger field from flat columns (`<field>_<finger>`, the fingers of
    fingers_of(rows)), or None if any finger's column is missing."""
    names = [f"{field}_{f}" for f in fingers_of(rows)]
    if not names or not all(n in rows for n in names):
        return None
    return np.stack([np.asarray(rows[n]) for n in names], axis=1)


def finger_axis_array(rows: Mapping, field: str) -> np.ndarray | None:
    """(N, F, 3) array of a per-finger vector field from `<field>_<finger>_<axis>` columns, or
    None."""
    names = [[f"{field}_{f}_{ax}" for ax in AXES] for f in fingers_of(rows)]
    if not names or not all(n in rows for row in names for n in row):
        return None
    return np.stack([np.stack([np.asarray(rows[n]) for n in row], axis=1) for row in names], axis=1)


def n_rows(rows: Mapping) -> int:
    """Number of rollouts in a column dict (0 if empty)."""
    for v in rows.values():
        return int(np.asarray(v).shape[0])
    return 0
