"""make_all writes real, non-blank PNGs from a synthetic results folder."""

import numpy as np
import pytest

from mjxgrasp.hands.dexhand import FINGERS
from mjxgrasp.report.plots import make_all, plot_success_vs_size
from mjxgrasp.report.results import ResultsWriter, read_results
from plots_check import check_png



def synthetic(sizes, seeds, t=20, trajectory=True):
    rng = np.random.default_rng(0)
    b = len(seeds)
    xyz = rng.normal(0, 0.01, (b, 5, 3))
    res = {
        "success": rng.random(b) < 0.2 + 4 * sizes[:, 0],
        "contact_count": rng.integers(0, 10, b),
        "diverged": rng.random(b) < 0.05,
        "reach_success": np.linalg.norm(xyz, axis=2) < 0.02,
        "fingertip_error": np.linalg.norm(xyz, axis=2),
        "fingertip_error_xyz": xyz,
        "total_movement": rng.uniform(0.015, 0.035, (b, 5)),
        "movement_efficiency": rng.uniform(0.85, 1.0, (b, 5)),
    }
    res["fingertip_error"][0, 0] = np.nan  # a diverged rollout must not break the plots
    if trajectory:
        ramp = np.linspace(0, 1, t)[None, :, None, None]
        res["trajectory"] = rng.normal(0, 0.05, (b, 1, 5, 3)) + ramp * rng.normal(0, 0.02, (b, 1, 5, 3))
    return res


def folder(path, grid, n_seeds=15, trajectory=True):
    sizes = np.array([s for s in grid for _ in range(n_seeds)], dtype=np.float64)
    seeds = np.tile(np.arange(n_seeds), len(grid))
    w = ResultsWriter(path, fingers=FINGERS)
    w.write_chunk(synthetic(sizes, seeds, trajectory=trajectory), sizes, seeds)
    w.finalize()
    return path


def test_make_all_1d_sweep(tmp_path, capsys):
    grid = [(x, 0.158, 0.21) for x in (0.04, 0.05, 0.06, 0.07)]
    written = make_all(folder(tmp_path, grid), strict=True)
    names = sorted(p.name for p in written)
    assert names == ["errors.png", "per_finger_metrics.png", "success_vs_size.png", "trajectories.png"]
    for p in written:
        assert p.parent == tmp_path / "figures"
        check_png(p)


def test_make_all_grid_and_no_trajectories(tmp_path, capsys):
    grid = [(x, y, 0.21) for x in (0.05, 0.06, 0.07) for y in (0.12, 0.158)]
    written = make_all(folder(tmp_path, grid, n_seeds=8, trajectory=False), strict=True)
    names = sorted(p.name for p in written)
    assert names == ["errors.png", "per_finger_metrics.png", "success_map.png", "success_vs_size.png"]
    assert "skipping trajectories.png" in capsys.readouterr().err
    for p in written:
        check_png(p)


@pytest.mark.parametrize("grid", [[(0.06, 0.158, 0.21)],
                                  [(0.05, 0.1, 0.2), (0.06, 0.12, 0.21), (0.07, 0.158, 0.22)]])
def test_single_size_and_irregular_sizes(tmp_path, grid):
    rows = read_results(folder(tmp_path, grid, n_seeds=5, trajectory=False))
    (p,) = plot_success_vs_size(rows, tmp_path / "s.png", tmp_path / "m.png")
    check_png(p)
    assert not (tmp_path / "m.png").exists()


def test_success_is_plotted_against_a_shapes_parameters():
    """A cylinder study's rows: success against radius (and height), in mm; a box's against
    its sides; a mesh's against its scale, unitless."""
    from mjxgrasp.report.plots import _plot_axes, _size_stats

    r = np.repeat([0.025, 0.03, 0.025, 0.03], 3)
    h = np.repeat([0.12, 0.12, 0.2, 0.2], 3)
    rows = {"size_x": 2 * r, "size_y": 2 * r, "size_z": h, "radius": r, "height": h,
            "success": np.tile([True, True, False], 4)}
    cols, axes = _plot_axes(rows)
    assert cols == ["radius", "height"] and axes[0] == ("radius", 1000.0, "mm")
    unique, n, rate, low, high = _size_stats(rows, cols)
    np.testing.assert_allclose(unique, [[0.025, 0.12], [0.025, 0.2], [0.03, 0.12], [0.03, 0.2]])
    np.testing.assert_array_equal(n, 3)
    np.testing.assert_allclose(rate, 2 / 3)
    assert np.all(low < rate) and np.all(rate < high)
    assert _plot_axes({"size_x": r, "size_y": r, "size_z": h})[0] == ["size_x", "size_y", "size_z"]
    assert _plot_axes({"scale": r, "size_x": r})[1] == [("mesh scale", 1.0, "")]
