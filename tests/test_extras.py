"""install_hint: the words every missing-dependency message uses to name an extra."""

import re
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

from skgp_ehsi._extras import install_hint

ROOT = Path(__file__).resolve().parents[1]


def test_the_hint_gives_the_pypi_and_the_clone_command():
    assert install_hint("control") == ('pip install "skgp_ehsi[control]" (in a clone of the '
                                       'repository: pip install -e ".[control]")')


def test_every_extra_a_message_names_is_declared_in_pyproject():
    pyproject = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    declared = set(pyproject["project"]["optional-dependencies"])
    named = {extra for path in (ROOT / "skgp_ehsi").rglob("*.py")
             for extra in re.findall(r"install_hint\(['\"]([\w-]+)['\"]\)",
                                     path.read_text(encoding="utf-8"))}
    assert {"plot", "fast", "control"} <= named
    assert named <= declared, named - declared


def test_a_missing_python_control_is_named_with_the_hint(monkeypatch):
    from skgp_ehsi.dynamics.linearization import Linearization

    linear = Linearization(A=np.array([[0.5]]), B=np.array([[1.0]]), C=np.array([[1.0]]),
                           D=np.array([[0.0]]), dt=0.1, state_names=["y"], input_names=["u"],
                           output=0.0, inputs=np.zeros(1))
    monkeypatch.setitem(sys.modules, "control", None)
    with pytest.raises(ImportError, match=re.escape(f"python-control: {install_hint('control')}")):
        linear.to_control()
