"""The benchmarks read no private name of skgp_ehsi beyond the list in benchmarks/README.md."""

import ast
import re
from pathlib import Path

BENCHMARKS = Path(__file__).parents[2] / "benchmarks"


def _listed() -> set[str]:
    """The names of the README's table: a row may list further names of the same module."""
    text = (BENCHMARKS / "README.md").read_text()
    section = text.split("<!-- internal-interface -->")[1].split("<!-- /internal-interface -->")[0]
    names = set()
    for row in re.findall(r"^\| (`[^|]+)\|", section, flags=re.MULTILINE):
        first, *others = re.findall(r"`([^`]+)`", row)
        names.add(first)
        module = first.rsplit(".", 1)[0]
        names.update(f"{module}.{other}" for other in others)
    return names


def _private(name: str) -> bool:
    return name.startswith("_") and not name.startswith("__")


def _read_names(source: str) -> set[str]:
    """Private names a module imports from skgp_ehsi or reads as attributes (not of self)."""
    found = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("skgp_ehsi"):
            private_module = any(_private(part) for part in node.module.split("."))
            for alias in node.names:
                if private_module or _private(alias.name):
                    found.add(f"{node.module}.{alias.name}")
        elif isinstance(node, ast.Attribute) and _private(node.attr):
            owner = node.value.id if isinstance(node.value, ast.Name) else None
            if owner not in ("self", "cls"):
                found.add(node.attr)
    return found


def _covered(name: str, listed: set[str]) -> bool:
    # An attribute is listed with its owner ("GPRegressor._run_states").
    return name in listed or ("." not in name
                              and any(entry.endswith("." + name) for entry in listed))


def test_every_private_name_a_benchmark_reads_is_listed():
    listed = _listed()
    unlisted = {
        path.name: sorted(name for name in _read_names(path.read_text())
                          if not _covered(name, listed))
        for path in sorted(BENCHMARKS.glob("*.py"))
    }
    assert {k: v for k, v in unlisted.items() if v} == {}


def test_the_scan_finds_private_imports_and_attributes():
    source = ("from skgp_ehsi._common.results import merged_front\n"
              "from skgp_ehsi.gp.evaluate import _hidden, evaluate\n"
              "states = model._run_states\n"
              "own = self._cache\n")
    assert _read_names(source) == {"skgp_ehsi._common.results.merged_front",
                                   "skgp_ehsi.gp.evaluate._hidden", "_run_states"}


def test_every_listed_name_is_still_read():
    read = set().union(*(_read_names(path.read_text()) for path in BENCHMARKS.glob("*.py")))
    stale = {entry for entry in _listed()
             if entry not in read and not any(entry.endswith("." + name) for name in read)}
    assert stale == set()
