"""The doors world's scenario files: built-ins, the TOML writer and its codec (spec §2).

The registry's one road (:mod:`pacs.core.scenarios`) reads and writes doors
scenarios through :data:`CODEC`; :mod:`pacs.doors.scenario` validates them.
"""

from __future__ import annotations

from typing import Any

from pacs.core.registry import ScenarioCodec
from pacs.core.resources import packaged_texts
from pacs.core.tomlout import toml_value
from pacs.doors.scenario import DOMAIN, DoorsScenario, scenario_from_dict, scenario_to_dict

__all__ = ["BUILTIN_SCENARIOS", "CODEC", "to_toml"]

BUILTIN_SCENARIOS: dict[str, str] = {
    "building-small": "building-small.toml",
    "building": "building.toml",
}


def to_toml(s: DoorsScenario) -> str:
    """The scenario as TOML that :func:`scenario_from_dict` reads back equal.

    With its ``domain`` key first; values as :func:`pacs.core.tomlout.toml_value`
    writes them (``workers`` an integer, the name a TOML string escaped as TOML needs).
    """
    data = scenario_to_dict(s)
    data.pop("domain")
    lines = [f'domain = "{DOMAIN}"']
    for key in ("name", "start", "destination"):
        lines.append(f"{key} = {toml_value(data.pop(key))}")
    doors = data.pop("doors")
    for section, keys in data.items():
        lines += ["", f"[{section}]"]
        lines.extend(f"{key} = {toml_value(value)}" for key, value in keys.items())
    for d in doors:
        lines += ["", "[[doors]]"]
        lines.extend(f"{key} = {toml_value(value)}" for key, value in d.items())
    return "\n".join(lines) + "\n"


def _from_table(data: dict[str, Any], name: str) -> DoorsScenario:
    """:func:`scenario_from_dict` of a file's table without its ``domain`` key."""
    return scenario_from_dict({**data, "domain": DOMAIN}, name)


#: How the doors world's scenarios are read and written (the registry's road).
CODEC: ScenarioCodec[DoorsScenario] = ScenarioCodec(
    from_dict=_from_table,
    to_toml=to_toml,
    builtins=packaged_texts("pacs.doors.scenarios", BUILTIN_SCENARIOS),
    planning=DoorsScenario.planning_defaults,
)
