"""The one thing pyproject.toml cannot say: the package list is discovered, and the top-level data folders
(models/, examples/) are added to it as the packages pyproject.toml's [tool.setuptools.package-dir] maps them
to. Everything else (metadata, dependencies, package data) is in pyproject.toml."""

from setuptools import find_packages, setup

#: Data folders installed inside the package (mapped in pyproject.toml's [tool.setuptools.package-dir]).
DATA_PACKAGES = ["rrc_drake.data.models", "rrc_drake.data.examples", "rrc_drake.data.examples.sweeps"]

setup(packages=[*find_packages(include=["rrc_drake", "rrc_drake.*"]), *DATA_PACKAGES])
