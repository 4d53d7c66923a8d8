"""The DexHand v2 layout of models/hand.xml: its table (hands/table.py), every number of it in one
place (as MuJoCo Playground's leap_hand_constants.py)."""

from mjxgrasp.hands.table import HandTable, OppositionTable

FINGERS = ("thumb", "index", "middle", "ring", "pinky")  # mjxgrasp.FINGERS
FINGER_JOINTS = (
    "thumb_yaw", "thumb_roll", "thumb_pitch", "thumb_flexor", "thumb_dip",
    *(f"{f}_{j}" for f in FINGERS[1:] for j in ("yaw", "pitch", "flexor", "dip")),
)
TIP_SITES = tuple(f"{f}_tip" for f in FINGERS)
WRIST_JOINTS = ("wrist_x", "wrist_y", "wrist_z")

FINGER_OPEN = (0.0, 0.0, 0.1, 0.1)  # yaw, pitch, flexor, dip of each finger before closing, rad
# Thumb start: curled over the top and down beyond the far face. It is the collision-free
# pre-grasp pose of the cracker box (found offline with a penetration penalty), so that the
# local IK stays in the family of solutions whose inner phalanges clear the top edge.
THUMB_OPEN = (-0.141, 0.252, 0.106, 0.355, 0.797)  # rad
# Depths of the thumb's target below the top tried in this order by the rollout; the first
# whose IK converges is used (thinner boxes need the thumb deeper, wider ones shallower).
THUMB_DEPTHS = (0.03, 0.04, 0.05, 0.035)

# Per box thickness w (m): the box centre's x and the contacts' z relative to the wrist (m) and
# the IK start (thumb yaw, roll, pitch, flexor, dip; each finger's yaw, pitch, flexor, dip; rad):
# experiments/opposition_table.py.
_THUMB = ((0, 0, 0.262, 0.393, 0.524), (0, 0, 0.393, 0.131, 0.524), (0, 0, 0.262, 0.262, 0.524),
          (0, 0, 0.131, 0.262, 0.524), (0, 0, 0.262, 0.131, 0.524), (0, 0, 0.131, 0.131, 0.524),
          (0, 0, 0.131, 0.262, 0.524))
_FINGER = ((0, 0.818, 0.524, 0.524), (0, 0.655, 0.524, 0.524), (0, 0.655, 0.524, 0.524),
           (0, 0.655, 0.524, 0.524), (0, 0.491, 0.524, 0.524), (0, 0.491, 0.524, 0.524),
           (0, 0.327, 0.524, 0.524))
OPPOSITION = OppositionTable(
    w=(0.03, 0.04, 0.05, 0.06, 0.07, 0.08, 0.09),
    x=(-0.0022, -0.0088, -0.0054, 0.0013, -0.0086, -0.0019, -0.0118),
    z=(-0.1528, -0.1553, -0.1551, -0.1556, -0.1567, -0.1563, -0.1556),
    pose=(_THUMB, _FINGER, _FINGER, _FINGER, _FINGER),
)

DEXHAND = HandTable(
    name="dexhand",
    fingers=FINGERS,
    joints=(FINGER_JOINTS[:5], *(FINGER_JOINTS[5 + 4 * k:9 + 4 * k] for k in range(4))),
    tips=TIP_SITES,
    roots=tuple(f"{f}_base" for f in FINGERS),
    palm="palm",
    wrist=WRIST_JOINTS,
    opposing="thumb",
    pivots=tuple(f"{f}_pitch" for f in FINGERS),
    open_pose=(THUMB_OPEN, *(FINGER_OPEN,) * 4),
    thumb_depths=THUMB_DEPTHS,
    opposition=OPPOSITION,
)
