"""The scene around a user's hand: its MJCF has no table, object or lights of its own.

`scene_file` writes `<stem>.scene.xml` beside the hand's MJCF (so that the hand's own relative
asset paths keep working), which includes the hand and adds the project's object
(models/object.xml), table, light, camera, physics options (as models/scene.xml) and a `home`
keyframe: the wrist at HOME_WRIST, every finger joint at 0 clipped into its range, the object
resting on the table.
"""

from __future__ import annotations

import importlib.resources
import pathlib
import xml.etree.ElementTree as ET

import mujoco
import numpy as np

from mjxgrasp.errors import SceneError
from mjxgrasp.hands.mjcf import compile_hand
from mjxgrasp.hands.table import HandTable

SCENE_SUFFIX = ".scene.xml"
HOME_WRIST = (-0.08, 0.0, 0.35)  # m, the open hand high above the table (the planner moves it)


def models_file(name: str) -> pathlib.Path:
    """Path of a file of the embedded models/ (installed as mjxgrasp.models): the shipped
    hands' scenes and the parts of a user hand's scene."""
    try:
        return pathlib.Path(str(importlib.resources.files("mjxgrasp.models") / name))
    except ModuleNotFoundError:  # a source tree that was not pip-installed
        return pathlib.Path(__file__).resolve().parents[2] / "models" / name


def _element(tag: str, **attrs) -> ET.Element:
    return ET.Element(tag, {k: str(v) for k, v in attrs.items()})


def scene_xml(hand: HandTable, home: tuple[str, str] | None = None) -> str:
    """The text of the scene around hand.mjcf (its file name included from the same folder);
    home: the keyframe's qpos and ctrl strings (None: no keyframe yet)."""
    base = ET.parse(models_file("scene.xml")).getroot()
    root = _element("mujoco", model=f"mjxgrasp_scene_{hand.name}")
    root.append(_element("include", file=pathlib.Path(hand.mjcf).name))
    for tag in ("option", "visual", "asset"):
        root.append(base.find(tag))
    world = base.find("worldbody")
    for body in ET.parse(models_file("object.xml")).getroot().find("worldbody"):
        world.append(body)
    root.append(world)
    if home is not None:
        key = ET.SubElement(root, "keyframe")
        key.append(_element("key", name="home", qpos=home[0], ctrl=home[1]))
    ET.indent(root)
    return ("<!-- written by mjxgrasp (hands/scene_file.py): the project's table, object and "
            "lights around the hand; edit the hand, not this file -->\n"
            + ET.tostring(root, encoding="unicode") + "\n")


def _home(m: mujoco.MjModel, hand: HandTable) -> tuple[str, str]:
    """(qpos, ctrl) of the scene's `home` keyframe from the hand's own model `m`: the scene's
    qpos is the hand's, then the object's free joint (its body follows the included hand), its
    actuators the hand's."""
    qpos = m.qpos0.copy()
    for j in range(m.njnt):
        if m.jnt_type[j] in (mujoco.mjtJoint.mjJNT_HINGE, mujoco.mjtJoint.mjJNT_SLIDE):
            lo, hi = m.jnt_range[j] if m.jnt_limited[j] else (-np.inf, np.inf)
            qpos[m.jnt_qposadr[j]] = np.clip(0.0, lo, hi)
    for n, v in zip(hand.wrist, HOME_WRIST):
        qpos[m.jnt_qposadr[m.joint(n).id]] = v
    ctrl = np.zeros(m.nu)
    for a in range(m.nu):
        if m.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_JOINT:
            ctrl[a] = qpos[m.jnt_qposadr[m.actuator_trnid[a, 0]]]
    body = ET.parse(models_file("object.xml")).getroot().find("worldbody/body")
    obj = [float(v) for v in body.get("pos", "0 0 0").split()] + [1.0, 0.0, 0.0, 0.0]

    def fmt(v):
        return " ".join(f"{x:.9g}" for x in v)
    return fmt(np.r_[qpos, obj]), fmt(ctrl)


def scene_file(hand: HandTable) -> pathlib.Path:
    """The scene MJCF around hand.mjcf (HAND.scene.xml beside it), written if it is missing or
    out of date (the file is rewritten only when its text changes)."""
    if hand.mjcf is None:
        raise SceneError(f"hand {hand.name!r}: a shipped hand has its own scene file")
    mjcf = pathlib.Path(hand.mjcf)
    hm = compile_hand(mjcf)
    if hm.nkey:
        raise SceneError(f"hand: {mjcf.name} has keyframes of its own; remove them (the scene "
                         "adds its `home` keyframe, of the hand and the object)")
    out = mjcf.with_name(mjcf.stem + SCENE_SUFFIX)
    text = scene_xml(hand, _home(hm, hand))
    if not out.is_file() or out.read_text() != text:
        try:
            out.write_text(text)
        except OSError as e:
            raise SceneError(f"hand: cannot write the scene {str(out)!r} beside the hand: {e}"
                             ) from e
    return out
