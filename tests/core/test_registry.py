"""The typed domain spec and the one scenario road (pacs.core.registry, pacs.core.scenarios)."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import pytest

from pacs import (
    DomainSpec,
    ScenarioCodec,
    ScenarioError,
    SweptParameter,
    TruthSchema,
)
from pacs.core import registry
from pacs.core.scenarios import builtin_scenarios, load_scenario, parse_scenario, scenario_to_toml
from pacs.domains import override, swept_value, vary


@dataclass(frozen=True)
class Toy:
    name: str = "toy"
    p: float = 0.5


def _from_dict(data: dict[str, Any], name: str) -> Toy:
    return Toy(str(data.get("name", name)), float(data.get("p", 0.5)))


def _toy_spec(name: str, to_toml: Any = None, **fields: Any) -> DomainSpec[Toy]:
    codec = ScenarioCodec(
        from_dict=_from_dict,
        to_toml=to_toml or (lambda s: f'name = "{s.name}"\np = {s.p!r}\n'),
        builtins={f"{name}-demo": lambda: f'domain = "{name}"\nname = "{name}-demo"\n'},
    )
    return DomainSpec(
        name=name,
        scenario_type=fields.pop("scenario_type", Toy),
        codec=codec,
        make=lambda s, planning, **o: None,
        truth=TruthSchema(keys=("open",)),
        **fields,
    )


@pytest.fixture
def toy(monkeypatch: pytest.MonkeyPatch):
    """A registered toy domain, removed after the test."""

    def add(name: str = "toy", **fields: Any) -> DomainSpec[Toy]:
        spec = _toy_spec(name, **fields)
        monkeypatch.setitem(registry._REGISTRY, name, spec)
        return spec

    return add


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"name": ""}, "DomainSpec.name"),
        ({"scenario_type": "Toy"}, "DomainSpec.scenario_type"),
        ({"codec": {"from_dict": _from_dict}}, "DomainSpec.codec"),
        ({"truth": ("open",)}, "DomainSpec.truth"),
        ({"truth": TruthSchema(keys=())}, "TruthSchema.keys"),
        ({"truth": TruthSchema(keys=["open"])}, "TruthSchema.keys"),  # type: ignore[arg-type]
        ({"swept": lambda s: s.p}, "DomainSpec.swept"),
        ({"presentation": None}, "DomainSpec.presentation"),
    ],
)
def test_a_spec_of_the_wrong_parts_is_refused_naming_the_field(change, field) -> None:
    with pytest.raises(TypeError, match=field):
        dataclasses.replace(_toy_spec("toy"), **change)


def test_a_codec_may_write_its_own_domain_key_or_leave_it_out(toy) -> None:
    toy("toy")
    s = Toy("x", 0.25)
    text = scenario_to_toml(s)
    assert text.startswith('domain = "toy"\n') and parse_scenario(text) == s
    toy("toy", to_toml=lambda s: f'domain = "toy"\nname = "{s.name}"\np = {s.p!r}\n')
    assert scenario_to_toml(s).count("domain") == 1 and parse_scenario(scenario_to_toml(s)) == s


def test_a_codec_writing_another_domain_is_refused(toy) -> None:
    toy("toy", to_toml=lambda s: 'domain = "gate"\nname = "x"\n')
    with pytest.raises(ScenarioError, match="wrote its scenario as domain 'gate'"):
        scenario_to_toml(Toy())


def test_the_built_ins_of_every_domain_are_on_the_road(toy) -> None:
    toy("toy")
    assert builtin_scenarios(plugins=False)["toy-demo"] == "toy"
    assert load_scenario("toy-demo") == Toy("toy-demo")
    assert registry.spec("toy").codec.builtin("toy-demo") == Toy("toy-demo")


def test_without_a_swept_parameter_tables_refuse_and_p0_is_refused(toy) -> None:
    toy("toy")
    with pytest.raises(ScenarioError, match="no parameter that tables vary"):
        vary(Toy(), 0.3)
    assert math.isnan(swept_value(Toy()))  # type: ignore[arg-type]
    with pytest.raises(ScenarioError, match="no parameter that tables vary"):
        override(Toy(), p0=0.3)


def test_without_override_p0_goes_through_swept_and_other_options_are_refused(toy) -> None:
    toy(
        "toy", swept=SweptParameter(set=lambda s, v: dataclasses.replace(s, p=v), get=lambda s: s.p)
    )
    assert override(Toy(), p0=0.3, improvement=None, speed=None) == Toy(p=0.3)
    assert swept_value(Toy(p=0.7)) == 0.7
    with pytest.raises(ScenarioError, match="no option 'speed'"):
        override(Toy(), speed=10.0)


def test_a_file_without_the_domain_key_says_it_was_read_as_the_gate_world() -> None:
    with pytest.raises(ScenarioError, match=r"unknown section \[start\] \(a file without a domain"):
        parse_scenario('name = "mine"\n[start]\nx = 1\n')


def test_the_codec_parses_text_with_or_without_its_domain_key() -> None:
    codec = registry.spec("gate").codec
    s = codec.builtin("miura-shirai")
    assert codec.parse(scenario_to_toml(s), "x") == s
    fine = s.replace(planner={"node_time": 0.002})
    assert fine.planner.node_time != s.planner.node_time
    assert [codec.planning(x).node_time for x in (s, fine)] == [
        x.planner.node_time for x in (s, fine)
    ]


def test_a_belief_hook_s_values_become_opening_beliefs() -> None:
    """An OpeningBelief is kept; anything else is shown by str(), undecided, and followed
    as a number when it is one; no hook, no beliefs (the interval of the scene instead)."""
    said = {"a": registry.OpeningBelief("P(open) = 1.00", "pass", 1.0), "b": 0.25, "c": "dim"}
    look = registry.Presentation(belief=lambda s, observed: {**said, "n": len(observed)})
    beliefs = look.beliefs(Toy(), [((0.0, 0.0), "open")])
    assert beliefs == {
        "a": registry.OpeningBelief("P(open) = 1.00", "pass", 1.0),
        "b": registry.OpeningBelief("0.25", "undecided", 0.25),
        "c": registry.OpeningBelief("dim", "undecided", None),
        "n": registry.OpeningBelief("1", "undecided", 1.0),
    }
    assert registry.Presentation().beliefs(Toy(), []) is None
    with pytest.raises(ValueError, match="status must be one of pass, impassable, undecided"):
        registry.OpeningBelief("x", "open")


def test_an_override_that_knows_fewer_options_gets_only_those_given(toy) -> None:
    def own(s: Toy, p0: float | None = None) -> Toy:
        return s if p0 is None else dataclasses.replace(s, p=p0)

    toy("toy", override=own)
    assert override(Toy(), p0=0.2, improvement=None, speed=None, robot=None) == Toy(p=0.2)
    with pytest.raises(ScenarioError, match="has no option among robot"):
        override(Toy(), robot="dynamic")
