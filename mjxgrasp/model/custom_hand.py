"""A user's own hand: its table as a JSON file, and a scene built around its MJCF.

    mjxgrasp.hand table HAND.xml --tips ... --palm ... --opposing ...   # writes HAND.hand.json
    load_scene(hand="HAND.xml")        # reads HAND.hand.json beside it (or hand="FILE.json")

The table file holds the HandTable (model/hand.py) with its opposition table, the MJCF's path
(relative to the JSON where it can be) and the MJCF's SHA-256: a hand file changed since its
table was built is refused until the table is built again.

The scene: the hand MJCF has no table, object or lights of its own. `scene_file` writes
`<stem>.scene.xml` beside it (so that the hand's own relative asset paths keep working), which
includes the hand and adds the project's object (models/object.xml), table, light, camera,
physics options (as models/scene.xml) and a `home` keyframe: the wrist at HOME_WRIST, every
finger joint at 0 clipped into its range, the object resting on the table.
"""

from __future__ import annotations

import importlib.resources
import json
import os
import pathlib
import xml.etree.ElementTree as ET

import mujoco
import numpy as np

from mjxgrasp.errors import SceneError
from mjxgrasp.model.hand import HandTable, OppositionTable
from mjxgrasp.model.hand_mjcf import compile_hand, file_sha256, hand_from_mjcf

FORMAT = "mjxgrasp hand table 1"
SUFFIX = ".hand.json"  # the table beside HAND.xml: HAND.hand.json
SCENE_SUFFIX = ".scene.xml"
HOME_WRIST = (-0.08, 0.0, 0.35)  # m, the open hand high above the table (the planner moves it)


def _models_file(name: str) -> pathlib.Path:
    try:
        return pathlib.Path(str(importlib.resources.files("mjxgrasp.models") / name))
    except ModuleNotFoundError:  # a source tree that was not pip-installed
        return pathlib.Path(__file__).resolve().parents[2] / "models" / name


def table_path(mjcf: str | pathlib.Path) -> pathlib.Path:
    """Where a hand MJCF's table lives by default: HAND.hand.json beside HAND.xml."""
    p = pathlib.Path(mjcf)
    return p.with_name(p.stem + SUFFIX)


def save_table(hand: HandTable, out: str | pathlib.Path | None = None,
               search: dict | None = None) -> pathlib.Path:
    """Write `hand` (read by hand_from_mjcf: hand.mjcf set) as a table file at `out` (default
    table_path(hand.mjcf)); `search` is a record of how its opposition table was found."""
    if hand.mjcf is None:
        raise SceneError(f"hand {hand.name!r} is a shipped hand; only a hand read from its own "
                         "MJCF (hand_from_mjcf) is saved as a table file")
    out = table_path(hand.mjcf) if out is None else pathlib.Path(out)
    mjcf = pathlib.Path(hand.mjcf)
    try:
        rel = os.path.relpath(mjcf, out.resolve().parent)
    except ValueError:  # another drive
        rel = str(mjcf)
    t = hand.opposition
    rec = dict(
        format=FORMAT, mjcf=rel, mjcf_sha256=file_sha256(mjcf),
        hand=dict(name=hand.name, fingers=list(hand.fingers), tips=list(hand.tips),
                  palm=hand.palm, wrist=list(hand.wrist), opposing=hand.opposing,
                  pivots=list(hand.pivots), joints=[list(j) for j in hand.joints],
                  roots=list(hand.roots)),
        opposition=None if t is None else dict(
            w=list(t.w), x=list(t.x), z=list(t.z), pose=[[list(r) for r in rows]
                                                         for rows in t.pose]),
        search=search)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(rec, indent=1) + "\n")
    return out


def rebuild_command(mjcf: str | os.PathLike, hand: dict) -> str:
    """The command that builds a table for `mjcf` with the settings of a table record's hand."""
    tips = " ".join(f"{f}={t}" for f, t in zip(hand["fingers"], hand["tips"]))
    return (f"python -m mjxgrasp.hand table {mjcf} --tips {tips} --palm {hand['palm']} "
            f"--opposing {hand['opposing']} --wrist {' '.join(hand['wrist'])}")


def load_table(path: str | pathlib.Path, mjcf: str | os.PathLike | None = None) -> HandTable:
    """The HandTable of a table file (save_table), checked against its MJCF as it is now.

    mjcf: the hand MJCF the caller asked for (the table was found beside it); the table is used
    only if it was built from that very file (same resolved path, same SHA-256), so that a table
    copied along with a renamed or edited copy of a hand never runs the original."""
    path = pathlib.Path(path).resolve()
    try:
        rec = json.loads(path.read_text())
    except (OSError, ValueError) as e:
        raise SceneError(f"hand: cannot read the hand table {str(path)!r}: {e}") from e
    if not isinstance(rec, dict) or rec.get("format") != FORMAT:
        raise SceneError(f"hand: {str(path)!r} is not an mjxgrasp hand table (format {FORMAT!r})")
    missing = [k for k in ("mjcf", "mjcf_sha256", "hand") if k not in rec]
    if missing:
        raise SceneError(f"hand: the table {str(path)!r} lacks {missing}; build it again")
    h, t = rec["hand"], rec.get("opposition")
    own = (path.parent / rec["mjcf"]).resolve()
    if mjcf is not None and pathlib.Path(mjcf).resolve() != own:
        asked = pathlib.Path(mjcf)
        raise SceneError(f"hand: the table {str(path)!r} belongs to {str(own)!r}, not to "
                         f"{str(asked.resolve())!r} (a table copied with its hand still names "
                         f"the original); build the table of {asked.name}: "
                         f"{rebuild_command(asked, h)}")
    mjcf = own
    if not mjcf.is_file():
        raise SceneError(f"hand: the table {str(path)!r} is of {str(mjcf)!r}, which is missing")
    if file_sha256(mjcf) != rec["mjcf_sha256"]:
        raise SceneError(f"hand: {str(mjcf)!r} changed since its table {str(path)!r} was built; "
                         f"build it again: {rebuild_command(mjcf, h)}")
    opp = None if t is None else OppositionTable(
        w=tuple(t["w"]), x=tuple(t["x"]), z=tuple(t["z"]),
        pose=tuple(tuple(tuple(r) for r in rows) for rows in t["pose"]))
    hand = hand_from_mjcf(mjcf, tips=dict(zip(h["fingers"], h["tips"])), palm=h["palm"],
                          opposing=h["opposing"], wrist=h["wrist"], name=h["name"],
                          pivots=h["pivots"], opposition=opp)
    if [list(j) for j in hand.joints] != h["joints"]:
        raise SceneError(f"hand: the joints of {str(mjcf)!r} are not those of its table "
                         f"{str(path)!r}; build the table again")
    return HandTable(**{**_fields(hand), "source": str(path)})


def _fields(hand: HandTable) -> dict:
    return {f: getattr(hand, f) for f in HandTable.__dataclass_fields__}


def load_hand(hand: str | os.PathLike, shipped: tuple[str, ...] = ()) -> HandTable:
    """A hand from a path: a table file (.json), or a hand MJCF whose table lies beside it
    (shipped: the shipped hands' names, for the message where there is no such file)."""
    p = pathlib.Path(hand)
    if p.suffix == ".json":
        return load_table(p)
    if not p.is_file():
        raise SceneError(f"hand must be one of {shipped} (the shipped hands), a "
                         f"model.hand.HandTable, a hand table (.json) or a hand MJCF; there is "
                         f"no file at {str(p)!r}")
    t = table_path(p)
    if not t.is_file():
        raise SceneError(f"hand: {str(p)!r} has no table beside it ({t.name}); build it: "
                         f"python -m mjxgrasp.hand table {p} --tips SITE ... --palm BODY "
                         "--opposing FINGER (docs/hands.md)")
    return load_table(t, mjcf=p)


def _element(tag: str, **attrs) -> ET.Element:
    return ET.Element(tag, {k: str(v) for k, v in attrs.items()})


def scene_xml(hand: HandTable, home: tuple[str, str] | None = None) -> str:
    """The text of the scene around hand.mjcf (its file name included from the same folder);
    home: the keyframe's qpos and ctrl strings (None: no keyframe yet)."""
    base = ET.parse(_models_file("scene.xml")).getroot()
    root = _element("mujoco", model=f"mjxgrasp_scene_{hand.name}")
    root.append(_element("include", file=pathlib.Path(hand.mjcf).name))
    for tag in ("option", "visual", "asset"):
        root.append(base.find(tag))
    world = base.find("worldbody")
    for body in ET.parse(_models_file("object.xml")).getroot().find("worldbody"):
        world.append(body)
    root.append(world)
    if home is not None:
        key = ET.SubElement(root, "keyframe")
        key.append(_element("key", name="home", qpos=home[0], ctrl=home[1]))
    ET.indent(root)
    return ("<!-- written by mjxgrasp (model/custom_hand.py): the project's table, object and "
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
    body = ET.parse(_models_file("object.xml")).getroot().find("worldbody/body")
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

