"""Figures draw long curves from their envelope (cosim.analysis.plotting.drawn_points): the same
picture, a fraction of the points."""

from __future__ import annotations

import io

import numpy as np
import pytest

from cosim.analysis.plotting import _MOST_POINTS, drawn_points, pyplot


def _signals(n: int) -> list[np.ndarray]:
    """Long signals of the kinds the paper records: smooth, chattering, with spikes, steps, noise."""
    rng = np.random.default_rng(29)
    t = np.linspace(0.0, 50.0, n)
    spikes = np.zeros(n)
    spikes[rng.integers(0, n, 7)] = rng.normal(0, 5, 7)
    return [np.sin(t), np.sign(np.sin(40 * t)) * 0.01, spikes, np.where(t > 17.3, 2.0, -1.0), rng.normal(size=n)]


def test_a_short_curve_is_drawn_whole():
    x = np.arange(100.0)
    y = np.cos(x)
    xs, ys = drawn_points(x, y)
    assert np.array_equal(xs, x) and np.array_equal(ys, y)


@pytest.mark.parametrize("n", [_MOST_POINTS + 1, 50_001, 145_001])
def test_a_long_curve_keeps_its_ends_and_every_bins_extremes(n):
    t = np.linspace(0.0, 50.0, n)
    for y in _signals(n):
        xs, ys = drawn_points(t, y)
        assert xs.size <= _MOST_POINTS
        assert xs[0] == t[0] and xs[-1] == t[-1] and np.all(np.diff(xs) > 0)
        assert ys.max() == y.max() and ys.min() == y.min()
        edges = np.linspace(0, n, _MOST_POINTS // 4 + 1).astype(int)
        for a, b in zip(edges[:-1], edges[1:]):  # each bin's range is drawn
            inside = ys[(xs >= t[a]) & (xs <= t[b - 1])]
            assert inside.max() == y[a:b].max() and inside.min() == y[a:b].min()


def test_a_path_against_a_non_monotone_x_keeps_every_kth_point_and_the_last():
    s = np.linspace(0, 20 * np.pi, 30_001)
    xs, ys = drawn_points(np.cos(s), np.sin(s))
    assert xs.size <= _MOST_POINTS + 1 and xs[-1] == np.cos(s[-1]) and ys[0] == 0.0


def test_the_envelope_draws_the_same_picture_as_every_point():
    plt = pyplot()
    t = np.linspace(0.0, 50.0, 145_001)
    images = []
    for thin in (False, True):
        fig, ax = plt.subplots(figsize=(6, 2.8))
        for y in _signals(t.size):
            ax.plot(*(drawn_points(t, y) if thin else (t, y)))
        buffer = io.BytesIO()
        fig.savefig(buffer, format="raw", dpi=110)
        plt.close(fig)
        images.append(np.frombuffer(buffer.getvalue(), dtype=np.uint8).astype(int))
    differs = np.mean(np.abs(images[0] - images[1]) > 64)
    assert differs < 1e-3  # measured on the paper's three figures: 6e-6 of the pixels
