"""Figures: the expected axes, every axis labelled with a unit, files written and non-empty."""

from __future__ import annotations

import re

import pytest
from matplotlib.collections import PolyCollection

from gripwatch.detection.detector import detect, true_events
from gripwatch.report import figures as F

UNIT = re.compile(r"\[[^\]]+\]|\([^)]+\)")
EXPECTED_AXES = {"attitude": 4, "velocities": 4, "fx": 4, "fy": 4, "fz": 4, "friction": 4,
                 "events": 5}


def _check_labels(fig, name):
    axes = fig.axes
    assert len(axes) == EXPECTED_AXES[name], name
    for ax in axes:
        label = ax.get_ylabel()
        assert UNIT.search(label), f"{name}: y label {label!r} has no unit"
        assert ax.has_data(), f"{name}: an empty axis ({label})"
    bottom = [ax for ax in axes if ax.get_xlabel()]
    assert bottom and all(ax.get_xlabel() == "time t [s]" for ax in bottom)
    # shared time axis: every axis has the same x limits
    lims = {tuple(round(v, 9) for v in ax.get_xlim()) for ax in axes}
    assert len(lims) == 1, name


@pytest.fixture(scope="module")
def figs(brake_log, brake_estimate):
    return F.make_figures(brake_log, brake_estimate, detect(brake_estimate),
                          true_events=true_events(brake_log))


def test_all_figures_labelled_with_units(figs):
    assert set(figs) == set(F.FIGURE_NAMES)
    for name, fig in figs.items():
        _check_labels(fig, name)
        assert fig.legends, f"{name}: no legend"


def test_wheel_colours_fixed(figs):
    fx = figs["fx"]
    for ax, w in zip(fx.axes, ("fl", "fr", "rl", "rr"), strict=True):
        colours = {line.get_color() for line in ax.get_lines()}
        assert F.WHEEL_COLORS[w] in colours
        assert all(F.WHEEL_COLORS[o] not in colours for o in F.WHEEL_COLORS if o != w)


def test_bands_only_with_std(brake_log, brake_estimate, brake_estimate_no_std):
    with_std = F.wheel_force_figure(brake_log, brake_estimate, "fz")
    without = F.wheel_force_figure(brake_log, brake_estimate_no_std, "fz")
    assert all(any(isinstance(c, PolyCollection) for c in ax.collections)
               for ax in with_std.axes)
    assert not any(isinstance(c, PolyCollection) for ax in without.axes for c in ax.collections)


def test_real_log_without_truth(brake_log, brake_estimate_no_std):
    real = brake_log[[c for c in brake_log.columns if not c.startswith("true_")]]
    figs = F.make_figures(real, brake_estimate_no_std, detect(brake_estimate_no_std))
    for name, fig in figs.items():
        _check_labels(fig, name)
    # no truth in the log: no truth line drawn anywhere
    assert not any(line.get_label() == "truth" for fig in figs.values() for ax in fig.axes
                   for line in ax.get_lines())
    assert F.make_figures(None, brake_estimate_no_std)["attitude"].axes


def test_save_png_and_svg(tmp_path, figs):
    paths = F.save_figures({"fz": figs["fz"], "events": figs["events"]}, tmp_path / "out")
    for name, (png, svg) in paths.items():
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000
        text = svg.read_text()
        assert "<svg" in text and len(text) > 10_000, name
    assert not list((tmp_path / "out").glob(".*tmp*"))  # atomic: no leftovers
    # the layout is computed for the first format and kept for the others; the figure gets
    # its own layout engine back
    for name in ("fz", "events"):
        assert type(figs[name].get_layout_engine()).__name__ == "ConstrainedLayoutEngine"


def test_bad_component():
    with pytest.raises(ValueError, match="component"):
        F.wheel_force_figure(None, None, "fw")


def test_one_figure_by_name(brake_log, brake_estimate):
    fig = F.make_figure("fz", brake_log, brake_estimate)
    assert fig.axes and "N" in fig.axes[0].get_ylabel()
    with pytest.raises(ValueError, match="no figure 'fw'"):
        F.make_figure("fw", brake_log, brake_estimate)
