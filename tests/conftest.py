"""Shared test fixtures: headless matplotlib, golden ``kalman_lqg.m`` data from tests/data."""

import json
import pathlib

import matplotlib
import numpy as np
import pytest

matplotlib.use("Agg")

DATA = pathlib.Path(__file__).parent / "data"
GOLDEN = sorted(p.stem for p in DATA.glob("*.json"))


def _load_golden(name: str):
    """(Problem, outputs) for tests/data/<name>.json; a scalar 0 input means "absent"."""
    from ofc_mj.problem import Problem

    record = json.loads((DATA / f"{name}.json").read_text())
    inp = record["inputs"]

    def arr(key):
        a = np.array(inp[key], dtype=float)
        return None if a.ndim == 0 and a == 0 else a

    problem = Problem(
        arr("A"), arr("B"), arr("H"), arr("Q"), arr("R"),
        C=arr("C"), C0=arr("C0"), D=arr("D"), D0=arr("D0"), E0=arr("E0"),
        x1=arr("X1"), S1=arr("S1"),
    )  # fmt: skip
    return problem, record["outputs"]


@pytest.fixture
def golden():
    """Loader: ``golden(name) -> (Problem, outputs)`` for a file of tests/data."""
    return _load_golden


# ----------------------------------------------------------------- simulation results, once
_SIM_RESULTS: dict = {}


def quick_result(name: str):
    """The quick-size result of registered simulation ``name`` (seed 0, both engines).

    Computed once per test session and shared by the generic battery
    (tests/test_sims.py) and the per-simulation tests.
    """
    if name not in _SIM_RESULTS:
        from ofc_mj import sims

        spec = sims.get(name)
        _SIM_RESULTS[name] = spec.run(spec.config.quick(), seed=0, engine="both")
    return _SIM_RESULTS[name]


@pytest.fixture
def sim_result():
    """Loader: ``sim_result(name) -> SimResult`` at quick size, seed 0 (cached per session)."""
    return quick_result


# ----------------------------------------------------------------- figures
def assert_drawn_inside(fig, what: str, tol_in: float = 0.02) -> None:
    """Everything of ``fig`` lies on its canvas: figures are saved at their own size
    (no tight bounding box), so a title or legend beyond the canvas would be cut."""
    fig.canvas.draw()
    box, page = fig.get_tightbbox(fig.canvas.get_renderer()), fig.bbox_inches
    over = {"left": -box.x0, "bottom": -box.y0, "right": box.x1 - page.x1,
            "top": box.y1 - page.y1}
    cut = {side: round(v, 3) for side, v in over.items() if v > tol_in}
    assert not cut, f"{what}: drawn beyond the figure by {cut} inches"
