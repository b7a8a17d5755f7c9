"""Grid syntax: every accepted form, and a one-line error for every malformed one."""

from __future__ import annotations

import pytest

from lookahead_cli.errors import UserError
from lookahead_cli.sweeps.grid import GRID_FORMS, MAX_VALUES, parse_grid, parse_names


@pytest.mark.parametrize(
    ("spec", "expected"),
    [
        ("0.5..32", [0.5, 1, 2, 4, 8, 16, 32]),           # the paper's density grid
        ("1..1", [1.0]),
        ("1..10", [1, 2, 4, 8]),                           # stops at the last step <= STOP
        ("0.1..0.8", [0.1, 0.2, 0.4, 0.8]),                # 0.1 * 8 is not exactly 0.8
        ("0.25..1", [0.25, 0.5, 1.0]),
        (" 0.5 .. 2 ", [0.5, 1.0, 2.0]),
        ("1e-1..4e-1", [0.1, 0.2, 0.4]),
    ],
)
def test_geometric(spec, expected):
    assert parse_grid(spec) == pytest.approx(expected, rel=1e-12)


@pytest.mark.parametrize(
    ("spec", "expected"),
    [
        ("0.8..1.2:5", [0.8, 0.9, 1.0, 1.1, 1.2]),
        ("0..1:3", [0.0, 0.5, 1.0]),
        ("-1..1:5", [-1.0, -0.5, 0.0, 0.5, 1.0]),
        ("2..2:1", [2.0]),
        ("1..2:2", [1.0, 2.0]),
    ],
)
def test_linear(spec, expected):
    values = parse_grid(spec)
    assert values == pytest.approx(expected, abs=1e-12)
    assert len(values) == len(expected)


def test_linear_values_are_tidy_and_end_exactly_on_stop():
    values = parse_grid("0.8..1.2:5")
    assert [repr(v) for v in values] == ["0.8", "0.9", "1.0", "1.1", "1.2"]
    assert parse_grid("0.1..0.7:7")[-1] == 0.7
    values = parse_grid("0..1:11")
    assert values[3] == 0.3 and values[7] == 0.7


@pytest.mark.parametrize(
    ("spec", "expected"),
    [("0.5,1,2", [0.5, 1.0, 2.0]), ("2", [2.0]), ("4, 1 ,2", [4.0, 1.0, 2.0]),
     ("-1,0,1e3", [-1.0, 0.0, 1000.0])],
)
def test_explicit_list_keeps_its_order(spec, expected):
    assert parse_grid(spec) == expected


def test_integer_grids():
    assert parse_grid("1..1024", integer=True) == [1, 2, 4, 8, 16, 32, 64, 128, 256, 512, 1024]
    assert parse_grid("2..10:5", integer=True) == [2, 4, 6, 8, 10]
    assert parse_grid("256,1024", integer=True) == [256, 1024]
    assert all(isinstance(v, int) for v in parse_grid("1..4", integer=True))
    with pytest.raises(UserError, match="whole numbers"):
        parse_grid("1..2:3", flag="--horizon", integer=True)
    with pytest.raises(UserError, match="whole numbers"):
        parse_grid("0.5..2", flag="--horizon", integer=True)


def test_positive():
    with pytest.raises(UserError, match="greater than 0"):
        parse_grid("0,1", flag="--density", positive=True)
    with pytest.raises(UserError, match="greater than 0"):
        parse_grid("-1..1:3", flag="--size", positive=True)
    assert parse_grid("0.5..1", positive=True) == [0.5, 1.0]


@pytest.mark.parametrize(
    ("spec", "why"),
    [
        ("", "empty grid"),
        ("   ", "empty grid"),
        ("abc", "'abc' is not a number"),
        ("1,,2", "empty item"),
        ("1,2,", "empty item"),
        ("1,2,1", "listed twice"),
        ("1..", "needs START..STOP"),
        ("..4", "needs START..STOP"),
        ("1..2..4", "needs START..STOP"),
        ("1...4", "two dots"),
        ("4..1", "below START"),
        ("0..4", "START > 0"),
        ("-2..4", "START > 0"),
        ("1..x", "'x' is not a number"),
        ("1..2:", "COUNT '' is not a whole number"),
        ("1..2:x", "COUNT 'x' is not a whole number"),
        ("1..2:2.5", "COUNT '2.5' is not a whole number"),
        ("1..2:0", "COUNT must be at least 1"),
        ("1..2:-3", "COUNT must be at least 1"),
        ("1..2:1", "COUNT 1 needs START equal to STOP"),
        ("2..2:3", "repeat one value"),
        ("1..2:3:4", "more than one ':'"),
        ("1,2..4", "cannot be mixed"),
        ("1..4:2,3", "cannot be mixed"),
        ("nan", "not a finite number"),
        ("1..inf", "not a finite number"),
        (f"0..1:{MAX_VALUES + 1}", "above the limit"),
    ],
)
def test_malformed_is_one_line_with_the_accepted_forms(spec, why):
    with pytest.raises(UserError) as info:
        parse_grid(spec, flag="--density")
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith(" ".join(f"--density {spec!r}:".split()))
    assert why in message
    if why != "not a finite number":
        assert GRID_FORMS in message


def test_geometric_cap(monkeypatch):
    from lookahead_cli.sweeps import grid

    monkeypatch.setattr(grid, "MAX_VALUES", 10)
    assert len(parse_grid("1..512")) == 10
    with pytest.raises(UserError, match="more than 10 values"):
        parse_grid("1..4096")


def test_names():
    assert parse_names("egg,parallelepiped", "--object") == ["egg", "parallelepiped"]
    assert parse_names(" cube ", "--object", ["cube", "egg"]) == ["cube"]
    with pytest.raises(UserError, match="unknown name 'ball'; choose from cube, egg"):
        parse_names("cube,ball", "--object", ["cube", "egg"])
    with pytest.raises(UserError, match="listed twice"):
        parse_names("egg,egg", "--object")
    with pytest.raises(UserError, match="without empty items"):
        parse_names("egg,", "--object")
