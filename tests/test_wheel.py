"""The built wheel holds the whole package: a subpackage the build leaves out fails here, which an
editable install (tests run against the source tree) never shows."""

import os
import shutil
import subprocess
import sys
import zipfile

import pytest

from scripts import ROOT

# What a build reads; copied so the build's own folders (build/, *.egg-info) stay out of the
# checkout.
BUILD_INPUTS = ("pyproject.toml", "setup.py", "README.md", "mjxgrasp", "models")

# Run from the unpacked wheel with the editable install's import hook taken out, so nothing
# can be found in the checkout: a module missing from the wheel is an ImportError.
PROBE = """
import sys
sys.meta_path[:] = [f for f in sys.meta_path if "editable" not in type(f).__module__]
import mjxgrasp as mg
assert mg.__file__.startswith(sys.argv[1]), mg.__file__
import mjxgrasp.evaluate, mjxgrasp.sweep, mjxgrasp.search, mjxgrasp.hand
import pkgutil
for m in pkgutil.walk_packages(mg.__path__, "mjxgrasp."):
    __import__(m.name)
scene = mg.load_scene(hand="fourfinger")
assert scene.mj_model.nu > 0
print("ok", scene.mj_model.nbody)
import runpy
sys.argv = ["evaluate", "--help"]
try:
    runpy.run_module("mjxgrasp.evaluate", run_name="__main__")
except SystemExit as e:
    assert e.code == 0, e.code
"""


def _source_packages() -> set[str]:
    """Every package of the source tree as the wheel names it (models/ is mjxgrasp.models)."""
    found = {"mjxgrasp.models"}
    for d, _, files in os.walk(ROOT / "mjxgrasp"):
        if "__init__.py" in files:
            found.add(os.path.relpath(d, ROOT).replace(os.sep, "."))
    return found


@pytest.fixture(scope="module")
def wheel(tmp_path_factory):
    src = tmp_path_factory.mktemp("src")
    for name in BUILD_INPUTS:
        p = ROOT / name
        if p.is_dir():
            shutil.copytree(p, src / name, ignore=shutil.ignore_patterns("__pycache__"))
        else:
            shutil.copy2(p, src / name)
    out = tmp_path_factory.mktemp("wheel")
    build = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps",
                            "--no-build-isolation", "-q", "-w", str(out), str(src)],
                           capture_output=True, text=True, timeout=300)
    assert build.returncode == 0, build.stderr[-3000:]
    (whl,) = out.glob("mjxgrasp-*.whl")
    return whl


def test_wheel_holds_every_package(wheel):
    with zipfile.ZipFile(wheel) as z:
        names = z.namelist()
    packed = {os.path.dirname(n).replace("/", ".") for n in names if n.endswith("/__init__.py")}
    assert _source_packages() <= packed, _source_packages() - packed
    assert {f"mjxgrasp/models/{f}" for f in os.listdir(ROOT / "models")
            if f.endswith(".xml")} <= set(names)


def test_wheel_imports_outside_the_checkout(wheel, tmp_path):
    site = tmp_path / "site"
    with zipfile.ZipFile(wheel) as z:
        z.extractall(site)
    env = {**os.environ, "PYTHONPATH": str(site)}
    run = subprocess.run([sys.executable, "-c", PROBE, str(site)], cwd=tmp_path, env=env,
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr[-3000:]
    assert run.stdout.startswith("ok")
    assert "GRASPS" in run.stdout  # python -m mjxgrasp.evaluate --help
