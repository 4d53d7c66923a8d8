"""What `import mjxgrasp` changes outside the package (docs/import_effects.md), one fresh Python
process per path: the environment stays as it was; JAX's CPU lowerings of cholesky /
triangular_solve / lu are replaced only where jaxlib's LAPACK kernels can hang (jaxlib < 0.11)
and not opted out of, and a debug line on the "mjxgrasp" logger says so; JAX's backends are not
started."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from mjxgrasp import _cpu_linalg

ROOT = Path(__file__).resolve().parents[1]

# Runs in the subprocess: snapshots of os.environ and of JAX's lowering rules around the import,
# every record the "mjxgrasp" loggers emit, and whether a CPU cholesky still calls LAPACK.
_PROBE = r"""
import json, logging, os, sys

records = []


class _Keep(logging.Handler):
    def emit(self, record):
        records.append([record.name, record.levelname, record.getMessage()])


log = logging.getLogger("mjxgrasp")
log.setLevel(logging.DEBUG)
log.addHandler(_Keep())

import jax, jaxlib

if sys.argv[1] == "newer":  # a jaxlib whose LAPACK kernels do not hang (read by _cpu_linalg)
    jaxlib.__version__ = "0.11.0"
from jax._src import xla_bridge
from jax._src.interpreters import mlir
from jax._src.lax import linalg


def rules():
    out = {"generic:" + str(k): v for k, v in mlir._lowerings.items()}
    for platform, table in mlir._platform_specific_lowerings.items():
        out.update({platform + ":" + str(k): v for k, v in table.items()})
    return out


env_before, rules_before = dict(os.environ), rules()
import mjxgrasp
env_after, rules_after = dict(os.environ), rules()
n_records = len(records)
mjxgrasp._cpu_linalg.apply()  # a second call: no new rule, no new line
again = rules()
print(json.dumps(dict(
    file=mjxgrasp.__file__,
    env_changed=sorted(k for k in set(env_before) | set(env_after)
                       if env_before.get(k) != env_after.get(k)),
    replaced=sorted(k for k in rules_before
                    if k in rules_after and rules_after[k] is not rules_before[k]),
    removed=sorted(set(rules_before) - set(rules_after)),
    # a rule added for a primitive that had one before (another platform's): an override too;
    # rules of primitives first defined by modules imported with mjxgrasp are not
    added_over=sorted(k for k in set(rules_after) - set(rules_before)
                      if k.split(":", 1)[1] in {r.split(":", 1)[1] for r in rules_before}),
    cholesky_rule=getattr(getattr(rules_after["cpu:cholesky"], "rule", None), "__name__", "?"),
    records=records[:n_records],
    second_apply_changed=sorted(k for k in again if again[k] is not rules_after.get(k)),
    second_apply_records=records[n_records:],
    backends_started=xla_bridge.backends_are_initialized(),
    applied=mjxgrasp._cpu_linalg.applied(),
    cpu_cholesky_calls_lapack="lapack" in jax.jit(jax.numpy.linalg.cholesky).lower(
        jax.numpy.eye(3)).as_text(),
)))
"""

LOWERED = ["cpu:cholesky", "cpu:lu", "cpu:triangular_solve"]


def _import(path: str, **env) -> dict:
    """A fresh `python -c "import mjxgrasp ..."` on `path`; its report."""
    base = {k: v for k, v in os.environ.items()
            if k not in ("XLA_FLAGS", _cpu_linalg.OPT_OUT)}  # the suite's own settings
    base["PYTHONPATH"] = os.pathsep.join([str(ROOT), base.get("PYTHONPATH", "")]).rstrip(
        os.pathsep)
    r = subprocess.run([sys.executable, "-c", _PROBE, path], env={**base, **env},
                       capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert r.returncode == 0, r.stderr[-3000:]
    out = json.loads(r.stdout.strip().splitlines()[-1])
    assert Path(out["file"]).resolve().is_relative_to(ROOT / "mjxgrasp"), out["file"]
    return out


def _unchanged_apart_from_lowerings(out: dict) -> None:
    assert out["env_changed"] == [], "import mjxgrasp changed os.environ"
    assert out["removed"] == [] and out["added_over"] == []
    assert out["backends_started"] is False, "import mjxgrasp started JAX's backends"


@pytest.mark.skipif(not _cpu_linalg.needed(), reason="jaxlib >= 0.11 here: nothing to replace")
def test_needed_path_replaces_three_cpu_lowerings_and_says_so():
    out = _import("needed")
    _unchanged_apart_from_lowerings(out)
    assert out["replaced"] == LOWERED
    assert out["cholesky_rule"] == "_cholesky_lowering"  # JAX's non-LAPACK rule
    assert out["applied"] is True
    assert out["cpu_cholesky_calls_lapack"] is False
    assert len(out["records"]) == 1, out["records"]
    name, level, message = out["records"][0]
    assert (name, level) == ("mjxgrasp", "DEBUG")
    for word in ("cholesky", "triangular_solve", "lu", "CPU", _cpu_linalg.OPT_OUT):
        assert word in message, message
    # applied once: a second apply() registers nothing and logs nothing
    assert out["second_apply_changed"] == [] and out["second_apply_records"] == []


@pytest.mark.parametrize("path, env", [("opt_out", {_cpu_linalg.OPT_OUT: "1"}),
                                       ("newer", {})], ids=["opt-out", "jaxlib-0.11"])
@pytest.mark.slow  # two fresh interpreters import jax
def test_other_paths_change_nothing(path, env):
    out = _import(path, **env)
    _unchanged_apart_from_lowerings(out)
    assert out["replaced"] == []
    assert out["applied"] is False
    assert out["cpu_cholesky_calls_lapack"] is True  # JAX's own lowering, LAPACK kernels
    assert out["records"] == []
    assert out["second_apply_changed"] == []


def test_needed_reads_version_and_opt_out(monkeypatch):
    monkeypatch.delenv(_cpu_linalg.OPT_OUT, raising=False)
    assert _cpu_linalg.needed((0, 10)) is True
    assert _cpu_linalg.needed((0, 11)) is False
    assert _cpu_linalg.needed((1, 0)) is False
    monkeypatch.setenv(_cpu_linalg.OPT_OUT, "1")
    assert _cpu_linalg.needed((0, 10)) is False


def test_no_entry_point_writes_xla_flags(monkeypatch):
    """The sweep's and the other commands' modules set no XLA_FLAGS (their programs carry their
    XLA options themselves, mjxgrasp/xla.py): the library path and the CLI are one."""
    import ast

    for path in sorted((ROOT / "mjxgrasp").rglob("*.py")):
        text = path.read_text()
        assert "XLA_FLAGS\"] =" not in text and "putenv" not in text, path
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, ast.Subscript) and isinstance(node.ctx, ast.Store):
                assert "environ" not in ast.unparse(node), (path, ast.unparse(node))
