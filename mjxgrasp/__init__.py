"""mjxgrasp: batched, statistically rigorous grasp evaluation for a five-finger hand in MJX."""

from mjxgrasp.config import GraspConfig
from mjxgrasp.constants import CRACKER_BOX_MASS, CRACKER_BOX_SIZE, FINGER_JOINTS, FINGERS, TIP_SITES

__version__ = "0.1.0"

__all__ = [
    "CRACKER_BOX_MASS",
    "CRACKER_BOX_SIZE",
    "FINGER_JOINTS",
    "FINGERS",
    "GraspConfig",
    "TIP_SITES",
    "__version__",
]
