"""The engine package: its public names, and its boundary."""

import ast
from pathlib import Path

import skgp_ehsi.gp as engine


def test_the_public_names_resolve():
    assert all(hasattr(engine, name) for name in engine.__all__)
    assert engine.parse("x0 * 2", ["x0"]).size == 3


def test_the_engine_imports_no_sklearn_pandas_or_matplotlib():
    for path in Path(engine.__file__).parent.glob("*.py"):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            names = ([alias.name for alias in node.names] if isinstance(node, ast.Import)
                     else [node.module or ""] if isinstance(node, ast.ImportFrom) else [])
            for name in names:
                assert name.split(".")[0] not in {"sklearn", "pandas", "matplotlib"}, (
                    path.name, name)
            if isinstance(node, ast.ImportFrom) and node.level >= 2:
                raise AssertionError(f"{path.name} imports from outside the engine")
