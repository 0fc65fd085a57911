"""Figure functions (issue 4, item 4): each writes a non-empty image with four panels."""

from pathlib import Path

import numpy as np
import pytest

from jaxelbow.report import figures
from jaxelbow.formats.dataset import ResponseSet, read_corridors
from jaxelbow.errors import InputError
from jaxelbow.models.elbow.presets import CONDITION_LABELS, CONDITIONS, PAPER_CORA

VV = Path(__file__).resolve().parent.parent / "data" / "virtual_volunteers"
LABEL = "(synthetic virtual volunteers)"


@pytest.fixture(scope="module")
def corridors():
    return read_corridors(VV / "corridors_SYNTHETIC.csv")


@pytest.fixture(scope="module")
def small():
    t = np.linspace(0, 1, 31)
    return ResponseSet.from_traces({(1, c, k): (t, -0.05 * (i + 1) * np.sin(np.pi * t) * (1 + 0.05 * k))
                                    for i, c in enumerate(CONDITIONS) for k in (1, 2)})


def _check(fig, path):
    assert path.is_file() and path.stat().st_size > 10_000
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert len(fig.axes) == 4
    titles = [ax.get_title() for ax in fig.axes]
    for cond, title in zip(CONDITIONS, titles):
        assert title.startswith(CONDITION_LABELS[cond])
    assert all("[mm]" in ax.get_ylabel() for ax in fig.axes[::2]) and all("[ms]" in ax.get_xlabel() for ax in fig.axes[2:])


def test_plot_trials(tmp_path, small):
    path = tmp_path / "fig2.png"
    fig = figures.plot_trials(path, small, 1, label=LABEL)
    _check(fig, path)
    assert LABEL in fig._suptitle.get_text()
    assert len(fig.axes[0].get_lines()) >= 2  # trial 1 and trial 2
    with pytest.raises(InputError, match="subject 9"):
        figures.plot_trials(tmp_path / "x.png", small, 9)


def test_plot_corridors(tmp_path, corridors, small):
    path = tmp_path / "fig3.png"
    fig = figures.plot_corridors(path, corridors, label=LABEL, responses=small)
    _check(fig, path)
    assert LABEL in fig._suptitle.get_text()


def test_plot_simulation_vs_test(tmp_path, corridors):
    sims = {c: (corridors[c].time, 0.9 * corridors[c].mean) for c in CONDITIONS}
    scores = {c: 0.9 + 0.01 * i for i, c in enumerate(CONDITIONS)}
    path = tmp_path / "fig5.png"
    fig = figures.plot_simulation_vs_test(path, sims, corridors, scores, paper_cora=PAPER_CORA, label=LABEL)
    _check(fig, path)
    assert "CORA = 0.900 (paper, vs its volunteers: 0.916)" in fig.axes[0].get_title()
    with pytest.raises(InputError, match="open_eye_tensed"):
        figures.plot_simulation_vs_test(tmp_path / "x.png", {}, corridors, scores)
    assert not (tmp_path / "x.png").exists()
