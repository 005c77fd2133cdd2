"""Where ``gfo view`` reads and writes: a results file is told from a scenario by its HDF5 signature; the
page never overwrites its input or a file that is not a page of ``gfo view``."""

from __future__ import annotations

from pathlib import Path

from ..exceptions import GfoError

#: the page's ``<meta name="generator">``; an existing file without it is not overwritten
GENERATOR = "gfo view"

#: suffixes of results files: such a file without the HDF5 signature (a damaged superblock) is still
#: read as a results file, which then says what is wrong, never parsed as a scenario
RESULTS_SUFFIXES = (".h5", ".hdf5", ".he5")


def is_results_file(path: Path) -> bool:
    """True for an HDF5 file (a results file: its signature, :func:`gfocli.results.probe.is_hdf5`), or a
    file named like one (``.h5``) or binary (a NUL byte in its first 4 kB); False otherwise (a scenario). A
    binary file is never parsed as YAML."""
    from ..results.probe import is_hdf5

    try:
        if is_hdf5(path) or path.suffix.lower() in RESULTS_SUFFIXES:
            return True
        with open(path, "rb") as fh:
            return b"\0" in fh.read(4096)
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
