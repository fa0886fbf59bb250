"""ros_common.params without a ROS graph: validation, command-line overrides, descriptors,
the set callbacks."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import pytest
from rclpy.parameter import Parameter

from ros_common.params import (
    LiveParams,
    ParameterError,
    command_line_overrides,
    defaults,
    descriptor,
    from_values,
    live_names,
    param,
    parse_rule_value,
    user_values,
)


@dataclass(frozen=True)
class Demo:
    rate_hz: float = param(1.0, "loop rate", unit="Hz", low=0.0, low_open=True, live=True)
    count: int = param(3, "items kept", low=1, high=10)
    length_m: float = param(0.1, "a length", low=0.0, live=True)
    mode: str = param("a", "operating mode", choices=("a", "b"))
    on: bool = param(True, "switch")
    lo: float = param(0.0, "lower end", live=True)
    hi: float = param(1.0, "upper end", live=True)

    def validate(self) -> dict[str, str]:
        return {} if self.lo < self.hi else {"hi": f"must be > lo ({self.lo}), got {self.hi}"}


def test_defaults_and_unknown_names():
    p = from_values(Demo, {"use_sim_time": True})
    assert p == Demo() and defaults(Demo)["count"] == 3
    assert live_names(Demo) == {"rate_hz", "length_m", "lo", "hi"}


def test_an_integer_is_taken_for_a_float():
    p = from_values(Demo, {"rate_hz": 2, "lo": 0})
    assert p.rate_hz == 2.0 and type(p.rate_hz) is float and type(p.lo) is float


@pytest.mark.parametrize("name, value, why", [
    ("rate_hz", "abc", "must be a number, got 'abc'"),
    ("rate_hz", 0.0, "must be > 0.0, got 0.0"),
    ("rate_hz", math.inf, "must be finite, got inf"),
    ("rate_hz", math.nan, "must be finite"),
    ("rate_hz", True, "must be a number"),
    ("count", 2.5, "must be an integer, got 2.5"),
    ("count", "abc", "must be an integer"),
    ("count", 0, "must be >= 1, got 0"),
    ("count", 11, "must be <= 10, got 11"),
    ("length_m", -0.01, "must be >= 0.0, got -0.01"),
    ("mode", "c", "must be one of a, b, got 'c'"),
    ("on", "false", "must be true or false, got 'false'"),
    ("on", 1, "must be true or false"),
    ("hi", -1.0, "must be > lo (0.0), got -1.0"),
])
def test_each_bad_value_is_named_with_the_reason(name, value, why):
    with pytest.raises(ParameterError) as err:
        from_values(Demo, {name: value})
    assert list(err.value.problems) == [name] and why in err.value.problems[name]
    assert name in str(err.value)


def test_every_problem_is_listed_at_once():
    with pytest.raises(ParameterError) as err:
        from_values(Demo, {"rate_hz": -1, "count": "x", "mode": "z", "lo": 5.0})
    assert set(err.value.problems) == {"rate_hz", "count", "mode", "hi"}


@pytest.mark.parametrize("text, value", [
    ("abc", "abc"), ("1", 1), ("-3", -3), ("0x10", 16), ("1.5", 1.5), ("1e3", 1000.0),
    ("true", True), ("off", False), ("'1'", "1"), ('"true"', "true"), ("[1, 2]", [1, 2]),
    (".nan", math.nan), ("nan", math.nan), ("-.inf", -math.inf), ("+.Inf", math.inf),
])
def test_rule_values_are_typed_as_rcl_types_them(text, value):
    got = parse_rule_value(text)
    if isinstance(value, float) and math.isnan(value):
        assert math.isnan(got)
    else:
        assert got == value and type(got) is type(value)


def test_command_line_rules_for_this_node_in_order(tmp_path):
    f = tmp_path / "p.yaml"
    f.write_text("/**:\n  ros__parameters:\n    count: 4\n    ns:\n      deep: 1\n")
    argv = ["prog", "--ros-args", "-p", "count:=abc", "--params-file", str(f),
            "-p", "rate_hz:=2.5", "-p", "me:length_m:=-1", "-p", "other:mode:=b",
            "-r", "-p:=x", "--param", "on:=false", "--", "-p", "lo:=9"]
    got = command_line_overrides(argv, "me", "/me")
    # count: the later file sets it again; other:/after "--": not for this node
    assert got == {"rate_hz": 2.5, "length_m": -1, "on": False}
    assert "ns.deep" not in got


def test_the_users_value_replaces_rcls_where_the_types_differ():
    rcl = {"count": 3, "rate_hz": 1.0, "mode": "b"}
    cli = {"count": "abc", "rate_hz": 2.0, "length_m": 0.5}
    assert user_values(rcl, cli) == {"count": "abc", "rate_hz": 1.0, "mode": "b",
                                     "length_m": 0.5}


def test_descriptors_carry_description_unit_range_and_read_only():
    by_name = {f.name: f for f in fields(Demo)}
    rate = descriptor(by_name["rate_hz"], float)
    assert "loop rate [Hz]" in rate.description and "Live" in rate.description
    assert not rate.read_only and rate.additional_constraints == "> 0.0"
    r = rate.floating_point_range[0]
    assert (r.from_value, r.to_value, r.step) == (0.0, math.inf, 0.0)
    count = descriptor(by_name["count"], int)
    assert count.read_only and "Read-only" in count.description
    assert (count.integer_range[0].from_value, count.integer_range[0].to_value) == (1, 10)
    mode = descriptor(by_name["mode"], str)
    assert mode.additional_constraints == "one of a, b" and not mode.floating_point_range


def test_live_sets_are_checked_and_swap_in_a_new_instance():
    seen = []
    live = LiveParams(Demo, Demo(), seen.append)
    coerced = live.coerce([Parameter("rate_hz", value=3), Parameter("count", value=4)])
    assert coerced[0].value == 3.0 and coerced[0].type_ == Parameter.Type.DOUBLE
    assert coerced[1].value == 4 and coerced[1].type_ == Parameter.Type.INTEGER
    ok = live.check([Parameter("rate_hz", value=3.0), Parameter("use_sim_time", value=True)])
    assert ok.successful and seen == [Demo(rate_hz=3.0)] and live.current.rate_hz == 3.0
    bad = live.check([Parameter("rate_hz", value=0.0)])
    assert not bad.successful and "rate_hz: must be > 0.0" in bad.reason
    cross = live.check([Parameter("hi", value=-1.0)])
    assert not cross.successful and "hi: must be > lo" in cross.reason
    assert live.current == Demo(rate_hz=3.0) and len(seen) == 1
