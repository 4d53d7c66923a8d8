"""The errors mjxgrasp raises where a caller may want to catch one kind (after mink's
exceptions.py). Each is a ValueError, so code that catches ValueError keeps working.

    try:
        mg.evaluate_grasp(scene, sizes, seeds, cfg)
    except mg.errors.InputError as e:   # a size, seed or target out of range
        ...
"""


class MjxgraspError(ValueError):
    """Base of every error below."""


class ConfigError(MjxgraspError):
    """A GraspConfig field (or a named profile or strategy) out of its range or choices."""


class InputError(MjxgraspError):
    """An argument of a call (object sizes, seeds, IK targets) of the wrong shape or range."""


class SceneError(MjxgraspError):
    """A scene MJCF without what mjxgrasp needs (names, actuators, a free box object, finger
    chains), or a scene that does not fit the call (a strategy's mount)."""


class ResumeError(MjxgraspError):
    """A results folder that cannot be resumed or merged: other settings, missing rollouts."""


class BackendError(MjxgraspError):
    """A backend that cannot run here (impl="warp" without warp-lang)."""


class HandFileError(SceneError):
    """A hand known by name whose MJCF is absent here, or not the copy mjxgrasp was checked
    with (another checksum, other joints)."""
