"""The package layout: sub-packages in data-flow order whose imports only point down, no cycles,
modules small enough to read in one sitting (ast of the source; nothing is imported)."""

import ast
import pathlib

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
TOP = {"__init__", "sweep", "search", "crosscheck", "render"}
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
