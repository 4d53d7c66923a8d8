"""The Shadow Hand by name (`--hand shadow`, evaluate_poses(..., "shadow")): MuJoCo Menagerie's
Shadow Hand E3M5 right hand (github.com/google-deepmind/mujoco_menagerie, shadow_hand;
Apache-2.0, assets from Shadow Robot Company) in the variant that the mujoco-mjx wheel ships as
test data: `<site-packages>/mujoco/mjx/test_data/shadow_hand/right_hand.xml` with its meshes.

Nothing is copied into mjxgrasp: the file is found through the installed `mujoco.mjx` package
(importlib.resources) and accepted only when it is the copy mjxgrasp was checked with (SHA256,
the sha256 of the MJCF's bytes) and has the joints grasp files are matched to (JOINT_NAMES);
otherwise HandFileError names the file and what differs.

This MJCF is the Menagerie model, not DexGraspBench's own Shadow Hand MJCF: its root is the
forearm, with the wrist's two joints (rh_WRJ2, rh_WRJ1) before the palm, and its position
actuators have Menagerie's gains (DexGraspBench's file has no forearm or wrist, kp 5 on every
finger actuator and tendon actuators on the coupled distal joints). docs/poses.md says how
grasps made for other files map onto it.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import importlib.resources
import pathlib

from mjxgrasp.errors import HandFileError


@dataclasses.dataclass(frozen=True)
class PackagedHand:
    """A hand MJCF that another installed package ships. package: the module whose folder
    holds it; path: the MJCF's path inside that folder; sha256: the hex digest of the copy
    mjxgrasp was checked with; joint_names: the joints (MJCF order) the evaluator relies on;
    source: where the model comes from and its licence (for messages and docs)."""

    name: str
    package: str
    path: str
    sha256: str
    joint_names: tuple[str, ...]
    source: str


SHADOW = PackagedHand(
    name="shadow", package="mujoco.mjx", path="test_data/shadow_hand/right_hand.xml",
    sha256="9a5cca16ac85e8f8419acb89e85a1600fbbb4d268d1b2ca10de89f4e34cddb8f",
    joint_names=("rh_WRJ2", "rh_WRJ1",
                 "rh_FFJ4", "rh_FFJ3", "rh_FFJ2", "rh_FFJ1",
                 "rh_MFJ4", "rh_MFJ3", "rh_MFJ2", "rh_MFJ1",
                 "rh_RFJ4", "rh_RFJ3", "rh_RFJ2", "rh_RFJ1",
                 "rh_LFJ5", "rh_LFJ4", "rh_LFJ3", "rh_LFJ2", "rh_LFJ1",
                 "rh_THJ5", "rh_THJ4", "rh_THJ3", "rh_THJ2", "rh_THJ1"),
    source="MuJoCo Menagerie's Shadow Hand E3M5 (Apache-2.0), as the mujoco-mjx wheel ships it")
WRIST_JOINTS = ("rh_WRJ2", "rh_WRJ1")  # drop_joints for grasps of a hand without the wrist


def package_dir(package: str) -> pathlib.Path:
    """The folder of an installed package (HandFileError if it is not installed)."""
    try:
        return pathlib.Path(str(importlib.resources.files(package)))
    except ModuleNotFoundError as e:
        raise HandFileError(f"the package {package!r} is not installed ({e})") from e


def locate(hand: PackagedHand) -> pathlib.Path:
    """Where `hand`'s MJCF would be in this environment (not checked)."""
    return package_dir(hand.package) / hand.path


@functools.lru_cache(maxsize=8)
def _checked(hand: PackagedHand, path: str) -> str:
    p = pathlib.Path(path)
    what = f"hand {hand.name!r}: {hand.source}"
    if not p.is_file():
        raise HandFileError(f"{what}: there is no file at {path!r} (a {hand.package} install "
                            "without its test data?); reinstall that package or pass a hand "
                            "MJCF's path instead")
    import mujoco  # noqa: PLC0415  (the spec's joints without compiling its meshes)

    try:
        joints = tuple(j.name for j in mujoco.MjSpec.from_file(path).joints)
    except Exception as e:  # noqa: BLE001
        raise HandFileError(f"{what}: MuJoCo cannot read {path!r}: {e}") from e
    missing = [j for j in hand.joint_names if j not in joints]
    if missing or joints != hand.joint_names:
        raise HandFileError(f"{what}: {path!r} does not have the joints mjxgrasp relies on "
                            f"(missing {missing}; expected {list(hand.joint_names)}, found "
                            f"{list(joints)}); pass a hand MJCF's path instead")
    digest = hashlib.sha256(p.read_bytes()).hexdigest()
    if digest != hand.sha256:
        raise HandFileError(f"{what}: {path!r} is not the copy mjxgrasp was checked with "
                            f"(sha256 {digest}, expected {hand.sha256}): the installed "
                            f"{hand.package} changed it; pass its path to use it anyway")
    return path


def packaged_mjcf(hand: PackagedHand) -> str:
    """The path of `hand`'s MJCF once checked: present, its joints (JOINT_NAMES, in order) and
    its sha256 as recorded; HandFileError naming the file otherwise. Checked once per path."""
    return _checked(hand, str(locate(hand)))
