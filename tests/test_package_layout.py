"""The package's layout rules: every module says its job and has a test file of its own, and
no module reads another's private names (beyond the estimators' persistence hooks and the APIs
of other libraries)."""

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "skgp_ehsi"

# Private names that are someone's documented interface, not our modules' internals.
ALLOWED = {
    "_replace": "namedtuple API",
    "_validate_params": "scikit-learn's parameter check of an estimator",
    "_decision_function": "identity check against scikit-learn's LinearRegression",
    "_getframe": "the standard library's sys._getframe",
    # The state hooks the estimators provide for persistence.py (named in its docstring).
    "_model_file_state": "persistence hook",
    "_restore_model_file_state": "persistence hook",
    "_regressor_names": "persistence hook",
}


def _modules():
    return sorted(PACKAGE.rglob("*.py"))


def _foreign_private_reads(tree: ast.AST) -> list[tuple[int, str]]:
    """``x._name`` reads where ``x`` is not self/cls and the module defines no ``_name``."""
    defined = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef):
            defined.add(node.name)
        elif isinstance(node, ast.Attribute) and isinstance(node.ctx, ast.Store):
            defined.add(node.attr)
        elif isinstance(node, ast.Name) and isinstance(node.ctx, ast.Store):
            defined.add(node.id)
    reads = []
    for node in ast.walk(tree):
        if (isinstance(node, ast.Attribute) and node.attr.startswith("_")
                and not node.attr.startswith("__")):
            owner = node.value.id if isinstance(node.value, ast.Name) else None
            if owner not in ("self", "cls") and node.attr not in defined:
                reads.append((node.lineno, node.attr))
    return reads


def test_every_module_states_its_job():
    missing = [str(p.relative_to(PACKAGE)) for p in _modules()
               if not (ast.get_docstring(ast.parse(p.read_text(encoding="utf-8"))) or "").strip()]
    assert missing == []


def test_every_module_has_a_test_file_that_mirrors_it():
    # Leading/trailing underscores stripped from every part: skgp_ehsi/_common/params.py ->
    # tests/common/test_params.py; gp/_kernels.py -> tests/gp/test_kernels.py; __main__.py ->
    # tests/test_main.py
    tests = PACKAGE.parent / "tests"
    missing = []
    for path in _modules():
        if path.name == "__init__.py":
            continue
        relative = path.relative_to(PACKAGE)
        folders = [part.strip("_") for part in relative.parent.parts]
        mirror = tests.joinpath(*folders, f"test_{relative.stem.strip('_')}.py")
        if not mirror.is_file():
            missing.append(str(relative))
    assert missing == []


def test_no_module_reads_another_modules_private_names():
    found = {str(p.relative_to(PACKAGE)): [(line, name) for line, name in
                                          _foreign_private_reads(ast.parse(p.read_text(
                                              encoding="utf-8"))) if name not in ALLOWED]
             for p in _modules()}
    assert {k: v for k, v in found.items() if v} == {}


def test_the_scan_sees_a_foreign_private_read():
    tree = ast.parse("def f(layout, self):\n    return layout._slot + self._own + layout.public\n")
    assert _foreign_private_reads(tree) == [(2, "_slot")]
