"""A user's hand table as a JSON file: written by `python -m mjxgrasp.hand table`, read back by
the resolver (hands/resolve.py) for load_scene(hand="HAND.xml" or "FILE.json") and --hand.

    mjxgrasp.hand table HAND.xml --tips ... --palm ... --opposing ...   # writes HAND.hand.json

The file holds the HandTable (hands/table.py) with its opposition table, the MJCF's path
(relative to the JSON where it can be) and the MJCF's SHA-256: a hand file changed since its
table was built is refused until the table is built again.
"""

from __future__ import annotations

import json
import os
import pathlib

from mjxgrasp.errors import SceneError
from mjxgrasp.hands.mjcf import file_sha256, hand_from_mjcf
from mjxgrasp.hands.table import HandTable, OppositionTable

FORMAT = "mjxgrasp hand table 1"
SUFFIX = ".hand.json"  # the table beside HAND.xml: HAND.hand.json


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
