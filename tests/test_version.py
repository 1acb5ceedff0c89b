"""The package's version: one string, the same wherever it is read."""

import importlib.metadata
import tomllib
from pathlib import Path

from packaging.version import Version

import skgp_ehsi
from skgp_ehsi._version import __version__

PYPROJECT = Path(__file__).resolve().parents[1] / "pyproject.toml"


def test_the_version_is_the_installed_distributions():
    assert __version__ == importlib.metadata.version("skgp_ehsi")


def test_the_package_exports_the_same_version():
    assert skgp_ehsi.__version__ == __version__


def test_the_version_is_the_one_pyproject_declares():
    project = tomllib.loads(PYPROJECT.read_text(encoding="utf-8"))["project"]
    assert project["version"] == __version__


def test_the_version_is_a_normalised_pep_440_version():
    assert str(Version(__version__)) == __version__
