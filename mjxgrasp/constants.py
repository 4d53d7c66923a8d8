"""Names and fixed numbers shared by every module (order matters everywhere)."""

FINGERS = ("thumb", "index", "middle", "ring", "pinky")

FINGER_JOINTS = (
    "thumb_yaw", "thumb_roll", "thumb_pitch", "thumb_flexor", "thumb_dip",
    *(f"{f}_{j}" for f in FINGERS[1:] for j in ("yaw", "pitch", "flexor", "dip")),
)
# Slice of FINGER_JOINTS (and of q arrays of shape (..., 21)) belonging to each finger.
FINGER_JOINT_SLICES = {
    "thumb": slice(0, 5),
    "index": slice(5, 9),
    "middle": slice(9, 13),
    "ring": slice(13, 17),
    "pinky": slice(17, 21),
}
TIP_SITES = tuple(f"{f}_tip" for f in FINGERS)
WRIST_JOINTS = ("wrist_x", "wrist_y", "wrist_z")

OBJECT = "object"

# YCB 003 cracker box: full extents (x = grasp axis, y = width, z = height) in m, mass in kg.
CRACKER_BOX_SIZE = (0.060, 0.158, 0.210)
CRACKER_BOX_MASS = 0.411

# Supported full extent per axis, m (inputs outside raise ValueError).
SIZE_MIN = 0.01
SIZE_MAX = 0.30
