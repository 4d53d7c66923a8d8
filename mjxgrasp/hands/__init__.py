"""The hands: what a hand is to mjxgrasp and where each one comes from (MuJoCo C only: no JAX).

table.py: HandTable and OppositionTable, a hand as a value. resolve.py: resolve_hand, the one
resolver of a shipped hand's name, a hand MJCF or a table file -> (the table, the scene MJCF).
dexhand.py, fourfinger.py: the shipped hands' numbers. mjcf.py: hand_from_mjcf, a table read
from a hand's own MJCF. table_file.py: a user's table as JSON. scene_file.py: the scene around a
user's hand. layout.py: where a table's names are in a compiled scene. opposition.py: the
opposition grasp's mount (tilt, depth) and its table's kinematics search.
Imports only the base modules (errors); the model (model/scene.py) builds the scene on it.
"""
