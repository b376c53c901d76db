"""Rendering figures into files: both formats, one layout per figure, in a worker or here."""

from __future__ import annotations

import os

import matplotlib
import pytest
from matplotlib.layout_engine import ConstrainedLayoutEngine

from ofc_mj import sims
from ofc_mj.sims import store

matplotlib.use("Agg")


@pytest.fixture
def fake(monkeypatch):
    monkeypatch.syspath_prepend(os.path.dirname(__file__))
    import fake_sim

    sims.register(fake_sim.SPEC)
    yield fake_sim
    sims.unregister("fake")


def _figures(k):
    import matplotlib.pyplot as plt

    figures = {}
    for i in range(k):
        fig, axes = plt.subplots(1, 2, layout="constrained")
        axes[0].plot([0, 1], [i, 2 * i], label="a line")
        axes[0].set_xlabel("time (s)")
        axes[1].legend(*axes[0].get_legend_handles_labels())
        figures[f"f{i}"] = fig
    return figures


def test_every_figure_is_rendered_in_every_format():
    files = store.render_figures(_figures(2))
    assert sorted(files) == ["f0.png", "f0.svg", "f1.png", "f1.svg"]
    assert all(files[f"f{i}.png"].startswith(b"\x89PNG\r\n\x1a\n") for i in range(2))
    assert all(b"<svg" in files[f"f{i}.svg"][:2000] for i in range(2))


def test_each_figure_is_laid_out_once_for_all_formats(monkeypatch):
    calls = []
    execute = ConstrainedLayoutEngine.execute

    def counted(self, fig):
        calls.append(fig)
        return execute(self, fig)

    monkeypatch.setattr(ConstrainedLayoutEngine, "execute", counted)
    figures = _figures(3)
    store.render_figures(figures)
    assert len(calls) == 3 and {id(f) for f in calls} == {id(f) for f in figures.values()}


def test_figures_are_closed_even_when_drawing_fails():
    import matplotlib.pyplot as plt

    plt.close("all")
    good, bad = _figures(2).values()
    bad.axes[0].text(0, 0, "$\\frac{$")  # unparsable mathtext: drawing raises
    with pytest.raises(ValueError):
        store.render_figures({"good": good, "bad": bad})
    assert plt.get_fignums() == []


def test_save_figures_writes_what_render_figures_returns(tmp_path):
    written = store.save_figures(_figures(1), tmp_path)
    assert sorted(written) == ["f0.png", "f0.svg"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f0.png", "f0.svg"]


def test_run_and_render_returns_the_result_with_its_figures(fake):
    rendered = store.run_and_render("fake", fake.Config.quick(), 0, "linear", False)
    assert rendered.plot_error is None
    assert sorted(rendered.figures) == ["hist.png"]  # quick size: PNG only
    assert rendered.result.sim == "fake" and rendered.result.config["n_trials"] == 5
    rendered = store.run_and_render("fake", fake.Config(), 0, "linear", False)
    assert sorted(rendered.figures) == ["hist.png", "hist.svg"]


def test_run_and_render_keeps_the_result_when_its_figures_fail(fake):
    rendered = store.run_and_render("fake", fake.Config(5, True), 0, "linear", False)
    assert rendered.figures is None and "plot failed on purpose" in rendered.plot_error
    assert rendered.result.data["x"].shape == (5,)


def test_write_result_writes_rendered_figures_as_given(tmp_path, fake):
    rendered = store.run_and_render("fake", fake.Config.quick(), 0, "linear", False)
    folder = store.write_result(rendered.result, tmp_path, figures={"hist.png": b"given"})
    assert (folder / "hist.png").read_bytes() == b"given"
    assert sorted(p.name for p in folder.iterdir()) == ["data.npz", "hist.png", "summary.json"]
