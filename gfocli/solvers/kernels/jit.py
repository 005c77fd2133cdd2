"""How the kernels are compiled: :data:`kernel`, numba's nopython mode with IEEE arithmetic and an
on-disk cache keyed by the source of the whole kernels package.

IEEE arithmetic (``error_model="numpy"``): a division by zero gives inf or NaN, as in NumPy, and never
raises; every loop checks its values for finiteness and ends a step with a numerical-failure code
instead. (numba's default, Python's error model, raises ZeroDivisionError out of compiled code, which a
near-infeasible step could reach through rounding.)

numba keys a cached function by the text of its own file only, yet a kernel's machine code includes the
kernels it calls from the package's other files: with the default key, editing ``linalg.py`` would leave
``newton.py``'s cached code stale. The locators here give every function of this package one source stamp,
the SHA-256 of all its files, so that any edit recompiles every kernel once. Functions outside the
package keep numba's own locators.
"""

from __future__ import annotations

import hashlib
from functools import cache
from pathlib import Path

from numba import njit
from numba.core import caching

#: the folder of the kernel sources
HERE = Path(__file__).resolve().parent


@cache
def package_stamp(stamps: tuple[tuple[str, float, int], ...]) -> bytes:
    """SHA-256 over the kernel files, keyed by their names, modification times and sizes."""
    digest = hashlib.sha256()
    for name, _mtime, _size in stamps:
        digest.update(name.encode())
        digest.update((HERE / name).read_bytes())
    return digest.digest()


def current_stamp() -> bytes:
    """The package's source stamp now (re-hashed when a file's time or size changed)."""
    files = sorted(HERE.glob("*.py"))
    return package_stamp(tuple((f.name, f.stat().st_mtime, f.stat().st_size) for f in files))


class _PackageStamp:
    """Mixin: the source stamp of the whole package, for functions defined in it (else: not ours)."""

    @classmethod
    def from_function(cls, py_func, py_file):  # type: ignore[no-untyped-def]
        if Path(py_file).resolve().parent != HERE:
            return None
        return super().from_function(py_func, py_file)  # type: ignore[misc]

    def get_source_stamp(self) -> bytes:
        return current_stamp()


def _install() -> None:
    """Put the package-stamped variants of numba's file-backed locators first, in numba's own order (a
    ``NUMBA_CACHE_DIR`` first, then the package's ``__pycache__``, then the user-wide cache), once."""
    classes = caching.CacheImpl._locator_classes
    if any(issubclass(c, _PackageStamp) for c in classes):
        return
    ours = [
        type(f"Package{base.__name__}", (_PackageStamp, base), {"__module__": __name__})
        for base in (caching.UserProvidedCacheLocator, caching.InTreeCacheLocator, caching.UserWideCacheLocator)
    ]
    classes[:0] = ours


try:
    _install()
except AttributeError:  # another numba's internals: its own per-file stamps (edit-then-run may need a clean cache)
    pass


#: the decorator of every kernel
kernel = njit(cache=True, error_model="numpy")

#: the decorator of a small helper that its callers take in at numba's IR level, not as a call: numba types
#: a constant argument (``_ints(ints, 3)``) as its literal value and compiles a kernel once per value it is
#: called with, each a full compile and link (``layout.unpack`` compiled its two accessors 23 times: 2 s of a
#: first run)
inline = njit(inline="always", error_model="numpy")
