"""mjxgrasp: batched, statistically rigorous grasp evaluation for a five-finger hand in MJX.

    import mjxgrasp as mg
    scene = mg.load_scene()
    res = mg.evaluate_grasp(scene, sizes, seeds, mg.GraspConfig())
"""

import os as _os

# XLA:CPU hangs for good when jaxlib 0.10's LAPACK kernels re-enter its intra-op thread pool
# (mjxgrasp/_cpu_linalg.py): lower CPU linear algebra without them.
from mjxgrasp import _cpu_linalg  # noqa: E402, F401  (before anything is compiled)

# Single-threaded Eigen on XLA:CPU as well: another project traced a hang of the same kind (a
# kernel fanning out into the pool it runs on) and measured this flag removing it
# (PyAutoLabs/PyAutoFit#1528); it costs nothing measurable here. It only takes effect if set
# before JAX parses its flags; an explicit setting is kept.
if "xla_cpu_multi_thread_eigen" not in _os.environ.get("XLA_FLAGS", ""):
    _os.environ["XLA_FLAGS"] = (_os.environ.get("XLA_FLAGS", "")
                                + " --xla_cpu_multi_thread_eigen=false").strip()

from mjxgrasp import errors
from mjxgrasp.batch.evaluate import evaluate_grasp
from mjxgrasp.batch.result import GraspResult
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
from mjxgrasp.grasp.ik import IKResult, solve_ik
from mjxgrasp.metrics.checks import GraspValidity, validate_grasp
from mjxgrasp.metrics.failures import DEFAULT_CHECKS, FAILURE_CAUSES, Check, register_check
from mjxgrasp.metrics.quality import ferrari_canny
from mjxgrasp.metrics.wrench import FORCE_DIRECTIONS
from mjxgrasp.model.scene import Scene, batch_models, load_scene

__version__ = "0.1.0"

__all__ = [
    "CRACKER_BOX_MASS",
    "CRACKER_BOX_SIZE",
    "FAILURE_CAUSES",
    "DEFAULT_CHECKS",
    "Check",
    "register_check",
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
    "errors",
    "evaluate_grasp",
    "ferrari_canny",
    "load_scene",
    "solve_ik",
    "validate_grasp",
]
