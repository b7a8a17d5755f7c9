"""The learning curve: two panels, a third with a curriculum, its tolerance when tightened."""

from __future__ import annotations

from lookahead_cli.plots.training import plot_learning_curve


def _rows(tolerance: bool) -> list[dict]:
    rows = []
    for k in range(6):
        row = {"step": 1000 * k, "episode_reward": float(k), "consecutive_successes": 0.1 * k,
               "curriculum_stage": 0.0, "curriculum_max_angle": 0.4 + 0.2 * (k // 2)}
        if tolerance:
            row["curriculum_tolerance"] = 0.25 * 0.8 ** (k // 2)
        rows.append(row)
    return rows


def test_curves_with_and_without_a_tolerance_schedule(tmp_path):
    import matplotlib.image as mpimg

    for tolerance in (False, True):
        path = plot_learning_curve(_rows(tolerance), tmp_path / f"c{tolerance}.png", "t")
        assert path is not None and path.stat().st_size > 1000
        image = mpimg.imread(path)
        assert image.shape[0] > image.shape[1]  # three panels, stacked
    assert plot_learning_curve([{"step": 1}], tmp_path / "none.png") is None


def test_a_schedules_option_is_drawn_on_a_second_axis(tmp_path):
    import matplotlib.image as mpimg

    rows = _rows(False)
    scheduled = [{**r, "curriculum_rounding": 0.5 - 0.1 * (r["step"] // 2000),
                  "curriculum_schedule_share": 0.2} for r in rows]
    plain = plot_learning_curve(rows, tmp_path / "plain.png", "t")
    drawn = plot_learning_curve(scheduled, tmp_path / "scheduled.png", "t")
    a, b = mpimg.imread(plain), mpimg.imread(drawn)
    assert a.shape == b.shape and (abs(a - b) > 0.1).any()
