"""Output paths of the commands (``--plot``, ``--save``, ``--out``, ``--report``): checked
before any work, and named on stderr once written."""

from __future__ import annotations

import os
import sys
from pathlib import Path

from .errors import CLIError

PLOT_FORMATS = ("png", "pdf", "svg", "svgz", "eps", "ps", "jpg", "jpeg", "tif", "tiff",
                "webp", "pgf")


def check_output(path, flag, *, directory=False, plot=False):
    """Check that ``path`` can be written, before any work is done.

    A file: its folder exists and is writable, and the path is not a folder.  A directory
    (``directory=True``, e.g. ``--report DIR``): it is a writable folder, or its parent is.
    A plot also needs matplotlib and a known image extension.

    Raises
    ------
    CLIError
        Naming the flag, the path and what is wrong.
    """
    if path is None:
        return
    p = Path(path)
    if directory:
        if p.exists():
            if not p.is_dir():
                raise CLIError(f"{flag}: {path}: exists and is not a folder")
            if not os.access(p, os.W_OK | os.X_OK):
                raise CLIError(f"{flag}: {path}: the folder is not writable")
            return
        parent = p.parent
    else:
        if p.is_dir() or str(path).endswith(("/", os.sep)):
            raise CLIError(f"{flag}: {path}: is a folder; expected a file name")
        parent = p.parent
        if p.exists() and not os.access(p, os.W_OK):
            raise CLIError(f"{flag}: {path}: the file exists and is not writable")
    parent = parent if str(parent) else Path(".")
    if not parent.exists():
        raise CLIError(f"{flag}: {path}: the folder {parent} does not exist")
    if not parent.is_dir():
        raise CLIError(f"{flag}: {path}: {parent} is not a folder")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise CLIError(f"{flag}: {path}: the folder {parent} is not writable")
    _probe(p if directory else parent, flag, path, create=directory)
    if plot:
        ext = p.suffix.lower().lstrip(".")
        if ext and ext not in PLOT_FORMATS:
            raise CLIError(f"{flag}: {path}: unknown image format {ext!r}; expected one of "
                           f"{', '.join(PLOT_FORMATS)}")
        import importlib.util
        if importlib.util.find_spec("matplotlib") is None:
            raise CLIError(f"{flag}: plots need matplotlib: pip install 'krasovskii[plot]'")


def _probe(folder: Path, flag, path, *, create: bool) -> None:
    """Write and remove a scratch file in ``folder`` (created first if ``create``): the
    only test that holds for root and for special file systems (/proc accepts nothing, yet
    os.access says writable to root)."""
    import tempfile
    made = False
    try:
        if create and not folder.exists():
            folder.mkdir()
            made = True  # removed again: a folder that appears early may confuse a store
        with tempfile.NamedTemporaryFile(dir=folder, prefix=".krasovskii-probe-"):
            pass
    except OSError as exc:
        raise CLIError(f"{flag}: {path}: cannot write there ({exc.strerror or exc})") from None
    finally:
        if made:
            try:
                folder.rmdir()
            except OSError:
                pass


def check_store(path, flag="--out") -> None:
    """A study's zarr store: a folder name ending in ``.zarr`` that can be written."""
    if not str(path).rstrip("/").endswith(".zarr"):
        raise CLIError(f"{flag}: expected a directory name ending in .zarr, got {str(path)!r}")
    check_output(path, flag, directory=True)


def check_outputs(args):
    """Check every output path the command was given (``--plot``, ``--save``, ``--report``,
    ``--out``) before any work."""
    check_output(getattr(args, "plot", None), "--plot", plot=True)
    check_output(getattr(args, "save", None), "--save")
    check_output(getattr(args, "out", None), "--out")
    check_output(getattr(args, "report", None), "--report", directory=True)


def wrote(path, what="") -> None:
    """Say on stderr which file was written."""
    sys.stderr.write(f"krasovskii: wrote {what + ' ' if what else ''}{path}\n")


