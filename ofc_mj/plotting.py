"""Figure style and small drawing helpers shared by the simulations.

Plotting is kept apart from computing: simulation ``plot`` functions draw from
saved result data only.  Every figure states which engine it shows.
"""

from __future__ import annotations

import contextlib
from importlib import resources

__all__ = ["ENGINE_LABEL", "engine_note", "engines_label", "new_figure", "style"]

ENGINE_LABEL = {"linear": "linear model", "mujoco": "MuJoCo physics"}


@contextlib.contextmanager
def style():
    """Context in which figures use the package's matplotlib style."""
    import matplotlib.pyplot as plt

    with resources.as_file(resources.files("ofc_mj") / "ofc_mj.mplstyle") as path:
        with plt.style.context(str(path)):
            yield


def new_figure(*args, **kwargs):
    """``plt.subplots`` in the package style (figures keep the style once made)."""
    import matplotlib.pyplot as plt

    with style():
        return plt.subplots(*args, **kwargs)


def engine_note(fig, engine: str, extra: str = "") -> None:
    """Write which engine a figure shows in its bottom-right corner.

    Under a constrained layout, room is kept below the axes so that the note
    never overlaps an axis label.
    """
    layout = fig.get_layout_engine()
    if layout is not None and hasattr(layout, "set"):
        layout.set(rect=(0, 0.035, 1, 0.965))
    label = ENGINE_LABEL.get(engine, engine)
    fig.text(0.995, 0.005, f"engine: {label}{(' | ' + extra) if extra else ''}",
             ha="right", va="bottom", fontsize=7, color="0.4")


def engines_label(engines, where=("left", "right")) -> str:
    """"linear model (left), MuJoCo physics (right)": which panel shows which engine."""
    labels = [ENGINE_LABEL.get(e, e) for e in engines]
    if len(labels) == 1:
        return labels[0]
    return ", ".join(f"{lab} ({side})" for lab, side in zip(labels, where, strict=False))
