"""The package list, found rather than written out: every package under mjxgrasp/ (a new
subpackage ships without an edit) and mjxgrasp.models, which pyproject.toml maps to models/.
Everything else is in pyproject.toml."""

from setuptools import find_packages, setup

setup(packages=[*find_packages(include=["mjxgrasp", "mjxgrasp.*"]), "mjxgrasp.models"])
