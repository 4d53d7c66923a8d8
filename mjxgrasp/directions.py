"""The force directions of both force tests, in one table: name, unit vector, csv-safe label.

Each protocol pushes along them in its own order, written against this table: the sweep's
six-axis force test in the table's (metrics/wrench.py FORCE_DIRECTIONS: the force_margin_<label>
columns of its results.csv), the floating hand's "fc" test in the field's evaluator's
(grasp/schedule.py DIRECTION_NAMES: its first failed direction names a grasp's slip). A base
module, so that the report (below metrics and grasp) reads the labels from here too.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

# name, unit vector (world frame), label (name in a csv column: p for +, n for -)
TABLE = (
    ("+x", (1, 0, 0), "px"), ("-x", (-1, 0, 0), "nx"),
    ("+y", (0, 1, 0), "py"), ("-y", (0, -1, 0), "ny"),
    ("+z", (0, 0, 1), "pz"), ("-z", (0, 0, -1), "nz"),
)
NAMES = tuple(name for name, _, _ in TABLE)
_VECTOR = {name: v for name, v, _ in TABLE}
_LABEL = {name: lab for name, _, lab in TABLE}


def vectors(names: Sequence[str] = NAMES) -> np.ndarray:
    """(D, 3) float64: the unit vectors of direction names, in their order."""
    return np.array([_VECTOR[n] for n in names], dtype=np.float64)


def label(name: str) -> str:
    """The csv-safe label of a direction name: '-x' -> 'nx', '+x' -> 'px', ...; a name outside
    the table (the floating lift's single 'lift') is its own label."""
    return _LABEL.get(name, name)


LABELS = tuple(label(n) for n in NAMES)
