"""Grids on the command line: ``0.5..32``, ``0.5,1,2`` and ``0.8..1.2:5``.

The three accepted forms (:data:`GRID_FORMS` is the text shown in ``--help`` and in
errors):

* ``START..STOP``: the geometric grid ``START, 2*START, 4*START, ...`` up to ``STOP``
  (the paper's density multipliers ``0.5..32`` are 0.5, 1, 2, 4, 8, 16, 32);
* ``START..STOP:COUNT``: ``COUNT`` evenly spaced values from ``START`` to ``STOP``, both
  included (``0.8..1.2:5`` is 0.8, 0.9, 1, 1.1, 1.2);
* ``A,B,C``: exactly these values, in this order (one value alone is a list of one).
"""

from __future__ import annotations

import math

from ..errors import UserError

#: The accepted forms, as ``--help`` and every grid error show them.
GRID_FORMS = (
    "START..STOP (factor-2 geometric, e.g. 0.5..32 = 0.5,1,2,4,8,16,32), "
    "START..STOP:COUNT (COUNT evenly spaced values, e.g. 0.8..1.2:5) "
    "or A,B,C (an explicit list)"
)

#: Most values a grid may expand to (a typo like ``1..1e9:1e9`` is an error, not a hang).
MAX_VALUES = 10_000

#: Relative slack when comparing a geometric step with ``STOP`` (``0.1..0.8`` ends on 0.8).
_REL_TOL = 1e-9


def _tidy(value: float) -> float:
    """``value`` rounded to 12 significant digits (``0.8 + 0.1`` prints as ``0.9``)."""
    if value == 0.0 or not math.isfinite(value):
        return value
    return float(f"{value:.12g}")


def _number(text: str, flag: str, spec: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise UserError(
            f"{flag} {spec!r}: {text.strip()!r} is not a number; accepted forms: {GRID_FORMS}"
        ) from None
    if not math.isfinite(value):
        raise UserError(f"{flag} {spec!r}: {text.strip()!r} is not a finite number")
    return value


def _bad(flag: str, spec: str, why: str) -> UserError:
    return UserError(f"{flag} {spec!r}: {why}; accepted forms: {GRID_FORMS}")


def parse_grid(
    spec: str,
    flag: str = "grid",
    integer: bool = False,
    positive: bool = False,
) -> list[float] | list[int]:
    """The values a grid expression stands for.

    Args:
        spec: the expression (see the module docstring).
        flag: the option's name, for error messages (``--density``).
        integer: every value must be a whole number; they are returned as ``int``.
        positive: every value must be greater than zero.

    Returns:
        The values, in grid order (ascending for ranges, as given for lists).

    Raises:
        UserError: a malformed expression, a non-number, a repeated value, an empty or
            descending range, a value that breaks ``integer`` / ``positive``, or more
            than :data:`MAX_VALUES` values. The message is one line that shows the
            accepted forms.
    """
    text = str(spec).strip()
    if not text:
        raise _bad(flag, spec, "empty grid")
    if ".." in text:
        values = _parse_range(text, flag, spec)
    else:
        parts = text.split(",")
        if any(not p.strip() for p in parts):
            raise _bad(flag, spec, "empty item in the list")
        values = [_number(p, flag, spec) for p in parts]
        seen: set[float] = set()
        for v in values:
            if v in seen:
                raise _bad(flag, spec, f"{v:g} is listed twice")
            seen.add(v)
    if positive:
        for v in values:
            if v <= 0:
                raise _bad(flag, spec, f"values must be greater than 0 (got {v:g})")
    if integer:
        ints: list[int] = []
        for v in values:
            if v != math.floor(v):
                raise _bad(flag, spec, f"values must be whole numbers (got {v:g})")
            ints.append(int(v))
        return ints
    return values


def _parse_range(text: str, flag: str, spec: str) -> list[float]:
    if "..." in text:
        raise _bad(flag, spec, "a range takes two dots, START..STOP")
    head, sep, count_text = text.partition(":")
    if sep and ":" in count_text:
        raise _bad(flag, spec, "more than one ':'")
    bounds = head.split("..")
    if len(bounds) != 2 or not bounds[0].strip() or not bounds[1].strip():
        raise _bad(flag, spec, "a range needs START..STOP")
    if "," in head or "," in count_text:
        raise _bad(flag, spec, "a range and a list cannot be mixed")
    start = _number(bounds[0], flag, spec)
    stop = _number(bounds[1], flag, spec)
    if stop < start:
        raise _bad(flag, spec, f"STOP ({stop:g}) is below START ({start:g})")
    if sep:
        return _linear(start, stop, count_text, flag, spec)
    return _geometric(start, stop, flag, spec)


def _linear(start: float, stop: float, count_text: str, flag: str, spec: str) -> list[float]:
    try:
        count = int(count_text.strip())
    except ValueError:
        raise _bad(flag, spec, f"COUNT {count_text.strip()!r} is not a whole number") from None
    if count < 1:
        raise _bad(flag, spec, f"COUNT must be at least 1 (got {count})")
    if count > MAX_VALUES:
        raise _bad(flag, spec, f"COUNT {count} is above the limit of {MAX_VALUES}")
    if count == 1:
        if start != stop:
            raise _bad(flag, spec, "COUNT 1 needs START equal to STOP")
        return [start]
    if start == stop:
        raise _bad(flag, spec, f"{count} values between equal bounds repeat one value")
    step = (stop - start) / (count - 1)
    return [_tidy(start + i * step) for i in range(count - 1)] + [stop]


def _geometric(start: float, stop: float, flag: str, spec: str) -> list[float]:
    if start <= 0:
        raise _bad(flag, spec, f"a geometric range needs START > 0 (got {start:g})")
    values = [start]
    while True:
        nxt = values[-1] * 2.0  # exact in binary floating point
        if nxt > stop * (1.0 + _REL_TOL):
            break
        values.append(nxt)
        if len(values) > MAX_VALUES:
            raise _bad(flag, spec, f"more than {MAX_VALUES} values")
    return [_tidy(v) for v in values]


def parse_names(spec: str, flag: str, choices: list[str] | None = None) -> list[str]:
    """A comma-separated list of names (``cube,egg``), checked against ``choices``.

    Raises:
        UserError: an empty item, a repeated name, or a name outside ``choices``.
    """
    parts = [p.strip() for p in str(spec).split(",")]
    if not parts or any(not p for p in parts):
        raise UserError(f"{flag} {spec!r}: expected NAME or NAME,NAME,... without empty items")
    seen: set[str] = set()
    for name in parts:
        if name in seen:
            raise UserError(f"{flag} {spec!r}: {name} is listed twice")
        seen.add(name)
        if choices is not None and name not in choices:
            raise UserError(f"{flag} {spec!r}: unknown name {name!r}; choose from "
                            f"{', '.join(choices)}")
    return parts
