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
        # Through links: the results go where the link points, and stay on its filesystem.
        self.target = Path(os.path.realpath(self.path))

    def check(self, file_names: list[str]) -> None:
        """Refuse a target the results cannot go into, before any work is done.

        A missing target's parent folders are created (the target itself only when the
        results are complete).

        Raises
        ------
        ValueError
            If the target is a file, a result's name in it is taken by something that is not
            a file, or the folder the results are staged in cannot be made or written.
        """
        target = self.target
        if target.exists() and not target.is_dir():
            raise ValueError(f"{self.option} {self.path} is a file, not a folder.")
        for name in file_names:
            existing = target / name
            if existing.exists() and not existing.is_file():
                raise ValueError(f"{self.option} {self.path} holds {name!r}, which is not a "
                                 "file, so the result of that name cannot be written.")
        place = self._staging_place()
        try:
            place.mkdir(parents=True, exist_ok=True)  # "created if missing", with its parents
            probe = tempfile.mkdtemp(prefix=".skgp-ehsi-check-", dir=place)
        except OSError as exc:
            raise ValueError(f"{self.option} {self.path}: cannot write in {place} "
                             f"({exc.strerror or exc}).") from None
        os.rmdir(probe)

    def stage(self) -> Path:
        """A new, empty folder to write the results into, on the target's filesystem."""
        return Path(tempfile.mkdtemp(prefix=".skgp-ehsi-partial-", dir=self._staging_place()))

    def publish(self, staged: Path, owned: list[str]) -> None:
        """Move the complete results of ``staged`` into the target, then remove ``staged``.

        Of the names in ``owned`` (every file a run may write), those this run did not write
        are removed from the target, so that no earlier run's result stays beside this one's;
        other files in the target are left alone.
        """
        target = self.target
        if not target.exists():
            os.replace(staged, target)
            os.chmod(target, 0o777 & ~_umask())  # mkdtemp made it private
            return
        written = {item.name for item in staged.iterdir()}
        for name in owned:
            stale = target / name
            if name not in written and stale.is_file():
                stale.unlink()
        for item in sorted(staged.iterdir()):
            os.replace(item, target / item.name)
        staged.rmdir()

    @staticmethod
    def discard(staged: Path) -> None:
        """Remove a staging folder whose results are not to be published."""
        shutil.rmtree(staged, ignore_errors=True)

    def _staging_place(self) -> Path:
        # Inside an existing target (writable there is all a run needs), else beside it.
        return self.target if self.target.is_dir() else self.target.parent


def _umask() -> int:
    umask = os.umask(0)
    os.umask(umask)
    return umask
