"""The one table of force directions: names, unit vectors and csv labels, and each force test's
order written against it."""

import numpy as np

from mjxgrasp import directions
from mjxgrasp.grasp import schedule
from mjxgrasp.metrics import wrench
from mjxgrasp.report import columns, poses


def test_one_table_and_each_protocols_order():
    assert directions.NAMES == ("+x", "-x", "+y", "-y", "+z", "-z") == wrench.FORCE_DIRECTIONS
    assert columns.DIRECTION_LABELS == ("px", "nx", "py", "ny", "pz", "nz")
    assert schedule.DIRECTION_NAMES == ("-x", "+x", "-y", "+y", "-z", "+z")
    for names, vectors in ((wrench.FORCE_DIRECTIONS, wrench.DIRECTION_VECTORS),
                           (schedule.DIRECTION_NAMES, schedule.DIRECTIONS)):
        assert vectors.dtype == np.float64 and vectors.shape == (6, 3)
        for name, v in zip(names, vectors):
            axis = "xyz".index(name[1])
            assert v[axis] == (1 if name[0] == "+" else -1) and np.count_nonzero(v) == 1
            assert not np.signbit(np.delete(v, axis)).any()  # +0.0: the forces bit for bit
    assert [poses.direction_label(n) for n in schedule.DIRECTION_NAMES] == [
        "nx", "px", "ny", "py", "nz", "pz"]
    assert poses.direction_label("lift") == "lift"
    assert schedule.direction_names("lift") == ("lift",)
    assert schedule.direction_names("fc") == schedule.DIRECTION_NAMES
