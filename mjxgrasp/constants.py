"""Names and fixed numbers shared by every module, whatever the hand (a hand's own names live
in its table: hands/dexhand.py, hands/fourfinger.py)."""
# the order of an object's extents and of every per-axis column (x = the grasp axis)
AXES = ("x", "y", "z")

OBJECT = "object"

# YCB 003 cracker box: full extents (x = grasp axis, y = width, z = height) in m, mass in kg.
CRACKER_BOX_SIZE = (0.060, 0.158, 0.210)
CRACKER_BOX_MASS = 0.411

# Supported full extent per axis, m (inputs outside raise ValueError).
SIZE_MIN = 0.01
SIZE_MAX = 0.30
