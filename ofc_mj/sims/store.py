"""Writing a simulation's result folder: whole or not at all.

``DIR/NAME/`` holds ``summary.json``, ``data.npz`` and every figure as PNG and
SVG.  It is filled under a temporary name ``DIR/.NAME.partial-PID-*`` and put in
place in one atomic step: a new folder by ``rename``, a replacement by
exchanging the two folders (Linux ``renameat2(RENAME_EXCHANGE)``), so that
``DIR/NAME/`` always exists once written, whole, old or new, whenever the
process is killed.  Where the exchange is not supported (another OS, a file
system without it) the old folder is moved aside first.  Temporary folders
left by processes that died are removed by the next write into ``DIR``.
Folders get the mode the umask gives (as ``mkdir`` would), not ``mkdtemp``'s
0700, so a web server or a colleague can read them.
"""

from __future__ import annotations

import contextlib
import ctypes
import dataclasses
import errno
import os
import re
import shutil
import sys
import tempfile
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from ofc_mj.sims.base import SimResult, load_result, save_result

__all__ = [
    "Rendered",
    "clean_leftovers",
    "load_result",
    "make_folder",
    "render_figures",
    "render_result",
    "rendering",
    "run_and_render",
    "save_figures",
    "save_result",
    "write_atomically",
    "write_files",
    "write_result",
]

#: Formats every figure is saved in.
FIGURE_FORMATS = ("png", "svg")
#: Formats of a quick-size run's figures: PNG only (quick runs are for looking, and the
#: report shows PNGs; the SVGs took a third of a quick run's drawing).  ``ofc-mj plot``
#: draws every format from the saved data.
QUICK_FORMATS = ("png",)
#: Resolution of the PNG figures (a quick run's: :data:`QUICK_DPI`).
FIGURE_DPI = 120
#: Resolution of a quick-size run's PNG figures (for looking; fewer pixels to draw).
QUICK_DPI = 100
#: zlib level of the PNGs: the fastest (larger files; drawing, not encoding, is the cost).
PNG_COMPRESS_LEVEL = 1


def rendering(quick: bool, *, dpi: int = FIGURE_DPI) -> dict[str, Any]:
    """How figures of a run are rendered (keyword arguments of :func:`render_figures`):
    at quick size in :data:`QUICK_FORMATS` at :data:`QUICK_DPI`, else in
    :data:`FIGURE_FORMATS` at ``dpi`` (a figure family's full-size resolution)."""
    if quick:
        return {"formats": QUICK_FORMATS, "dpi": QUICK_DPI}
    return {"formats": FIGURE_FORMATS, "dpi": dpi}


def render_figures(figures: Mapping[str, Any], *, dpi: int = FIGURE_DPI,
                   formats: tuple[str, ...] = FIGURE_FORMATS) -> dict[str, bytes]:
    """Every figure in every one of ``formats``, as ``{file name: content}``; closes them.

    A figure is laid out once (its layout engine runs while the first format is
    drawn) and its other formats are drawn with that layout: the constrained
    layout, which measures every text, costs as much as drawing the figure.
    Plain bytes, so that a worker process can render and the parent write.
    """
    import io

    import matplotlib.pyplot as plt

    options = {"png": {"pil_kwargs": {"compress_level": PNG_COMPRESS_LEVEL}}}
    rendered: dict[str, bytes] = {}
    for name, fig in figures.items():
        try:
            for i, ext in enumerate(formats):
                buffer = io.BytesIO()
                fig.savefig(buffer, format=ext, dpi=dpi, **options.get(ext, {}))
                rendered[f"{name}.{ext}"] = buffer.getvalue()
                if i == 0:
                    fig.set_layout_engine("none")  # keep the layout just computed
        finally:
            plt.close(fig)
    return rendered


def write_files(files: Mapping[str, bytes], folder: Path) -> list[str]:
    """Write ``{file name: content}`` into ``folder``; the file names."""
    for name, content in files.items():
        (Path(folder) / name).write_bytes(content)
    return list(files)


def save_figures(figures: Mapping[str, Any], folder: Path, *,
                 dpi: int = FIGURE_DPI) -> list[str]:
    """Save every figure as PNG and SVG into ``folder``, close them; the file names."""
    return write_files(render_figures(figures, dpi=dpi), folder)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _exchange(a: Path, b: Path) -> bool:
    """Swap the paths ``a`` and ``b`` atomically; False where that is not supported."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        renameat2 = libc.renameat2
    except (OSError, AttributeError):
        return False
    AT_FDCWD, RENAME_EXCHANGE = -100, 2
    if renameat2(AT_FDCWD, os.fsencode(a), AT_FDCWD, os.fsencode(b), RENAME_EXCHANGE) == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.ENOSYS, errno.EINVAL, errno.ENOTSUP):
        return False
    raise OSError(err, os.strerror(err), str(b))


_LEFTOVER = re.compile(r"^\.(?P<name>.+)\.(?:partial|old)-(?P<pid>\d+)(?:-.*)?$")


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def clean_leftovers(out: Path) -> list[Path]:
    """Remove ``.NAME.partial-PID-*`` / ``.NAME.old-PID*`` folders of dead processes."""
    removed = []
    with contextlib.suppress(OSError):
        for p in Path(out).iterdir():
            m = _LEFTOVER.match(p.name)
            if m and p.is_dir() and not _pid_alive(int(m["pid"])):
                shutil.rmtree(p, ignore_errors=True)
                removed.append(p)
    return removed


def make_folder(path: Path) -> Path:
    """``mkdir path`` (parents too) with the umask's mode; the path."""
    Path(path).mkdir(parents=True, exist_ok=True)
    return Path(path)


def write_atomically(out: Path, name: str, fill: Callable[[Path], None]) -> Path:
    """Create or replace ``out/name`` in one atomic step once ``fill(tmp)`` succeeds."""
    out = Path(out)
    clean_leftovers(out)
    final = out / name
    tmp = Path(tempfile.mkdtemp(dir=out, prefix=f".{name}.partial-{os.getpid()}-"))
    try:
        os.chmod(tmp, 0o777 & ~_umask())
        fill(tmp)
        try:
            os.rename(tmp, final)  # a new folder (or an empty one) in one step
        except OSError as exc:
            if exc.errno not in (errno.ENOTEMPTY, errno.EEXIST, errno.EISDIR, errno.ENOTDIR):
                raise
            if not _exchange(tmp, final):
                old = out / f".{name}.old-{os.getpid()}"
                os.rename(final, old)
                os.rename(tmp, final)
                tmp = old
        # tmp now holds the previous result, or nothing
        shutil.rmtree(tmp, ignore_errors=True)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return final


def write_result(result: SimResult, out: Path, *,
                 figures: Mapping[str, bytes] | None = None) -> Path:
    """Write ``out/<result.sim>/`` (summary, data, figures) atomically; the folder.

    ``figures``: the figures already rendered (:func:`render_result`'s); default:
    drawn here from the result.
    """

    def fill(folder: Path) -> None:
        save_result(result, folder)
        write_files(render_result(result) if figures is None else figures, folder)

    return write_atomically(Path(out), result.sim, fill)


def render_result(result: SimResult) -> dict[str, bytes]:
    """The simulation's figures of ``result``, rendered (:func:`render_figures`) as its
    size asks (:func:`rendering`)."""
    from ofc_mj import plotting, sims

    with plotting.style():
        return render_figures(sims.get(result.sim).plot(result),
                              **rendering(result.size == "quick"))


@dataclasses.dataclass(frozen=True)
class Rendered:
    """A result with its figures rendered where it was computed (:func:`run_and_render`).

    ``figures`` is None when drawing them failed there (``plot_error`` says why):
    the result itself is kept, and writing it draws them again, reporting the
    failure where the result is written.
    """

    result: SimResult
    figures: dict[str, bytes] | None
    plot_error: str | None = None


def run_and_render(name: str, config: Any, seed: int, engine: str,
                   check_memory: bool = True) -> Rendered:
    """Run registered simulation ``name`` and render its figures: an executor piece, so
    that the figures are drawn in the workers, in parallel, and the parent only writes."""
    from ofc_mj.sims.framework import run_named

    result = run_named(name, config, seed, engine, check_memory)
    try:
        figures = render_result(result)
    except Exception as exc:  # the result is kept: writing it reports the failure
        return Rendered(result, None, f"{type(exc).__name__}: {exc}")
    return Rendered(result, figures)
