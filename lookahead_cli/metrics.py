"""Summary statistics for evaluation tables: means and Student-t confidence intervals.

No scipy here (the core imports only numpy, torch and the stdlib): the Student t
quantile is computed exactly from the regularised incomplete beta function, which is
evaluated with its continued fraction (modified Lentz method), and inverted by bisection.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np


def _betacf(a: float, b: float, x: float) -> float:
    """The continued fraction of the incomplete beta function (modified Lentz)."""
    tiny = 1e-300
    qab, qap, qam = a + b, a + 1.0, a - 1.0
    c, d = 1.0, 1.0 - qab * x / qap
    d = 1.0 / (d if abs(d) > tiny else tiny)
    h = d
    for m in range(1, 500):
        m2 = 2 * m
        aa = m * (b - m) * x / ((qam + m2) * (a + m2))
        d = 1.0 + aa * d
        d = 1.0 / (d if abs(d) > tiny else tiny)
        c = 1.0 + aa / c
        c = c if abs(c) > tiny else tiny
        h *= d * c
        aa = -(a + m) * (qab + m) * x / ((a + m2) * (qap + m2))
        d = 1.0 + aa * d
        d = 1.0 / (d if abs(d) > tiny else tiny)
        c = 1.0 + aa / c
        c = c if abs(c) > tiny else tiny
        delta = d * c
        h *= delta
        if abs(delta - 1.0) < 1e-15:
            break
    return h


def betainc(a: float, b: float, x: float) -> float:
    """The regularised incomplete beta function ``I_x(a, b)`` for ``0 <= x <= 1``."""
    if x <= 0.0:
        return 0.0
    if x >= 1.0:
        return 1.0
    log_front = (
        math.lgamma(a + b) - math.lgamma(a) - math.lgamma(b)
        + a * math.log(x) + b * math.log1p(-x)
    )
    front = math.exp(log_front)
    if x < (a + 1.0) / (a + b + 2.0):
        return front * _betacf(a, b, x) / a
    return 1.0 - front * _betacf(b, a, 1.0 - x) / b


def t_cdf(t: float, df: float) -> float:
    """The cumulative distribution function of Student's t with ``df`` degrees of freedom."""
    x = df / (df + t * t)
    tail = 0.5 * betainc(df / 2.0, 0.5, x)
    return 1.0 - tail if t >= 0 else tail


def t_quantile(p: float, df: float) -> float:
    """The ``p`` quantile of Student's t with ``df`` degrees of freedom.

    Args:
        p: probability in ``(0, 1)``.
        df: degrees of freedom, ``> 0``.

    Raises:
        ValueError: for ``p`` outside ``(0, 1)`` or ``df <= 0``.
    """
    if not 0.0 < p < 1.0:
        raise ValueError(f"p must be in (0, 1), got {p}")
    if df <= 0:
        raise ValueError(f"df must be positive, got {df}")
    if p < 0.5:
        return -t_quantile(1.0 - p, df)
    lo, hi = 0.0, 1.0
    while t_cdf(hi, df) < p:
        lo, hi = hi, hi * 2.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if t_cdf(mid, df) < p:
            lo = mid
        else:
            hi = mid
        if hi - lo < 1e-12 * max(1.0, hi):
            break
    return 0.5 * (lo + hi)


def mean_ci95(values: Sequence[float] | np.ndarray) -> tuple[float, float | None, float | None]:
    """Mean and two-sided 95% Student-t confidence interval of the mean.

    Returns:
        ``(mean, low, high)``; ``low`` and ``high`` are ``None`` with fewer than two
        values (the interval is undefined), and ``mean`` is NaN with none.
    """
    x = np.asarray(values, dtype=np.float64).ravel()
    n = x.size
    if n == 0:
        return float("nan"), None, None
    mean = float(x.mean())
    if n < 2:
        return mean, None, None
    sem = float(x.std(ddof=1)) / math.sqrt(n)
    half = t_quantile(0.975, n - 1) * sem
    return mean, mean - half, mean + half


# --------------------------------------------------------------------------- tables

#: Columns of the evaluation table: (header, row key).
TABLE_COLUMNS: tuple[tuple[str, str], ...] = (
    ("Average Reward", "average_reward"),
    ("Consecutive Successes", "consecutive_successes"),
    ("Average Episode Length", "episode_length"),
    ("Timesteps / Success", "timesteps_per_success"),
    ("Runtime / Success (s)", "runtime_per_success_s"),
    ("s / step (1 env)", "seconds_per_step"),
)


def _num(value: float | None, digits: int = 3, none: str = "inf") -> str:
    if value is None:
        return none
    if isinstance(value, float) and math.isnan(value):
        return "nan"
    return f"{value:.{digits}f}"


def format_mean_ci(cell: dict, digits: int = 3) -> str:
    """``mean ± half-width`` (the paper's style) of ``{"mean", "ci95": [lo, hi]}``."""
    lo, hi = cell["ci95"]
    if lo is None or hi is None:
        return f"{_num(cell['mean'], digits)} (n=1)"
    return f"{_num(cell['mean'], digits)} ± {_num((hi - lo) / 2.0, digits)}"


def rows_markdown(rows: Sequence[dict], label_keys: Sequence[str] = ("object", "method")) -> str:
    """The evaluation rows as a Markdown table (the paper's columns).

    Timesteps and runtime per success show ``inf`` when no goal was reached, and ``-``
    when the runtime was not measured.
    """
    head = ["Run"] + [h for h, _ in TABLE_COLUMNS]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for row in rows:
        label = " ".join(str(row.get(k)) for k in label_keys if row.get(k) is not None)
        cells = [label]
        for _, key in TABLE_COLUMNS:
            value = row.get(key)
            if key == "average_reward":
                cells.append(format_mean_ci(value))
            elif key == "runtime_per_success_s":
                unmeasured = row.get("seconds_per_step") is None
                cells.append("-" if unmeasured else _num(value, 3))
            elif key == "seconds_per_step":
                cells.append(_num(value, 4, none="-"))
            else:
                cells.append(_num(value, 1 if key != "timesteps_per_success" else 3))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


#: Flat columns of the evaluation CSV.
CSV_COLUMNS = (
    "method", "object", "actuation", "episodes", "average_reward_mean",
    "average_reward_ci95_low", "average_reward_ci95_high", "consecutive_successes",
    "episode_length", "fall_rate", "timesteps_per_success", "runtime_per_success_s",
    "seconds_per_step", "controller_seconds_per_step",
)


def rows_csv(rows: Sequence[dict], extra: Sequence[str] = ()) -> str:
    """The evaluation rows as CSV text (empty cells where a value is undefined)."""
    import csv
    import io

    columns = list(CSV_COLUMNS) + [c for c in extra if c not in CSV_COLUMNS]
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=columns, extrasaction="ignore", lineterminator="\n")
    writer.writeheader()
    for row in rows:
        flat = dict(row)
        flat["average_reward_mean"] = row["average_reward"]["mean"]
        flat["average_reward_ci95_low"], flat["average_reward_ci95_high"] = row[
            "average_reward"]["ci95"]
        writer.writerow({k: ("" if flat.get(k) is None else flat.get(k)) for k in columns})
    return buf.getvalue()
