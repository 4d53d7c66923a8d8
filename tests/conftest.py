"""Test-session settings: a persistent JAX compilation cache shared with subprocesses, and a
count of the jit compiles each test paid for (printed at the end of the run).

Compiling one grasp rollout takes minutes on a 2-core CPU; the cache lets tests that start a
fresh Python process (the CLI) reuse what an earlier test compiled. Compiles are the suite's
cost, so the summary names every compile over a second and the test that triggered it.
"""

import collections
import json
import os
import pathlib

_CACHE = pathlib.Path(__file__).resolve().parents[1] / ".jax_cache"
os.environ.setdefault("JAX_COMPILATION_CACHE_DIR", str(_CACHE))
os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "2")

# No XLA_FLAGS: the suite runs mjxgrasp's programs as a user's script does (their XLA options
# are options of each program, mjxgrasp/xla.py).
import jax  # noqa: E402  (after the environment is set)
from jax import monitoring  # noqa: E402

jax.config.update("jax_compilation_cache_dir", os.environ["JAX_COMPILATION_CACHE_DIR"])
jax.config.update("jax_persistent_cache_min_compile_time_secs",
                  float(os.environ["JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS"]))

# ----------------------------------------------------------------------------- compile count
_COMPILE_EVENT = "/jax/core/compile/backend_compile_duration"
_current = ["(collection)"]
_compiles: list[tuple[str, str, float]] = []  # (test node id, function, s) in this process


def _on_duration(event: str, duration: float, **kw) -> None:
    if event == _COMPILE_EVENT:
        _compiles.append((_current[0], kw.get("fun_name", "?"), duration))


monitoring.register_event_duration_secs_listener(_on_duration)


import pytest  # noqa: E402


@pytest.hookimpl(tryfirst=True)
def pytest_runtest_setup(item):
    _current[0] = item.nodeid


# ----------------------------------------------------------------------------- shared batches


@pytest.fixture(scope="session")
def batches():
    """batches(name) -> the shared recorded batch `name` (tests/batches.py), computed once per
    worker process on first use."""
    import functools

    import batches as b

    return functools.cache(b.compute)


# ----------------------------------------------------------------------------- xdist groups
# Test files that compile the same rollout and read the shared batches run on one worker
# (pytest-xdist --dist loadgroup), so that one compile and one execution serve them; every other
# file keeps to one worker too (its module fixtures are computed once).
_GROUPS = {
    "test_evaluate.py": "default_rollout", "test_sweep.py": "default_rollout",
    "test_render.py": "default_rollout", "test_crosscheck.py": "default_rollout",
    "test_c_rollout.py": "default_rollout", "test_export.py": "default_rollout",
}


def pytest_collection_modifyitems(config, items):
    for item in items:
        name = item.path.name
        item.add_marker(pytest.mark.xdist_group(_GROUPS.get(name, name)))


_LOG_DIR = pathlib.Path(__file__).resolve().parents[1] / ".pytest_compiles"


def pytest_configure(config):
    if not hasattr(config, "workerinput"):  # the controller (or a run without xdist)
        for f in _LOG_DIR.glob("*.json"):
            f.unlink()


def pytest_sessionfinish(session):
    if hasattr(session.config, "workerinput"):  # an xdist worker: hand its log to the controller
        _LOG_DIR.mkdir(exist_ok=True)
        name = session.config.workerinput["workerid"]
        (_LOG_DIR / f"{name}.json").write_text(json.dumps(_compiles))


def pytest_terminal_summary(terminalreporter, config):
    """XLA compiles of the pytest processes (not of subprocesses a test starts)."""
    if hasattr(config, "workerinput"):
        return
    compiles = list(_compiles)
    for f in sorted(_LOG_DIR.glob("*.json")):
        compiles += [tuple(c) for c in json.loads(f.read_text())]
    if not compiles:
        return
    tr = terminalreporter
    big = [c for c in compiles if c[2] >= 1.0]
    tr.section("jit compiles (pytest processes)")
    tr.write_line(f"{len(compiles)} compiles, {sum(c[2] for c in compiles):.0f} s; "
                  f"{len(big)} over 1 s, {sum(c[2] for c in big):.0f} s")
    per_file = collections.Counter()
    for test, _, s in big:
        per_file[test.split("::")[0]] += s
    for path, s in per_file.most_common():
        tr.write_line(f"  {s:7.1f} s  {path}")
    for test, fun, s in sorted(big, key=lambda c: -c[2])[:20]:
        tr.write_line(f"  {s:7.1f} s  {fun}  ({test})")


@pytest.fixture
def compiles():
    """() -> [(function, s)]: the XLA compiles this process ran since the test began."""
    start = len(_compiles)
    return lambda: [c[1:] for c in _compiles[start:]]
