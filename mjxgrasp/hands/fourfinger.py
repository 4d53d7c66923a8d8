"""The four-finger hand of models/fourfinger_hand.xml (an Allegro / LEAP layout: a thumb and
three fingers of four joints): its table (hands/table.py), every number of it in one place."""

from mjxgrasp.hands.table import HandTable, OppositionTable

FINGERS = ("thumb", "index", "middle", "ring")
JOINTS = tuple(tuple(f"{f}_{j}" for j in ("yaw", "pitch", "flexor", "dip")) for f in FINGERS)

# Per object thickness w (m): the object centre's x and the contacts' z relative to the wrist
# (m) and the IK start of every finger (yaw, pitch, flexor, dip; rad), from
# `python experiments/opposition_table.py --hand fourfinger` (the palm tilted 45 deg).
_THUMB = ((0, 0.162, 0.162, 0.65), (0, 0, 0.325, 0.488), (0, 0, 0.162, 0.488),
          (0, 0.162, 0.325, 0.65), (0, 0, 0.488, 0.488), (0, 0, 0.325, 0.488),
          (0, 0, 0.162, 0.488), (0, 0, 0.162, 0.488))
_FINGER = ((0, 0.6, 1.0, 1.0), (0, 0.6, 1.0, 1.0), (0, 0.6, 1.0, 1.0), (0, 0, 1.2, 1.2),
           (0, 0, 1.2, 1.2), (0, 0, 1.2, 1.2), (0, 0, 1.2, 1.2), (0, 0, 1.0, 1.4))
OPPOSITION = OppositionTable(
    w=(0.03, 0.04, 0.05, 0.06, 0.07, 0.08, 0.09, 0.10),
    x=(0.0073, 0.0128, 0.0179, -0.0175, -0.0121, -0.0072, -0.0021, -0.0058),
    z=(-0.1536, -0.1533, -0.1539, -0.1509, -0.151, -0.1533, -0.1539, -0.1539),
    pose=(_THUMB, _FINGER, _FINGER, _FINGER),
)

FOURFINGER = HandTable(
    name="fourfinger",
    fingers=FINGERS,
    joints=JOINTS,
    tips=tuple(f"{f}_tip" for f in FINGERS),
    roots=tuple(f"{f}_base" for f in FINGERS),
    palm="palm",
    wrist=("wrist_x", "wrist_y", "wrist_z"),
    opposing="thumb",
    pivots=tuple(f"{f}_pitch" for f in FINGERS),
    open_pose=None,  # no "thumb_over" grasp: its thumb is not built to reach over an object
    thumb_depths=(),
    opposition=OPPOSITION,
)
