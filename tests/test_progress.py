"""Progress bars: silent off a terminal, counted in batches by Ticker."""

from __future__ import annotations

import io

from rich.console import Console

from counter_cli import progress


def test_track_yields_everything_without_a_terminal():
    assert list(progress.track(range(5), "work")) == [0, 1, 2, 3, 4]


def test_ticker_counts_batches_and_shows_a_bar_once_past_its_delay(monkeypatch):
    monkeypatch.setattr(progress, "stderr_console", Console(file=io.StringIO(),
                                                            force_terminal=True))
    with progress.Ticker("steps", 10, delay_s=-1.0) as bar:
        bar.advance(3)
        assert bar._progress is not None  # past its delay: shown from the first batch on
        bar.advance(7)
        task = bar._progress.tasks[0]
        assert (task.completed, task.total, bar.completed) == (10, 10, 10)


def test_ticker_is_silent_when_progress_is_off():
    progress.set_enabled(False)
    try:
        with progress.Ticker("steps", 4, delay_s=-1.0) as bar:
            bar.advance(4)
            assert bar._progress is None and bar.completed == 4
    finally:
        progress.set_enabled(True)
