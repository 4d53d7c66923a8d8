"""Saving sweep results crash-safely, resuming, and reading them back.

Layout of a results folder DIR:
  DIR/chunks/chunk_00000.csv, chunk_00001.csv, ...  one file per finished batch (write_chunk)
  DIR/chunks/traj_00000.npz, ...                    that batch's trajectories, if recorded
  DIR/chunks/meta.json                              optional settings fingerprint (resume check)
  DIR/results.csv                                   all chunks merged, sorted, deduplicated (finalize)
  DIR/trajectories.npz                              all trajectories in results.csv order (finalize)
  DIR/parts/process_K/chunks/...                    process K's chunks in a multi-process study

Every file is written to a temporary name in the same folder, fsync'ed and renamed with
os.replace, so a crash leaves either a whole chunk or none. A rollout is identified by its
(size rounded to 1e-9 m, seed); results.csv is sorted by (size_x, size_y, size_z, seed), so a run
interrupted and resumed gives the same results.csv as one uninterrupted run, and a study split
over several processes (each writing its part) gives the same results.csv once merged
(merge_results).

(summarize / write_table1 / format_summary live in mjxgrasp.report.tables.)
"""

from __future__ import annotations

import csv
import io
import json
import re
import warnings
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from mjxgrasp.atomic import atomic_write, to_jsonable, write_json
from mjxgrasp.engine_names import reads_warp_buffers
from mjxgrasp.errors import ResumeError
from mjxgrasp.report.columns import (KEY_COLUMNS, fingers_of, flatten_result, format_column,
                                     parse_column)
from mjxgrasp.report.stats import round_sizes

_CHUNK_RE = re.compile(r"^chunk_(\d{5,})\.csv$")
_PART_RE = re.compile(r"^process_(\d+)$")
PARTS = "parts"
Key = tuple[float, float, float, int]


def _atomic_savez(path: Path, **arrays) -> None:
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    atomic_write(path, buf.getvalue())


# ----------------------------------------------------------------------------- keys
def pair_keys(sizes, seeds) -> list[Key]:
    """Identity of each rollout: (x, y, z rounded to 1e-9 m, seed). sizes (B, 3) m, seeds (B,)."""
    rs = round_sizes(sizes).reshape(-1, 3)
    sd = np.asarray(seeds).reshape(-1)
    if rs.shape[0] != sd.shape[0]:
        raise ValueError(f"sizes ({rs.shape[0]} rows) and seeds ({sd.shape[0]}) differ in length")
    return [(float(x), float(y), float(z), int(s)) for (x, y, z), s in zip(rs, sd)]


def _rows_keys(header: list[str], rows: list[list[str]]) -> list[Key]:
    """pair_keys of CSV text rows (key columns parsed from their text)."""
    if not rows:
        return []
    idx = [header.index(c) for c in KEY_COLUMNS]
    sizes = np.array([[float(r[i]) for i in idx[:3]] for r in rows], dtype=np.float64)
    return pair_keys(sizes, np.array([int(r[idx[3]]) for r in rows], dtype=np.int64))


def _read_csv(path: Path) -> tuple[list[str], list[list[str]]]:
    with open(path, newline="") as f:
        reader = csv.reader(f)
        header = next(reader, None)
        if header is None:
            return [], []
        return header, [r for r in reader if r]


def _csv_text(header: list[str], rows: list[list[str]]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    w.writerows(rows)
    return buf.getvalue()


# ----------------------------------------------------------------------------- writer
class ResultsWriter:
    """Append batches of results to DIR/chunks crash-safely; merge them with finalize().

    resume=False refuses a folder that already holds chunks (FileExistsError); resume=True picks
    them up: `done_pairs()` / `is_done()` tell which rows need not run again.
    meta: optional JSON-able settings (e.g. the config dict); saved on the first run and, when
    resuming, compared with the saved one (ResumeError naming the differing fields; `defaults`:
    check_meta's).
    fingers: the finger names of the hand that ran (scene.hand.fingers): the per-finger
    columns' names; needed to write_chunk, not to resume or finalize.
    failure_names: failure code -> cause name (metrics.failures.cause_names(cfg)): the `failure`
    column is written as the cause's name ("success", "lift_slip", ...); None: the code.
    keys: keys(header, text rows) -> each row's identity; the default, a rollout's
    (size rounded to 1e-9 m, seed) (pair_keys).
    """

    def __init__(self, out_dir, *, resume: bool = False, meta: Mapping | None = None,
                 fingers: tuple[str, ...] | None = None,
                 failure_names: tuple[str, ...] | None = None, keys=None,
                 defaults: Mapping | None = None):
        self.out_dir = Path(out_dir)
        self.fingers = None if fingers is None else tuple(fingers)
        self.failure_names = None if failure_names is None else tuple(failure_names)
        self.keys = keys or _rows_keys
        self.chunk_dir = self.out_dir / "chunks"
        self.chunk_dir.mkdir(parents=True, exist_ok=True)
        for stale in self.chunk_dir.glob(".*.tmp"):  # left by a crash mid-write
            stale.unlink(missing_ok=True)
        chunks = _chunk_files(self.chunk_dir)
        if chunks and not resume:
            raise FileExistsError(
                f"{self.chunk_dir} already holds {len(chunks)} result chunk(s); "
                "resume them (--resume) or choose another output folder")
        self._next = max((_chunk_index(p) for p in chunks), default=-1) + 1
        self._done: set = set()
        self.header: list[str] | None = None  # the columns of the last chunk saved
        for p in chunks:
            self.header, rows = _read_csv(p)
            self._done.update(self.keys(self.header, rows))
        self._had_meta = (self.chunk_dir / "meta.json").exists()
        if meta is not None and resume and self._had_meta:
            check_meta(self.chunk_dir / "meta.json", meta, self.out_dir, defaults)
        elif meta is not None:  # a new run (its folder holds no chunk) or the first resumed
            write_json(self.chunk_dir / "meta.json", to_jsonable(meta))

    def abandon(self) -> None:
        """After a failed run: remove the fingerprint this writer saved if the folder held none
        and no result is saved, so that it takes other settings again."""
        if not self._had_meta and not self._done:
            (self.chunk_dir / "meta.json").unlink(missing_ok=True)

    def done_pairs(self) -> set:
        """The identity (keys) of every row already saved; (x, y, z, seed), sizes rounded to
        1e-9 m, by default."""
        return set(self._done)

    def is_done(self, sizes, seeds) -> np.ndarray:
        """(B,) bool: whether each (size (B, 3) m, seed (B,)) rollout is already saved."""
        return np.array([k in self._done for k in pair_keys(sizes, seeds)], dtype=bool)

    @property
    def n_done(self) -> int:
        return len(self._done)

    def write_chunk(self, result, sizes, seeds, mask=None) -> Path | None:
        """Save one finished batch as its own chunk file (atomic). result: mapping/dataclass of
        (B, ...) arrays; sizes (B, 3) m (float64 as requested); seeds (B,) int; mask (B,) bool
        selects rows to keep (padding). Returns the chunk path, or None if no row is kept."""
        if self.fingers is None:
            raise ValueError("ResultsWriter(fingers=...) names the per-finger columns: pass the "
                             "hand's finger names (scene.hand.fingers) to write chunks")
        cols, arrays = flatten_result(result, sizes, seeds, mask, fingers=self.fingers)
        n = int(cols["seed"].shape[0])
        if n == 0:
            return None
        if self.failure_names is not None and "failure" in cols:
            cols["failure"] = np.asarray(self.failure_names)[cols["failure"].astype(np.int64)]
        if "trajectory" in arrays:  # written first: a chunk CSV implies its trajectories exist
            _atomic_savez(self.chunk_dir / f"traj_{self._next:05d}.npz",
                          trajectory=np.asarray(arrays["trajectory"], dtype=np.float32),
                          size=np.stack([cols["size_x"], cols["size_y"], cols["size_z"]], axis=1),
                          seed=cols["seed"])
        header = list(cols)
        texts = [format_column(cols[c]) for c in header]
        return self.write_rows(header, [list(r) for r in zip(*texts)])

    def write_rows(self, header: list[str], rows: list[list[str]]) -> Path | None:
        """Save CSV text rows (one per result, cells in `header`'s order) as the next chunk file
        (atomic); None for no rows."""
        if not rows:
            return None
        path = atomic_write(self.chunk_dir / f"chunk_{self._next:05d}.csv",
                            _csv_text(header, rows))
        self._next, self.header = self._next + 1, list(header)
        self._done.update(self.keys(header, rows))
        return path

    def finalize(self, max_trajectories_per_size: int | None = None) -> Path:
        """Merge every chunk into DIR/results.csv (sorted by key, one row per key; the first
        saved copy wins) and trajectories into DIR/trajectories.npz. Chunks are kept, so
        finalize can run again. Returns the results.csv path."""
        return _merge(self.out_dir, [self.chunk_dir], max_trajectories_per_size, self.keys)


# ----------------------------------------------------------------------------- folders and parts
# fields of a fingerprint's "config" that say how worlds are stepped, not what they give:
# MuJoCo C's workers (threads or processes; today's names and the pose path's former ones) and
# the pose path's worlds per MJX call
NOT_COMPARED = ("c_threads", "c_processes", "threads", "processes", "batch_size")


def _comparable(old: dict, new: dict, defaults: Mapping | None) -> tuple[dict, dict]:
    """The two fingerprints as compared on resume: a config field that the saved config lacks
    (written before the field existed) counts as equal where the new value is the field's
    default (`defaults`, GraspConfig's if None: the behaviour the old version had), the
    warp-only buffer sizes do not count where neither run reads them
    (engine_names.reads_warp_buffers), and NOT_COMPARED never
    counts."""
    oc, nc = old.get("config"), new.get("config")
    if not (isinstance(oc, dict) and isinstance(nc, dict)):
        return old, new
    if defaults is None:
        import dataclasses  # noqa: PLC0415

        from mjxgrasp.config import GraspConfig  # noqa: PLC0415

        defaults = {f.name: f.default for f in dataclasses.fields(GraspConfig)}
    oc, nc = dict(oc), dict(nc)
    for k in [k for k in nc if k not in oc and k in defaults]:
        if nc[k] == defaults[k]:
            del nc[k]
    no_warp = not (reads_warp_buffers(oc.get("impl")) or reads_warp_buffers(nc.get("impl")))
    for c in (oc, nc):
        for k in [k for k in c if k in NOT_COMPARED or (no_warp and k.startswith("warp_"))]:
            del c[k]
    return dict(old, config=oc), dict(new, config=nc)


def check_meta(path: Path, meta: Mapping, out_dir, defaults: Mapping | None = None) -> None:
    """ResumeError naming every differing setting ("config.<field>", or a top-level key) with
    its saved and its new value, unless the settings saved at `path` are `meta` (as
    _comparable compares them; defaults: the config's field defaults, GraspConfig's if None)."""
    new = json.loads(json.dumps(to_jsonable(meta)))
    old, new = _comparable(json.loads(Path(path).read_text()), new, defaults)
    diff = []
    for k in sorted(set(old) | set(new)):
        a, b = old.get(k), new.get(k)
        if k == "config" and isinstance(a, dict) and isinstance(b, dict):
            diff += [(f"config.{f}", a.get(f), b.get(f)) for f in sorted(set(a) | set(b))
                     if a.get(f) != b.get(f)]
        elif a != b:
            diff.append((k, a, b))
    if diff:
        what = "; ".join(f"{k}: saved {a!r}, now {b!r}" for k, a, b in diff)
        raise ResumeError(f"cannot resume {out_dir}: settings differ from the saved run in "
                          f"{[k for k, _, _ in diff]} ({what}); resume with the saved "
                          "settings, or start in another folder (--out)")


def part_dir(out_dir, process_index: int) -> Path:
    """DIR/parts/process_K: the results folder process K of a multi-process study writes."""
    return Path(out_dir) / PARTS / f"process_{int(process_index)}"


def chunk_dirs(out_dir) -> list[Path]:
    """Every chunk folder of a results folder that exists: DIR/chunks, then each
    DIR/parts/process_K/chunks in the order of K."""
    out_dir = Path(out_dir)
    parts = out_dir / PARTS
    found = [p for p in parts.iterdir() if _PART_RE.match(p.name)] if parts.is_dir() else []
    found.sort(key=lambda p: int(_PART_RE.match(p.name).group(1)))
    return [d for d in [out_dir / "chunks", *(p / "chunks" for p in found)] if d.is_dir()]


def _chunk_index(path: Path) -> int:
    return int(_CHUNK_RE.match(path.name).group(1))


def _chunk_files(chunk_dir: Path) -> list[Path]:
    return sorted((p for p in chunk_dir.iterdir() if _CHUNK_RE.match(p.name)), key=_chunk_index)


def saved_pairs(out_dir) -> set[Key]:
    """(x, y, z, seed) of every rollout saved in any chunk folder of DIR (read only)."""
    done: set[Key] = set()
    for d in chunk_dirs(out_dir):
        for p in _chunk_files(d):
            done.update(_rows_keys(*_read_csv(p)))
    return done


def has_chunks(out_dir) -> bool:
    """Whether any chunk folder of DIR holds a result chunk."""
    return any(_chunk_files(d) for d in chunk_dirs(out_dir))


def saved_meta(out_dir) -> list[tuple[Path, dict]]:
    """(path, settings) of every chunk folder's meta.json in DIR."""
    return [(d / "meta.json", json.loads((d / "meta.json").read_text()))
            for d in chunk_dirs(out_dir) if (d / "meta.json").exists()]


def merge_results(out_dir, max_trajectories_per_size: int | None = None, *, keys=None,
                  sort: bool = True) -> Path:
    """finalize() over every chunk folder of DIR (its own and each process's part): writes
    DIR/results.csv and DIR/trajectories.npz exactly as one process holding all the chunks
    would (keys: ResultsWriter's; sort=False: in the order saved). Returns the results.csv
    path."""
    return _merge(Path(out_dir), chunk_dirs(out_dir), max_trajectories_per_size,
                  keys or _rows_keys, sort)


def _merge(out_dir: Path, dirs: list[Path], per_size: int | None, keys_of=_rows_keys,
           sort: bool = True) -> Path:
    header: list[str] = []
    merged: dict = {}
    for p in [f for d in dirs for f in _chunk_files(d)]:
        h, rows = _read_csv(p)
        header += [c for c in h if c not in header]
        for k, r in zip(keys_of(h, rows), rows):
            merged.setdefault(k, dict(zip(h, r)))
    keys = sorted(merged) if sort else list(merged)
    out_rows = [[merged[k].get(c, "") for c in header] for k in keys]
    path = atomic_write(out_dir / "results.csv", _csv_text(header or list(KEY_COLUMNS), out_rows))
    _merge_trajectories(out_dir, dirs, keys, per_size, fingers_of(dict.fromkeys(header)))
    return path


def _merge_trajectories(out_dir: Path, dirs: list[Path], keys: list[Key],
                        per_size: int | None, fingers: tuple[str, ...]) -> None:
    files = [f for d in dirs for f in sorted(d.glob("traj_*.npz"))]
    if not files:
        return
    found: dict[Key, np.ndarray] = {}
    shape = None
    for p in files:
        with np.load(p) as z:
            traj, ks = z["trajectory"], pair_keys(z["size"], z["seed"])
        if shape is None:
            shape = traj.shape[1:]
        if traj.shape[1:] != shape:
            warnings.warn(f"{p.name}: trajectory shape {traj.shape[1:]} differs from {shape}; skipped")
            continue
        for k, t in zip(ks, traj):
            found.setdefault(k, t)
    chosen, count = [], {}
    for k in keys:  # sorted, so the selection is deterministic
        if k in found and (per_size is None or count.get(k[:3], 0) < per_size):
            chosen.append(k)
            count[k[:3]] = count.get(k[:3], 0) + 1
    if not chosen:
        return
    _atomic_savez(out_dir / "trajectories.npz",
                  trajectory=np.stack([found[k] for k in chosen]),
                  size=np.array([k[:3] for k in chosen], dtype=np.float64),
                  seed=np.array([k[3] for k in chosen], dtype=np.int64),
                  fingers=np.array(fingers))


# ----------------------------------------------------------------------------- readers
def read_results(path) -> dict[str, np.ndarray]:
    """Read results.csv (or a results folder) into {column: (N,) array}: bool columns as bool,
    integer columns as int64, the rest float64 (empty cells NaN)."""
    path = Path(path)
    if path.is_dir():
        path = path / "results.csv"
    header, rows = _read_csv(path)
    cols = list(zip(*rows)) if rows else [() for _ in header]
    out = {name: parse_column(list(c)) for name, c in zip(header, cols)}
    if "seed" in out and out["seed"].size == 0:
        out["seed"] = out["seed"].astype(np.int64)
    return out


def read_trajectories(path) -> dict[str, np.ndarray] | None:
    """Read trajectories.npz (or a results folder holding it): {"trajectory" (M, T, 5, 3) m,
    "size" (M, 3) m, "seed" (M,)}; None when absent."""
    path = Path(path)
    if path.is_dir():
        path = path / "trajectories.npz"
    if not path.exists():
        return None
    with np.load(path) as z:
        return {k: z[k] for k in z.files}
