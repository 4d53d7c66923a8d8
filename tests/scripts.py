"""Load a script of benchmarks/ or experiments/ (not a package) as a module, for its tests."""

import importlib.util
import pathlib

ROOT = pathlib.Path(__file__).resolve().parents[1]


def load_script(folder: str, name: str):
    """The module ROOT/folder/name.py, executed afresh."""
    spec = importlib.util.spec_from_file_location(name, ROOT / folder / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod
