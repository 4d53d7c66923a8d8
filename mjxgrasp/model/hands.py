"""The shipped hands by name: each its scene MJCF (in models/) and its table (model/hand.py).

    load_scene(hand="fourfinger")        # models/scene_fourfinger.xml with FOURFINGER
    python -m mjxgrasp.sweep --hand fourfinger --strategy opposition
"""

from mjxgrasp.model.dexhand import DEXHAND
from mjxgrasp.model.fourfinger import FOURFINGER

HANDS = {"dexhand": ("scene.xml", DEXHAND), "fourfinger": ("scene_fourfinger.xml", FOURFINGER)}
