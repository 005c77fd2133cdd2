"""Where ``gfo view`` reads and writes: a results file is told from a scenario by its HDF5 signature; the
page never overwrites its input or a file that is not a page of ``gfo view``."""

from __future__ import annotations

from pathlib import Path

from ..exceptions import GfoError

#: the page's ``<meta name="generator">``; an existing file without it is not overwritten
GENERATOR = "gfo view"

_HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"


def is_results_file(path: Path) -> bool:
    """True for an HDF5 file (a results file), False otherwise (a scenario)."""
    try:
        with open(path, "rb") as f:
            return f.read(8) == _HDF5_SIGNATURE
    except OSError as err:
        raise GfoError(f"{path}: cannot read: {err.strerror or err}") from err


def check_output(output: Path, source: Path) -> None:
    """Refuse to write over ``source`` or over an existing file that ``gfo view`` did not write."""
    if output.exists() and source.exists() and output.resolve() == source.resolve():
        raise GfoError(f"{output}: the output is the input file; choose another -o")
    if output.is_dir():
        raise GfoError(f"{output}: is a directory; -o takes an HTML file name")
    if output.exists():
        try:
            head = output.read_bytes()[:600].decode("utf-8", "replace")
        except OSError as err:
            raise GfoError(f"{output}: cannot read the existing file: {err.strerror or err}") from err
        if f'<meta name="generator" content="{GENERATOR}">' not in head:
            raise GfoError(f"{output}: exists and was not written by gfo view; not overwriting it (choose another -o)")
