"""Scenarios written back as TOML (what the experiments hand their workers) read back equal.

Both domains: every scenario the loader accepts, written by
:func:`pacs.domains.scenario_to_toml` (the text :func:`pacs.experiments.store.make_config`
stores and the worker processes parse), is parsed back to an equal scenario.
"""

from __future__ import annotations

import copy
import math
import tomllib
from typing import Any

import pytest
from hypothesis import event, given, settings
from hypothesis import strategies as st

from pacs.core.estimators import ESTIMATOR_NAMES
from pacs.core.registry import DEFAULT_DOMAIN, spec
from pacs.core.resources import ScenarioError
from pacs.core.tomlout import toml_string, toml_value
from pacs.domains import builtin_text, parse_scenario, scenario_to_toml
from pacs.experiments.store import make_config

#: Characters a name must survive: quotes, backslashes, controls, separators, non-BMP.
_TRICKY = ['"', "'", "\\", "\\u", "\x00", "\x1f", "\x7f", "\x85", "\u00a0", "\u2028", "\ufeff"]
_TRICKY += ["é", "日本", "😀", "👩‍💻", "\U0010fffd", "\n", "\t", "\r", "#", "=", "[x]", "]"]
#: Arbitrary text (every code point but the surrogates) with the tricky pieces mixed in.
chars = st.characters(exclude_categories=("Cs",))
text = st.lists(st.one_of(chars, st.sampled_from(_TRICKY)), max_size=20).map("".join)
#: Printable text (what a name may be), quotes, backslashes and emoji among it.
printable = st.characters(exclude_categories=("Cc", "Cf", "Cs", "Co", "Cn", "Zl", "Zp", "Zs"))
name_text = st.lists(
    st.one_of(printable, st.sampled_from(['"', "\\", "\\u0041", " ", "😀", "👩", "é", "#"])),
    min_size=1,
    max_size=20,
).map("".join)
names = st.one_of(
    name_text,
    name_text,
    text,
    st.lists(st.sampled_from(_TRICKY), min_size=1, max_size=8).map("".join),
    st.sampled_from(["building-small", "😀 doors", 'a "quoted" \\ name', "x" * 200, "x" * 201]),
)


def _as_int_maybe(draw: st.DrawFn, x: float) -> float | int:
    """``x`` as a TOML integer when it is one (the loader reads an integer as a number)."""
    return int(x) if float(x).is_integer() and draw(st.booleans()) else x


@st.composite
def doors_data(draw: st.DrawFn) -> dict[str, Any]:
    """Variations of the built-in doors scenarios' parsed TOML."""
    d = copy.deepcopy(tomllib.loads(builtin_text("building-small")))
    if draw(st.booleans()):
        d["name"] = draw(names)
    else:
        d.pop("name")
    for sec, keys in (("fallback", ("length",)), ("robot", ("width", "max_speed"))):
        for k in keys:
            d[sec][k] = _as_int_maybe(draw, d[sec][k])
    d["start"] = [_as_int_maybe(draw, x) for x in d["start"]]
    d["sensor"]["observation_time"] = draw(
        st.one_of(st.integers(0, 2), st.floats(0.0, 2.0, allow_subnormal=True))
    )
    for door in d["doors"]:
        door["p0"] = draw(st.one_of(st.floats(0.01, 0.99), st.just(0.5)))
        door["route_length"] = _as_int_maybe(
            draw, door["route_length"] + draw(st.sampled_from([0.0, 0.1, 1e-7, 3.0, 1e5]))
        )
        door["position"] = [_as_int_maybe(draw, x) for x in door["position"]]
    planner = d["planner"]
    planner["reobserve_ratio"] = draw(st.floats(0.01, 0.99))
    planner["granularity"] = _as_int_maybe(draw, draw(st.sampled_from([10.0, 7.5, 12.0])))
    planner["improvement"] = draw(st.sampled_from([*ESTIMATOR_NAMES, *ESTIMATOR_NAMES, "psychic"]))
    planner["share_searches"] = draw(st.booleans())
    workers = draw(
        st.one_of(
            st.none(), st.integers(1, 64), st.integers(1, 64), st.sampled_from([0, 65, 2.0, True])
        )
    )
    if workers is not None:
        planner["workers"] = workers
    return d


@st.composite
def gate_data(draw: st.DrawFn) -> dict[str, Any]:
    """Variations of the built-in gate scenarios' parsed TOML."""
    d = copy.deepcopy(tomllib.loads(builtin_text("miura-shirai")))
    if draw(st.booleans()):
        d["name"] = draw(names)
    else:
        d.pop("name")
    for sec in ("world", "robot", "sensor", "gate_width", "planner"):
        for k, v in d[sec].items():
            if isinstance(v, float):
                d[sec][k] = _as_int_maybe(draw, v)
            elif isinstance(v, list):
                d[sec][k] = [_as_int_maybe(draw, x) for x in v]
    d["planner"]["node_time"] = draw(
        st.one_of(st.floats(0.0, 1e3), st.integers(0, 1000), st.just(5e-4))
    )
    d["gate_width"]["p0"] = draw(st.floats(0.0, 1.0))
    d["planner"]["improvement"] = draw(st.sampled_from(ESTIMATOR_NAMES))
    d["planner"]["share_searches"] = draw(st.booleans())
    return d


def _round_trip(data: dict[str, Any]) -> bool:
    """Whether the loader accepts ``data``; if so, check that its written text reads back."""
    body = {k: v for k, v in data.items() if k != "domain"}
    try:
        s = spec(data.get("domain", DEFAULT_DOMAIN)).codec.from_dict(body, "custom")
    except ScenarioError:
        return False  # not a scenario: nothing is written for it
    written = scenario_to_toml(s)
    assert parse_scenario(written, "other") == s
    # what an experiment stores for its worker processes is that text
    config = make_config("sweep", s, [0.5], 1, 1, node_times=[1e-3])
    assert config.scenario == written
    assert parse_scenario(config.scenario) == s
    return True


@settings(max_examples=300, deadline=None)
@given(doors_data())
def test_every_accepted_doors_scenario_round_trips(data: dict[str, Any]) -> None:
    event("accepted" if _round_trip(data) else "refused by the loader")


@settings(max_examples=150, deadline=None)
@given(gate_data())
def test_every_accepted_gate_scenario_round_trips(data: dict[str, Any]) -> None:
    event("accepted" if _round_trip(data) else "refused by the loader")


def test_the_reported_doors_scenarios_round_trip() -> None:
    """``workers = 2`` was written ``2.0``, an emoji name as a surrogate pair (both refused)."""
    d = tomllib.loads(builtin_text("building-small"))
    d["planner"]["workers"] = 2
    d["name"] = "Gebäude 😀"
    assert _round_trip(d)
    text = builtin_text("building-small").replace("[planner]", "[planner]\nworkers = 2")
    written = scenario_to_toml(parse_scenario(text.replace('"building-small"', '"Gebäude 😀"')))
    assert "workers = 2\n" in written and 'name = "Gebäude 😀"' in written


@settings(max_examples=300, deadline=None)
@given(text)
def test_toml_strings_read_back_exactly(s: str) -> None:
    written = toml_string(s)
    assert "\n" not in written and "\r" not in written
    assert tomllib.loads(f"x = {written}\n")["x"] == s


def test_a_lone_surrogate_is_refused_not_written() -> None:
    with pytest.raises(ValueError, match="surrogate"):
        toml_string("a\ud83d")


@settings(max_examples=300, deadline=None)
@given(
    st.one_of(
        st.floats(allow_nan=False, allow_infinity=False),
        st.integers(-(2**63), 2**63 - 1),
        st.booleans(),
    )
)
def test_toml_numbers_read_back_exactly(x: float | int | bool) -> None:
    got = tomllib.loads(f"x = {toml_value(x)}\n")["x"]
    assert got == x and type(got) is type(x)
    if isinstance(x, float):
        assert math.copysign(1.0, got) == math.copysign(1.0, x)
