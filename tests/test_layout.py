"""The package layout: sub-packages in data-flow order whose imports only point down, no cycles,
modules small enough to read in one sitting (ast of the source; nothing is imported)."""

import ast
import io
import pathlib
import re
import tokenize

import pytest

PKG = pathlib.Path(__file__).resolve().parents[1] / "mjxgrasp"
# lowest first; a module imports modules of its own package or of a lower level only
LEVELS = {
    "base": 0,  # errors, config, constants and the other top-level helpers
    "hands": 1,  # the hand tables, their files and the resolver (MuJoCo C only)
    "model": 2, "report": 2,
    "grasp": 3, "metrics": 3,
    "sim": 4,
    "batch": 5,
    "replay": 6,
    "viz": 7,
    "study": 8,
    "top": 9,  # the package itself and its CLIs (sweep, search, hand, evaluate)
}
TOP = {"__init__", "sweep", "search", "hand", "evaluate"}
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


MAX_FUNCTION_LINES = 60
PARSERS = {"build_parser"}  # argument parsers: one add_argument per option, long by nature


def _long_functions(path: pathlib.Path) -> list[str]:
    return [f"{node.name} ({node.end_lineno - node.lineno + 1} lines)"
            for node in ast.walk(ast.parse(path.read_text()))
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef))
            and node.end_lineno - node.lineno + 1 > MAX_FUNCTION_LINES
            and node.name not in PARSERS]


def test_functions_small():
    long = {n: f for n, p in MODULES.items() if (f := _long_functions(p))}
    assert long == {}


# Where the engine may be named: its names (engine_names: the configs' validation) and the
# registry (batch/engines: "auto"). Everything else asks the engine what it does.
IMPL_BRANCHES = {"mjxgrasp.engine_names", "mjxgrasp.batch.engines"}
_IMPL_TEST = re.compile(r"\bimpl\s*(==|!=|in\b|not in\b)")


def _impl_branches(path: pathlib.Path) -> list[int]:
    """Lines that compare an `impl` (code only: comments and strings are not read)."""
    toks = [t for t in tokenize.generate_tokens(io.StringIO(path.read_text()).readline)
            if t.type not in (tokenize.COMMENT, tokenize.STRING, tokenize.NL, tokenize.NEWLINE)]
    out = []
    for a, b in zip(toks, toks[1:]):
        if a.type == tokenize.NAME and a.string == "impl" and b.string in ("==", "!=", "in",
                                                                             "not"):
            out.append(a.start[0])
    return out


def test_only_the_registries_branch_on_impl():
    bad = [f"{n}:{line}" for n, p in MODULES.items() if n not in IMPL_BRANCHES
           for line in _impl_branches(p)]
    assert not bad, "\n".join(bad)


def test_the_study_and_the_clis_reach_the_engines_through_the_door():
    # sim's engines are stepped through batch/engines, never from above it
    bad = [f"{n} imports {d}" for n, p in MODULES.items() if _level(n)[1] in ("study", "top")
           for d in _imports(n, p) if d.startswith("mjxgrasp.sim")]
    assert not bad, "\n".join(bad)


def test_the_impl_check_sees_a_branch(tmp_path):
    src = tmp_path / "m.py"
    src.write_text('# impl == "c" in a comment\nx = "impl == c"\nif cfg.impl == "c":\n    pass\n'
                   'y = a.impl in ("c",)\n')
    assert _impl_branches(src) == [3, 5]
    assert _long_functions(src) == []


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


# The command lines share options through mjxgrasp.model.options (one function per group), never
# by copying another parser's actions through argparse's private API; an option the registry
# defines is defined nowhere else (one name, one meaning), and the evaluate CLI's options are
# the registry's too
ARGPARSE_PRIVATE = {"_actions", "_add_action", "_remove_action", "_option_string_actions",
                    "_action_groups", "_mutually_exclusive_groups", "_get_optional_actions",
                    "_get_positional_actions", "_registries", "_defaults"}
SHARED_OPTIONS = {"--hand", "--strategy", "--object", "--scale", "--protocol", "--physics",
                  "--friction", "--torsional-friction", "--rolling-friction", "--mujoco-friction",
                  "--mass", "--force-test", "--impl", "--c-threads", "--c-processes",
                  "--batch-size", "--x64", "--out", "--resume", "--no-render", "--no-progress",
                  "--export-grasps", "--seeds", "--object-root", "--format", "--root-offset",
                  "--drop-joints", "--density", "--noslip-iterations", "--multiccd",
                  "--first-failure", "--chunk-size"}
OPTIONS_HOME = {"mjxgrasp.model.options"}


def _argparse_private(path: pathlib.Path) -> list[tuple[int, str]]:
    toks = tokenize.generate_tokens(io.StringIO(path.read_text()).readline)
    return [(t.start[0], t.string) for t in toks
            if t.type == tokenize.NAME and t.string in ARGPARSE_PRIVATE]


def _options_defined(path: pathlib.Path) -> set[str]:
    """The option strings given as literals to add_argument calls."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
                and node.func.attr == "add_argument"):
            out |= {a.value for a in node.args if isinstance(a, ast.Constant)
                    and isinstance(a.value, str) and a.value.startswith("--")}
    return out


def test_no_argparse_internals():
    bad = [f"{n}:{line}: {word}" for n, p in MODULES.items() for line, word in _argparse_private(p)]
    assert not bad, "\n".join(bad)


def test_shared_options_are_defined_once():
    homes = {}
    for n in OPTIONS_HOME:
        for opt in _options_defined(MODULES[n]):
            homes.setdefault(opt, []).append(n)
    assert {o: h for o, h in homes.items() if len(h) > 1} == {}
    assert SHARED_OPTIONS <= set(homes)
    bad = {n: sorted(d) for n, p in MODULES.items() if n not in OPTIONS_HOME
           if (d := _options_defined(p) & set(homes))}
    assert not bad, bad
    assert _options_defined(MODULES["mjxgrasp.study.poses_cli"]) == set()


def test_the_options_check_sees_a_copy(tmp_path):
    src = tmp_path / "m.py"
    src.write_text("for a in sweep._actions:\n    p._add_action(a)  # _actions\n"
                   "p.add_argument('--impl', choices=IMPLS)\ng.add_argument('x', '--seeds')\n")
    assert _argparse_private(src) == [(1, "_actions"), (2, "_add_action")]
    assert _options_defined(src) == {"--impl", "--seeds"}
