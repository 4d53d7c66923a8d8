"""The shipped hands by name: each its scene MJCF (in models/) and its table (model/hand.py).

    load_scene(hand="fourfinger")        # models/scene_fourfinger.xml with FOURFINGER
    python -m mjxgrasp.sweep --hand fourfinger --strategy opposition

A user's own hand is named by its MJCF or table file instead (docs/hands.md, custom_hand.py).
"""

import os
import pathlib

from mjxgrasp.config import GRASP_STRATEGIES
from mjxgrasp.model.custom_hand import load_hand
from mjxgrasp.model.dexhand import DEXHAND
from mjxgrasp.model.fourfinger import FOURFINGER

HANDS = {"dexhand": ("scene.xml", DEXHAND), "fourfinger": ("scene_fourfinger.xml", FOURFINGER)}


def hand_of(key: str | os.PathLike):
    """The HandTable of a shipped hand's name or of a user's hand file (custom_hand.load_hand):
    what --hand names."""
    return HANDS[key][1] if str(key) in HANDS else load_hand(key, tuple(HANDS))


def hand_arg(text: str) -> str:
    """--hand's value: a shipped hand's name, or a hand MJCF / table file as an absolute path
    (ValueError if it is neither)."""
    if text in HANDS:
        return text
    if not pathlib.Path(text).is_file():
        raise ValueError(f"{text!r} is neither a shipped hand ({', '.join(HANDS)}) nor a file")
    return str(pathlib.Path(text).resolve())


def judged_config(cfg, hand):
    """cfg for a hand of fewer fingers than cfg.min_contacts: min_contacts its finger count and
    force-weighted normals (a two-against-one grasp's three unit normals sum to one, so the
    paper's four-contact, unit-normal check could never pass it); else cfg as it is."""
    if hand.n_fingers >= cfg.min_contacts:
        return cfg
    return cfg.replace(min_contacts=hand.n_fingers, normal_weighting="force")


def _hand_type(text: str) -> str:
    import argparse  # noqa: PLC0415

    try:
        return hand_arg(text)
    except ValueError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def add_hand_arguments(parser) -> None:
    """--hand and --strategy on an argparse parser, their one definition (every command's
    scene options: mjxgrasp.model.options.add_scene_options); hand_config(args, ...) or
    options.config_from_args(args, ...) then gives the config to run."""
    parser.add_argument("--hand", default="dexhand", type=_hand_type,
                        metavar="{" + ",".join(HANDS) + ",PATH}",
                        help="the hand (mjxgrasp.model.hands: dexhand, the default, the paper's "
                             "five-finger DexHand v2 layout; fourfinger, a thumb and three "
                             "fingers in the Allegro / LEAP layout, opposition grasp only; or "
                             "your own hand's MJCF or table JSON, from python -m mjxgrasp.hand "
                             "table: docs/hands.md)")
    parser.add_argument("--strategy", choices=GRASP_STRATEGIES, default=None,
                        help="grasp strategy (GraspConfig.grasp_strategy): thumb_over (the thumb "
                             "over the top) or opposition (the hand tilted over the box, thumb "
                             "against the fingers at one height: force closure). Default: "
                             "thumb_over (the sweep: its preset's, opposition for --preset "
                             "shapes) where the hand has it, else the hand's only one")


def hand_strategy(args) -> str:
    """The strategy of parsed --hand / --strategy: the one asked for, else the hand's default."""
    return args.strategy or hand_of(args.hand).default_strategy


def hand_config(args, **fields):
    """The GraspConfig of parsed --hand / --strategy (add_hand_arguments) and `fields`, judged as
    the sweep judges that hand (judged_config): the strategy asked for, else the hand's default.
    ConfigError (a ValueError) names a field out of its range."""
    from mjxgrasp.config import GraspConfig  # noqa: PLC0415

    cfg = GraspConfig(grasp_strategy=hand_strategy(args), **fields)
    return judged_config(cfg, hand_of(args.hand))
