"""Stand-ins for the physics where it is not what a test tests (the sweep's resume, refusal and
merge logic, the multi-process path): no compile, results that depend on (size, seed) only."""

import numpy as np

T_FAKE = 3  # trajectory steps of a fake rollout


def fake_evaluate(scene, sizes, seeds, cfg):
    """Stands in for study._evaluate (evaluate_grasp(...).to_numpy()): every value a function of
    its row's (size, seed) only, so any split of the pairs into batches, chunks or processes
    gives the same rows."""
    seeds = np.asarray(seeds)
    s = seeds.astype(np.float64)[:, None]
    x = np.asarray(sizes, dtype=np.float64)[:, :1]
    per_finger = x + 1e-3 * np.arange(5) + 1e-5 * s  # (B, 5)
    return {
        "success": seeds % 3 != 0, "ik_converged": seeds % 2 == 0, "ik_residual": 1e-6 * s[:, 0],
        "contact_count": (seeds % 7).astype(np.int32), "contact_spread": x[:, 0] * 0.5,
        "normal_sum_norm": 0.1 * s[:, 0], "grasp_valid": seeds % 2 == 1,
        "perturbation_passed": np.ones(len(seeds), bool), "max_displacement": 1e-4 * s[:, 0],
        "lift_passed": seeds % 3 != 0, "diverged": np.zeros(len(seeds), bool),
        "reach_success": per_finger < 1.0, "fingertip_error": per_finger,
        "fingertip_error_xyz": np.repeat(per_finger[:, :, None], 3, axis=2),
        "total_movement": 2 * per_finger, "movement_efficiency": 0.9 + 0 * per_finger,
        "trajectory": np.broadcast_to(per_finger[:, None, :, None], (len(seeds), T_FAKE, 5, 3)),
    }


# A smooth held-rate surface over the grasp parameters for the search's tests: a Gaussian bump
# of height 0.95 at SEARCH_OPTIMUM, widths a third of each parameter's range.
SEARCH_OPTIMUM = dict(depth_offset=0.015, lateral=-0.012, squeeze=0.02, overshoot=0.035,
                      clearance=0.01, approach=0.05, top_gap=0.04)


def held_probability(params) -> np.ndarray:
    """(n,) the fake's chance that a grasp with params rows (n, P) holds."""
    from mjxgrasp.grasp.params import BOUNDS, NAMES

    p = np.atleast_2d(np.asarray(params, np.float64))
    z = [(p[:, j] - SEARCH_OPTIMUM[n]) / ((BOUNDS[n][1] - BOUNDS[n][0]) / 3)
         for j, n in enumerate(NAMES)]
    return 0.95 * np.exp(-0.5 * np.sum(np.square(z), axis=0))


def fake_search_evaluate(scene, sizes, seeds, cfg, params):
    """Stands in for evaluate_grasp in a search: a rollout holds when its seed's uniform draw
    (a fixed function of the seed: common random numbers) lies below held_probability."""
    u = (np.asarray(seeds, np.uint64) * np.uint64(2654435761) % np.uint64(2**32)) / 2.0**32
    return dict(success=u < held_probability(params), force_margin=None)
