"""The shipped hands by name: each its scene MJCF (in models/) and its table (model/hand.py).

    load_scene(hand="fourfinger")        # models/scene_fourfinger.xml with FOURFINGER
    python -m mjxgrasp.sweep --hand fourfinger --strategy opposition
"""

from mjxgrasp.config import GRASP_STRATEGIES
from mjxgrasp.model.dexhand import DEXHAND
from mjxgrasp.model.fourfinger import FOURFINGER

HANDS = {"dexhand": ("scene.xml", DEXHAND), "fourfinger": ("scene_fourfinger.xml", FOURFINGER)}


def add_hand_arguments(parser) -> None:
    """--hand and --strategy on an argparse parser (the render and crosscheck commands);
    hand_strategy(args) then gives the strategy to run."""
    parser.add_argument("--hand", default="dexhand", choices=tuple(HANDS),
                        help="the hand (mjxgrasp.model.hands; default dexhand)")
    parser.add_argument("--strategy", choices=GRASP_STRATEGIES, default=None,
                        help="grasp strategy (default: thumb_over, or the hand's only one)")


def hand_strategy(args) -> str:
    """The strategy of parsed --hand / --strategy: the one asked for, else the hand's default."""
    return args.strategy or HANDS[args.hand][1].default_strategy
