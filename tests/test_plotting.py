"""Figures: literal titles naming scenario, estimator and τ; legends of what is drawn."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import matplotlib.pyplot as plt
import pytest
from matplotlib.colors import to_hex
from matplotlib.figure import Figure

from pacs import load_scenario
from pacs.cli import main
from pacs.core.sim import run_trial
from pacs.gate.domain import GateDomain
from pacs.plotting import (
    check_image_path,
    image_formats,
    plot_sweep,
    plot_table1,
    run_figure,
    timing_figure,
)

MATHTEXT = r"$\frac{$ 50% _odd_ ^name^"
SCEN = dataclasses.replace(load_scenario(), name=MATHTEXT)


def rows() -> list[dict[str, float]]:
    """Summary rows of the shape :func:`pacs.experiments.summarise` gives."""
    out = []
    for p0 in (0.3, 0.7):
        for tau in (1e-4, 1e-2):
            row: dict[str, float] = {"p0": p0, "node_time": tau}
            for mode in ("awp", "pwa", "both"):
                row |= {f"{mode}_mean": 1.0, f"{mode}_ci95": 0.1, f"{mode}_max": 2.0}
            row |= {"both_hidden_share": 0.5, "planning_share_sequential": 0.1}
            out.append(row)
    return out


def drawn_colours(fig: Figure) -> set[str]:
    """Hex colours of every line, marker and collection drawn in the first axes."""
    ax = fig.axes[0]
    colours: set[str] = set()
    for line in ax.lines:
        colours |= {to_hex(line.get_color()), to_hex(line.get_markeredgecolor())}
    for coll in ax.collections:
        colours |= {to_hex(c) for c in coll.get_edgecolors()}
        colours |= {to_hex(c) for c in coll.get_facecolors()}
    return colours


def legend_colours(fig: Figure) -> list[tuple[str, str]]:
    legend = fig.axes[0].get_legend()
    out = []
    for h in legend.legend_handles:
        if hasattr(h, "get_linestyle") and hasattr(h, "get_markeredgecolor"):
            col = h.get_color() if h.get_linestyle() not in ("None", "none") else None
            col = col or (h.get_markeredgecolor() if h.get_marker() != "X" else h.get_color())
        else:
            col = h.get_facecolor()
        out.append((h.get_label(), to_hex(col)))
    return out


@pytest.mark.parametrize(("mode", "seed", "tau"), [("both", 1, 5e-4), ("awp", 2, 1e-2)])
def test_run_and_timing_titles_and_legends(mode: str, seed: int, tau: float) -> None:
    s = SCEN.replace(planner={"node_time": tau, "improvement": "optimistic"})
    trial = run_trial(GateDomain(s), mode, seed)
    for fig in (run_figure(s, trial), timing_figure(trial, scenario=s)):
        title = fig.axes[0].get_title()
        assert MATHTEXT in title and "estimator optimistic" in title
        assert f"τ = {tau:g} s/node" in title
        fig.canvas.draw()  # the literal `$\frac{$` must not reach the mathtext parser
        drawn = drawn_colours(fig)
        pairs = legend_colours(fig)
        assert pairs
        for label, col in pairs:
            assert col in drawn, (label, col, drawn)
        plt.close(fig)


def test_table1_and_sweep_figures_draw_a_mathtext_name(tmp_path: Path) -> None:
    plot_table1(rows()[::2], tmp_path / "t.png", "3 trials", scenario=SCEN)
    plot_sweep(rows(), tmp_path / "s.svg", scenario=SCEN)
    assert (tmp_path / "t.png").read_bytes()[:4] == b"\x89PNG"
    assert (tmp_path / "s.svg").read_text().lstrip().startswith("<?xml")


def test_cli_draws_a_scenario_named_with_mathtext(capsys, tmp_path: Path) -> None:
    toml = tmp_path / "s.toml"
    code = main(["scenario", "show", "miura-shirai"])
    text = capsys.readouterr().out
    assert code == 0
    toml.write_text(text.replace('name = "miura-shirai"', "name = '$\\frac{$'"))
    plot, timing = tmp_path / "r.png", tmp_path / "t.pdf"
    argv = ["run", "--scenario", str(toml), "--plot", str(plot), "--timing", str(timing)]
    assert main(argv) == 0
    assert plot.read_bytes()[:4] == b"\x89PNG" and timing.read_bytes()[:4] == b"%PDF"


@pytest.mark.parametrize("path", ["out.xyz", "noext", "dir.d/noext", "x."])
def test_unsupported_or_missing_suffix_is_refused(path: str) -> None:
    with pytest.raises(ValueError, match=r"suffix|format"):
        check_image_path(path)


@pytest.mark.parametrize("path", ["a.png", "b.PDF", "c.svg"])
def test_supported_formats_pass(path: str) -> None:
    check_image_path(path)
    assert {"png", "pdf", "svg"} <= set(image_formats())
