"""agents.metrics: the one metrics.csv schema, written by the trainer and read by plot."""
import math

import pytest

from agents.metrics import METRICS_HEADER, MetricsError, format_row, header_line, kept_rows, read_metrics


def _row(ep, **kw):
    values = dict(episode=ep, steps=10, total_steps=10 * ep, episode_return=1.5, outcome="captured", success=True,
                  success_rate=0.5, critic_loss=None, actor_loss=0.25, wall_time=1.23456)
    values.update(kw)
    return format_row(**values)


def test_round_trip(tmp_path):
    (tmp_path / "metrics.csv").write_text(header_line() + _row(1) + _row(2, outcome="timeout", success=False))
    m = read_metrics(tmp_path)
    assert set(m) == set(METRICS_HEADER)
    assert list(m["episode"]) == [1, 2] and list(m["outcome"]) == ["captured", "timeout"]
    assert math.isnan(m["critic_loss"][0]) and m["actor_loss"][0] == 0.25 and m["wall_time"][0] == 1.235


def test_row_has_one_cell_per_column():
    assert len(_row(1).rstrip("\n").split(",")) == len(METRICS_HEADER)


def test_kept_rows_drop_later_and_malformed(tmp_path):
    p = tmp_path / "metrics.csv"
    p.write_text(header_line() + _row(1) + _row(2) + "3,garbage\n" + _row(3))
    assert [r[0] for r in kept_rows(p, 2)] == ["1", "2"]


@pytest.mark.parametrize("text, match", [("a,b\n", "header must be exactly"),
                                         (header_line() + "1,2\n", "expected 10 fields"),
                                         ("", "empty file")])
def test_bad_files_name_the_problem(tmp_path, text, match):
    (tmp_path / "metrics.csv").write_text(text)
    with pytest.raises(MetricsError, match=match):
        read_metrics(tmp_path)


def test_missing_dir_and_file(tmp_path):
    with pytest.raises(MetricsError, match="not a directory"):
        read_metrics(tmp_path / "nope")
    with pytest.raises(MetricsError, match="no metrics.csv"):
        read_metrics(tmp_path)
