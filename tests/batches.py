"""The recorded batches that several test modules share (conftest.py's `batches` fixture).

An 8-world execution of the default rollout costs about 30 s on a 2-core CPU, and the force test
twice that again, so the tests of evaluate, crosscheck, render and warp read these few batches
(computed once per pytest worker, on first use) instead of simulating their own. All use the
default GraspConfig but for what the name says; the mixed and heavy batches are recorded
(evaluate.record_rollouts; the force test on where the config has it) so that the C replay can
use them.
"""

import numpy as np

import mjxgrasp as mg

NOMINAL = np.array(mg.CRACKER_BOX_SIZE)
THICK = np.array([0.25, 0.158, 0.21])  # far wider than the thumb can span: an "ik" failure
QUICK = np.array([0.07, 0.158, 0.21])  # the quick start's box: its IK misses 1e-5 m, it holds
NARROW = NOMINAL * [0.8, 1, 1]
SHORT = NOMINAL * [1, 0.8, 0.9]

# (size, seed) rows. The NOMINAL rows repeat seeds of "nominal" from both of its chunks of 8, in
# another company and order; NARROW and SHORT hold with other +z force margins than NOMINAL.
MIXED = [(NOMINAL, 5), (THICK, 1), (QUICK, 0), (NARROW, 2), (NOMINAL, 12), (THICK, 3),
         (SHORT, 4), (QUICK, 1)]
HEAVY_KG = 20.0  # the nominal box at this mass slips out of the hand during the lift


def spec(name: str):
    """(sizes (B, 3), seeds (B,), GraspConfig, recorded) of a shared batch."""
    if name == "nominal":  # 16 seeds of the cracker box: one call, two CPU chunks of 8
        return np.tile(NOMINAL, (16, 1)), np.arange(16), mg.GraspConfig(), False
    if name == "mixed":  # without the force test (it would double the execution)
        return (np.array([s for s, _ in MIXED]), np.array([k for _, k in MIXED]),
                mg.GraspConfig(record_trajectory=True, force_test=False), True)
    if name == "heavy":
        return np.tile(NOMINAL, (8, 1)), np.arange(8), mg.GraspConfig(object_mass=HEAVY_KG), True
    raise KeyError(name)


def compute(name: str) -> dict:
    """dict(sizes, seeds, cfg, res {GraspResult field: numpy}, rec (recorded) or None)."""
    from mjxgrasp.batch.evaluate import record_rollouts

    sizes, seeds, cfg, recorded = spec(name)
    scene = mg.load_scene()
    if recorded:
        res, rec = record_rollouts(scene, sizes, seeds, cfg, force_test=cfg.force_test)
    else:
        res, rec = mg.evaluate_grasp(scene, sizes, seeds, cfg), None
    return dict(sizes=sizes, seeds=seeds, cfg=cfg, res=res.to_numpy(), rec=rec)
