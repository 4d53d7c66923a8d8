"""The model: the scene (hand, table, object), object shapes, physics profiles, finger kinematics,
size specs. Imports only the base modules (errors, config, constants)."""
