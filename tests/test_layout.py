"""The package layout: sub-packages in data-flow order whose imports only point down, no cycles,
modules small enough to read in one sitting (ast of the source; nothing is imported)."""

import ast
import io
import pathlib
import tokenize

import pytest

PKG = pathlib.Path(__file__).resolve().parents[1] / "mjxgrasp"
# lowest first; a module imports modules of its own package or of a lower level only
LEVELS = {
    "base": 0,  # errors, config, constants and the other top-level helpers
    "model": 1, "report": 1,
    "grasp": 2, "metrics": 2,
    "sim": 3,
    "batch": 4,
    "replay": 5,
    "viz": 6,
    "study": 7,
    "top": 8,  # the package itself, the CLI (sweep) and the old names (crosscheck, render)
}
TOP = {"__init__", "sweep", "search", "crosscheck", "render", "hand", "evaluate"}
MAX_LINES = 400


def _modules():
    for path in sorted(PKG.rglob("*.py")):
        rel = path.relative_to(PKG).with_suffix("")
        yield ".".join(("mjxgrasp", *rel.parts)).removesuffix(".__init__"), path


def _level(name: str) -> tuple[int, str]:
    parts = name.split(".")
    if len(parts) == 1 or parts[1] in TOP:
        return LEVELS["top"], "top"
    if (PKG / parts[1]).is_dir():
        return LEVELS[parts[1]], parts[1]  # a sub-package missing from LEVELS fails here
    return LEVELS["base"], "base"


def _imports(name: str, path: pathlib.Path) -> set[str]:
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names if a.name.startswith("mjxgrasp")}
        elif isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("mjxgrasp"):
            for a in node.names:  # `from mjxgrasp.sim import rollout` imports mjxgrasp.sim.rollout
                sub = f"{node.module}.{a.name}"
                out.add(sub if (PKG / sub.removeprefix("mjxgrasp.").replace(".", "/")).with_suffix(
                    ".py").exists() else node.module)
    return out - {name}


MODULES = dict(_modules())


def _upward(modules: dict) -> list[str]:
    up = []
    for name, path in modules.items():
        lvl, pkg = _level(name)
        for dep in _imports(name, path):
            dlvl, dpkg = _level(dep)
            if dpkg != pkg and dlvl >= lvl:
                up.append(f"{name} ({pkg}) imports {dep} ({dpkg})")
    return up


def test_imports_point_down():
    assert not _upward(MODULES), "\n".join(_upward(MODULES))


def test_no_import_cycles():
    graph = {n: {d for d in _imports(n, p) if d in MODULES} for n, p in MODULES.items()}
    state = {}

    def visit(n, stack):
        state[n] = "open"
        for d in graph[n]:
            if state.get(d) == "open":
                pytest.fail("import cycle: " + " -> ".join(stack[stack.index(d):] + [d]))
            if d not in state:
                visit(d, stack + [d])
        state[n] = "done"

    for n in graph:
        if n not in state:
            visit(n, [n])


def test_modules_small():
    big = {n: len(p.read_text().splitlines()) for n, p in MODULES.items()}
    assert {n: k for n, k in big.items() if k > MAX_LINES} == {}


def test_the_checker_sees_an_upward_import(tmp_path):
    # the rule above would catch one: a sim module importing the batch stage
    assert _level("mjxgrasp.sim.rollout")[0] < _level("mjxgrasp.batch.evaluate")[0]
    assert _level("mjxgrasp.errors") == (0, "base")
    assert _level("mjxgrasp.sweep")[1] == "top"
    src = tmp_path / "m.py"
    src.write_text("from mjxgrasp.batch import evaluate\nimport mjxgrasp.viz.render\n"
                   "from mjxgrasp.metrics.checks import validate_grasp\n")
    assert _imports("mjxgrasp.sim.x", src) == {"mjxgrasp.batch.evaluate", "mjxgrasp.viz.render",
                                               "mjxgrasp.metrics.checks"}
    assert len(_upward({"mjxgrasp.sim.x": src})) == 2  # the two above sim; metrics is below



# Private internals of MJX, MuJoCo Warp and JAX: names only mjxgrasp/mjx_compat.py may use (as
# code: comments and strings are not read)
PRIVATE_NAMES = {"_impl", "_src", "collision_driver", "naconmax", "naccdmax"}
PRIVATE_PREFIXES = ("contact__", "efc__")
COMPAT = "mjxgrasp.mjx_compat"


def _private_uses(path: pathlib.Path) -> list[tuple[int, str]]:
    """(line, name) of every private name the source uses as code."""
    toks = tokenize.generate_tokens(io.StringIO(path.read_text()).readline)
    return [(t.start[0], t.string) for t in toks if t.type == tokenize.NAME and (
        t.string in PRIVATE_NAMES or t.string.startswith(PRIVATE_PREFIXES))]


def test_only_the_adapter_touches_mjx_internals():
    bad = [f"{n}:{line}: {word}" for n, p in MODULES.items() if n != COMPAT
           for line, word in _private_uses(p)]
    assert not bad, "\n".join(bad)
    assert _private_uses(MODULES[COMPAT])  # the adapter is where they are


def test_the_adapter_sits_below_its_users():
    # base level: every package (model ... study) and the base helpers may import it
    assert _level(COMPAT) == (0, "base")
    users = {n for n, p in MODULES.items() if COMPAT in _imports(n, p)}
    assert {"mjxgrasp.sim.warp_backend", "mjxgrasp.sim.contacts", "mjxgrasp.batch.multihost",
            "mjxgrasp._cpu_linalg"} <= users
    # it imports nothing of mjxgrasp, so no module can reach it through a cycle
    assert _imports(COMPAT, MODULES[COMPAT]) == set()


def test_the_internals_check_sees_a_private_field(tmp_path):
    src = tmp_path / "m.py"
    src.write_text("x = d._impl.contact__geom  # _impl in a comment is fine\n"
                   "s = '_src'\nfrom jax._src import distributed\n")
    assert _private_uses(src) == [(1, "_impl"), (1, "contact__geom"), (3, "_src")]
