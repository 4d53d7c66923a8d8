"""mjxgrasp: batched, statistically rigorous grasp evaluation for a five-finger hand in MJX.

    import mjxgrasp as mg
    scene = mg.load_scene()
    res = mg.evaluate_grasp(scene, sizes, seeds, mg.GraspConfig())
"""

# The one change importing mjxgrasp makes to JAX's state (docs/import_effects.md): on
# jaxlib < 0.11, JAX's CPU lowerings of cholesky / triangular_solve / lu, whose LAPACK kernels can
# hang XLA:CPU for good (mjxgrasp/_cpu_linalg.py). Done before anything here is compiled;
# MJXGRASP_CPU_LAPACK=1 skips it. No environment variable is written.
from mjxgrasp import _cpu_linalg

_cpu_linalg.apply()

from mjxgrasp import errors
from mjxgrasp.batch.evaluate import evaluate_grasp
from mjxgrasp.batch.poses import PoseResult, evaluate_poses
from mjxgrasp.batch.result import GraspResult
from mjxgrasp.config import GraspConfig
from mjxgrasp.constants import CRACKER_BOX_MASS, CRACKER_BOX_SIZE, SIZE_MAX, SIZE_MIN
from mjxgrasp.grasp.ik import IKResult, solve_ik
from mjxgrasp.grasp.files import read_grasps
from mjxgrasp.grasp.params import GraspParams
from mjxgrasp.grasp.poses import GraspSet
from mjxgrasp.hands.dexhand import FINGERS  # the default hand's finger order
from mjxgrasp.hands.mjcf import hand_from_mjcf
from mjxgrasp.metrics.checks import GraspValidity, validate_grasp
from mjxgrasp.metrics.failures import DEFAULT_CHECKS, FAILURE_CAUSES, Check, register_check
from mjxgrasp.metrics.quality import ferrari_canny
from mjxgrasp.metrics.wrench import FORCE_DIRECTIONS
from mjxgrasp.model.scene import Scene, batch_models, load_scene
from mjxgrasp.pose_config import PoseConfig
from mjxgrasp.study.search import SearchResult, search_grasp

__version__ = "0.1.0"

__all__ = [
    "CRACKER_BOX_MASS",
    "CRACKER_BOX_SIZE",
    "FAILURE_CAUSES",
    "DEFAULT_CHECKS",
    "Check",
    "register_check",
    "FINGERS",
    "FORCE_DIRECTIONS",
    "GraspConfig",
    "GraspParams",
    "GraspResult",
    "GraspSet",
    "GraspValidity",
    "IKResult",
    "PoseConfig",
    "PoseResult",
    "SIZE_MAX",
    "SIZE_MIN",
    "Scene",
    "SearchResult",
    "__version__",
    "batch_models",
    "errors",
    "evaluate_grasp",
    "evaluate_poses",
    "ferrari_canny",
    "hand_from_mjcf",
    "load_scene",
    "read_grasps",
    "search_grasp",
    "solve_ik",
    "validate_grasp",
]
