"""Which hand a name or a path means: the one resolver behind load_scene(hand=...) and every
command's --hand.

    resolve_hand("fourfinger")       # (FOURFINGER, models/scene_fourfinger.xml)
    resolve_hand("HAND.xml")         # (the table of HAND.hand.json beside it, HAND.scene.xml)
    resolve_hand("FILE.hand.json")   # (the table in it, the scene around the MJCF it names)

The shipped hands are known by name (HANDS: each its scene MJCF in models/ and its table); a
user's own hand by its MJCF or table file (docs/hands.md, hands/table_file.py).

The grasps-you-bring evaluator (evaluate_poses, python -m mjxgrasp.evaluate) takes a bare hand
MJCF; pose_hand_mjcf turns the names of POSE_HANDS into one:

    pose_hand_mjcf("shadow")         # mujoco-mjx's copy of Menagerie's Shadow Hand, checked
    pose_hand_mjcf("dexhand")        # models/hand.xml
    pose_hand_mjcf("my_hand.xml")    # the path, as given
"""

from __future__ import annotations

import os
import pathlib

from mjxgrasp.errors import SceneError
from mjxgrasp.hands.dexhand import DEXHAND
from mjxgrasp.hands.fourfinger import FOURFINGER
from mjxgrasp.hands.scene_file import models_file, scene_file
from mjxgrasp.hands.shadow import SHADOW, PackagedHand, packaged_mjcf
from mjxgrasp.hands.table import HandTable
from mjxgrasp.hands.table_file import load_table, table_path

HANDS = {"dexhand": ("scene.xml", DEXHAND), "fourfinger": ("scene_fourfinger.xml", FOURFINGER)}
# the shipped hands' own MJCFs (the hand alone, its wrist slides included), which their scenes
# include: what a floating-hand evaluation (evaluate_poses) loads
HAND_FILES = {"dexhand": "hand.xml", "fourfinger": "fourfinger_hand.xml"}
# the hands evaluate_poses knows by name: a file of models/, or another package's checked copy
POSE_HANDS: dict[str, str | PackagedHand] = {**HAND_FILES, "shadow": SHADOW}


def pose_hand_mjcf(hand: str | os.PathLike) -> str:
    """The bare hand MJCF (no root joint, position actuators) that evaluate_poses mounts for
    `hand`: a name of POSE_HANDS (a shipped hand's file in models/; "shadow": the Shadow Hand
    that mujoco-mjx ships, HandFileError if it is absent or not the checked copy), or any
    other path, returned as given (checked when the scene is built)."""
    if not isinstance(hand, (str, os.PathLike)):
        raise SceneError(f"hand must be a hand MJCF's path or one of {tuple(POSE_HANDS)}, got "
                         f"{type(hand).__name__}")
    known = POSE_HANDS.get(os.fspath(hand)) if isinstance(hand, str) else None
    if known is None:
        return os.fspath(hand)
    if isinstance(known, PackagedHand):
        return packaged_mjcf(known)
    return str(models_file(known))


def resolve_hand(hand: HandTable | str | os.PathLike | None = None
                 ) -> tuple[HandTable, pathlib.Path]:
    """(the HandTable, the scene MJCF to compile) of `hand`.

    hand: a shipped hand's name (HANDS; None: "dexhand"), whose scene is its file in models/; a
    user's hand file, its table (.json) or its MJCF with the table beside it (load_hand), or a
    HandTable read from a hand's own MJCF (hand_from_mjcf), whose scene is the hand with the
    project's table and object (scene_file: written beside the MJCF if missing or out of date);
    or any other HandTable, for the DexHand's scene file (load_scene's `path` names another).
    SceneError if it is none of these."""
    if hand is None:
        hand = "dexhand"
    if isinstance(hand, HandTable):
        return hand, (models_file("scene.xml") if hand.mjcf is None else scene_file(hand))
    if not isinstance(hand, (str, os.PathLike)):
        raise SceneError(f"hand must be a shipped hand's name {tuple(HANDS)}, a hand file's path "
                         f"or a mjxgrasp.hands.table.HandTable, got {type(hand).__name__}")
    if str(hand) in HANDS:
        file, table = HANDS[str(hand)]
        return table, models_file(file)
    table = load_hand(hand)
    return table, scene_file(table)


def load_hand(hand: str | os.PathLike) -> HandTable:
    """A user's hand from a path: a table file (.json), or a hand MJCF whose table lies beside
    it."""
    p = pathlib.Path(hand)
    if p.suffix == ".json":
        return load_table(p)
    if not p.is_file():
        raise SceneError(f"hand must be one of {tuple(HANDS)} (the shipped hands), a "
                         f"mjxgrasp.hands.table.HandTable, a hand table (.json) or a hand MJCF; "
                         f"there is no file at {str(p)!r}")
    t = table_path(p)
    if not t.is_file():
        raise SceneError(f"hand: {str(p)!r} has no table beside it ({t.name}); build it: "
                         f"python -m mjxgrasp.hand table {p} --tips SITE ... --palm BODY "
                         "--opposing FINGER (docs/hands.md)")
    return load_table(t, mjcf=p)


def hand_mjcf(hand: HandTable | str) -> pathlib.Path:
    """The MJCF of the hand alone (no table, no object; its wrist slides `hand.wrist` included)
    of a HandTable or a shipped hand's name: a user's hand's own file (HandTable.mjcf), a
    shipped hand's file in models/ (HAND_FILES). SceneError for a table of neither."""
    name = hand if isinstance(hand, str) else hand.name
    if not isinstance(hand, str) and hand.mjcf is not None:
        return pathlib.Path(hand.mjcf)
    if name not in HAND_FILES:
        raise SceneError(f"hand {name!r}: neither a shipped hand {tuple(HAND_FILES)} nor a "
                         "table read from a hand MJCF (HandTable.mjcf)")
    return models_file(HAND_FILES[name])
