"""mjxgrasp: batched, statistically rigorous grasp evaluation for a five-finger hand in MJX.

    import mjxgrasp as mg
    scene = mg.load_scene()
    res = mg.evaluate_grasp(scene, sizes, seeds, mg.GraspConfig())
"""

import os as _os

# XLA:CPU's multi-threaded Eigen pool can wedge for good while a compiled vmapped rollout
# executes (every thread parked in a futex wait right after the compile; seen on 2-core machines,
# also reported for other vmapped JAX programs: PyAutoLabs/PyAutoFit#1528). Single-threaded Eigen
# avoids it and costs little here (the worlds' small matrices gain nothing from a pool). It only
# takes effect if set before JAX starts its CPU backend; an explicit setting is kept.
if "xla_cpu_multi_thread_eigen" not in _os.environ.get("XLA_FLAGS", ""):
    _os.environ["XLA_FLAGS"] = (_os.environ.get("XLA_FLAGS", "")
                                + " --xla_cpu_multi_thread_eigen=false").strip()

from mjxgrasp.checks import GraspValidity, validate_grasp
from mjxgrasp.config import GraspConfig
from mjxgrasp.constants import (
    CRACKER_BOX_MASS,
    CRACKER_BOX_SIZE,
    FINGER_JOINTS,
    FINGERS,
    SIZE_MAX,
    SIZE_MIN,
    TIP_SITES,
)
from mjxgrasp.evaluate import GraspResult, evaluate_grasp
from mjxgrasp.failures import FAILURE_CAUSES
from mjxgrasp.ik import IKResult, solve_ik
from mjxgrasp.quality import ferrari_canny
from mjxgrasp.scene import Scene, batch_models, load_scene
from mjxgrasp.wrench import FORCE_DIRECTIONS

__version__ = "0.1.0"

__all__ = [
    "CRACKER_BOX_MASS",
    "CRACKER_BOX_SIZE",
    "FAILURE_CAUSES",
    "FINGER_JOINTS",
    "FINGERS",
    "FORCE_DIRECTIONS",
    "GraspConfig",
    "GraspResult",
    "GraspValidity",
    "IKResult",
    "SIZE_MAX",
    "SIZE_MIN",
    "Scene",
    "TIP_SITES",
    "__version__",
    "batch_models",
    "evaluate_grasp",
    "ferrari_canny",
    "load_scene",
    "solve_ik",
    "validate_grasp",
]
