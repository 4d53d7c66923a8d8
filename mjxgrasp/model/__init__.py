"""The model: the scene (a hand of mjxgrasp.hands, table, object), object shapes, physics
profiles, size specs and the command lines' shared options. Imports the hands and the base
modules (errors, config, constants)."""
