"""How to install an optional extra, in the words every missing-dependency message uses."""

from __future__ import annotations

__all__ = ["install_hint"]


def install_hint(extra: str) -> str:
    """The two commands that install ``extra``: from PyPI, and in a clone of the repository.

    Examples
    --------
    >>> install_hint("plot")
    'pip install "skgp_ehsi[plot]" (in a clone of the repository: pip install -e ".[plot]")'
    """
    return (f'pip install "skgp_ehsi[{extra}]" '
            f'(in a clone of the repository: pip install -e ".[{extra}]")')
