"""numba's on-disk cache for the simulation, keyed on every science module's source.

numba keys a cached function on the file that defines it. The loop in `kernel.py` compiles the
functions of `muscles.py`, `metabolics.py`, `reflexes.py`, `servos.py`, `stops.py` and
`objective.py` into itself, so after an edit of one of those a cache keyed on `kernel.py` alone
would go on running the old machine code. The locators here stamp every cached function of
`worker/sim` with one digest of all its modules' sources and of the catalogue's parameter
definitions (whose order the loop reads as constants) and world constants: an edit of any of them recompiles all.

`configure()` registers them through numba's `NUMBA_CACHE_LOCATOR_CLASSES` setting, ahead of
numba's own locators (which keep serving every other package's functions); it must run before
the first `@njit(cache=True)` of `worker/sim` is decorated, which `worker/sim/__init__.py`
ensures.
"""

from __future__ import annotations

import hashlib
from functools import cache
from pathlib import Path

from numba.core import caching, config

import catalogue.parameters
import catalogue.world

SIM_DIR = Path(__file__).resolve().parent
#: modules outside worker/sim whose contents the compiled code holds as constants: the
#: catalogue's parameter definitions, whose order is the index at which the loop reads each
#: parameter (`PIdx` in params.py), and the world's (the slope's transition length)
COMPILED_IN: tuple[Path, ...] = (
    Path(catalogue.parameters.__file__).resolve(),
    Path(catalogue.world.__file__).resolve(),
)


@cache
def sources_digest(directory: Path = SIM_DIR, also: tuple[Path, ...] = COMPILED_IN) -> str:
    """sha256 over the names and contents of every module in `directory`, in name order, then
    of the modules `also`."""
    h = hashlib.sha256()
    for path in [*sorted(directory.glob("*.py")), *also]:
        h.update(path.name.encode())
        h.update(b"\0")
        h.update(path.read_bytes())
        h.update(b"\0")
    return h.hexdigest()


def _inside(py_file: str) -> bool:
    try:
        return Path(py_file).resolve().parent == SIM_DIR
    except OSError:
        return False


class _ScienceStamp:
    """Stamp a cached function with the digest of all science sources, not its file's."""

    @classmethod
    def from_function(cls, py_func, py_file):
        if not _inside(py_file):
            return None
        return super().from_function(py_func, py_file)  # type: ignore[misc]

    def get_source_stamp(self):
        return sources_digest()


class ScienceInTreeLocator(_ScienceStamp, caching.InTreeCacheLocator):
    """`worker/sim/__pycache__`, as numba's default."""


class ScienceUserWideLocator(_ScienceStamp, caching.UserWideCacheLocator):
    """The user's cache directory, where the tree is read-only."""


_LOCATORS = (
    f"{__name__}.ScienceInTreeLocator",
    f"{__name__}.ScienceUserWideLocator",
    # numba's own, in its own order, for every other function
    "UserProvidedCacheLocator",
    "InTreeCacheLocator",
    "UserWideCacheLocator",
    "IPythonCacheLocator",
    "ZipCacheLocator",
)


def configure() -> None:
    """Put the science locators first in numba's locator list (idempotent)."""
    current = [c.strip() for c in (config.CACHE_LOCATOR_CLASSES or "").split(",") if c.strip()]
    if current[:2] == list(_LOCATORS[:2]):
        return
    rest = [c for c in current if c not in _LOCATORS[:2]] or list(_LOCATORS[2:])
    config.CACHE_LOCATOR_CLASSES = ",".join([*_LOCATORS[:2], *rest])
