"""The command line's output folder: checked before the fit, filled only when complete.

Results are written into a new folder beside the target (created exclusively, of a name
nobody can predict) and moved into place once every file is written, so an error or a Ctrl-C
while writing leaves the target as it was: never half a result.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

__all__ = ["OutputFolder"]


class OutputFolder:
    """Where the results go; :meth:`stage` gives the folder to write them into.

    Parameters
    ----------
    path : Path
        The ``--output`` folder (created if missing).
    option : str, default="--output"
        The option's name, for messages.
    """

    def __init__(self, path: Path, option: str = "--output"):
        self.path = Path(path)
        self.option = option

    def check(self, file_names: list[str]) -> None:
        """Refuse a target the results cannot go into, before any work is done.

        The target's missing parent folders are created (the target itself only when the
        results are complete).

        Raises
        ------
        ValueError
            If the target is a file, a result's name in it is taken by something that is not
            a file, or its parent folder cannot be made or written.
        """
        if self.path.exists() and not self.path.is_dir():
            raise ValueError(f"{self.option} {self.path} is a file, not a folder.")
        for name in file_names:
            existing = self.path / name
            if existing.exists() and not existing.is_file():
                raise ValueError(f"{self.option} {self.path} holds {name!r}, which is not a "
                                 "file, so the result of that name cannot be written.")
        parent = self._parent()
        try:
            parent.mkdir(parents=True, exist_ok=True)  # "created if missing", with its parents
            probe = tempfile.mkdtemp(prefix=f".{self.path.name}.check-", dir=parent)
        except OSError as exc:
            raise ValueError(f"{self.option} {self.path}: cannot write in {parent} "
                             f"({exc.strerror or exc}).") from None
        os.rmdir(probe)
        if self.path.is_dir() and not os.access(self.path, os.W_OK | os.X_OK):
            raise ValueError(f"{self.option} {self.path}: the folder is not writable.")

    def stage(self) -> Path:
        """A new, empty folder beside the target to write the results into."""
        return Path(tempfile.mkdtemp(prefix=f".{self.path.name}.partial-", dir=self._parent()))

    def publish(self, staged: Path) -> None:
        """Move the complete results of ``staged`` into the target, then remove ``staged``."""
        if not self.path.exists():
            os.replace(staged, self.path)
            return
        for item in sorted(staged.iterdir()):
            os.replace(item, self.path / item.name)
        staged.rmdir()

    @staticmethod
    def discard(staged: Path) -> None:
        """Remove a staging folder whose results are not to be published."""
        shutil.rmtree(staged, ignore_errors=True)

    def _parent(self) -> Path:
        return self.path.absolute().parent
