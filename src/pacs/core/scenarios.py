"""The one road to a scenario: a name or a file, its ``domain`` key, the domain's codec.

Every command, experiment, figure and test reads and writes scenarios here,
whichever domain they belong to: a built-in scenario by name, a TOML file by
path, TOML text, and a scenario back to text. A file names its domain with a
top-level ``domain = "..."`` key (absent: :data:`~pacs.core.registry.DEFAULT_DOMAIN`),
and the registered domain's :class:`~pacs.core.registry.ScenarioCodec` reads the
rest. Whatever goes wrong is one :class:`~pacs.core.resources.ScenarioError`
line, naming the file when there is one — a plug-in's reader included, whatever
it raises.
"""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

from pacs.core import plugins
from pacs.core.registry import (
    DEFAULT_DOMAIN,
    load_pending,
    plugin_of,
    registered,
    spec,
    spec_of,
)
from pacs.core.resources import (
    MAX_FILE_BYTES,
    ScenarioError,
    names_a_file,
    parse_toml,
    read_bounded,
    typed_line,
)

__all__ = [
    "builtin_scenarios",
    "builtin_text",
    "load_scenario",
    "parse_scenario",
    "scenario_to_toml",
]


def builtin_scenarios(plugins: bool = True) -> dict[str, str]:
    """Built-in scenario name → its domain, over every registered domain.

    Args:
        plugins: load the plug-in domains first (else: those registered so far).
    """
    if plugins:
        load_pending()
    return {name: d for d in registered() for name in spec(d).codec.builtins}


def builtin_text(name: str) -> str:
    """The TOML text of a built-in scenario of any registered domain.

    Raises:
        ScenarioError: no registered domain has a built-in scenario ``name``.
    """
    found = builtin_scenarios(plugins=False).get(name) or builtin_scenarios().get(name)
    if found is None:
        names = ", ".join(builtin_scenarios())
        raise ScenarioError(f"unknown built-in scenario {name!r} (choose from {names})")
    return spec(found).codec.builtins[name]()


def parse_scenario(text: str, name: str = "custom") -> Any:
    """Parse a scenario TOML ``text`` of any registered domain (its ``domain`` key).

    Args:
        text: the TOML document.
        name: the scenario's name when the text gives none.

    Raises:
        ScenarioError: malformed TOML, an unknown domain, or a value the domain's
            codec refuses (one line; a plug-in's exception of any type as one too).
    """
    data = parse_toml(text)
    named = "domain" in data
    domain = data.pop("domain", DEFAULT_DOMAIN)
    if not isinstance(domain, str):
        raise ScenarioError("domain must be a string naming a registered domain")
    found = spec(domain)
    plugin = plugin_of(domain)
    if plugin is not None:
        plugins.in_use("domain", plugin)
    try:
        return found.codec.from_dict(data, name)
    except ScenarioError as exc:
        if named or not str(exc).startswith(("unknown", "missing")):
            raise
        # Keys the default domain does not know: perhaps another domain's file.
        raise type(exc)(
            f"{exc} (a file without a domain key is a {DEFAULT_DOMAIN} scenario;"
            ' another domain\'s starts with domain = "NAME")'
        ) from None
    except Exception as exc:  # a plug-in's reader failing is a one-line error
        if plugin is None:
            raise
        raise ScenarioError(
            f"plug-in domain {domain!r} could not read it: {typed_line(exc)}"
        ) from None


def load_scenario(name_or_path: str | Path = "miura-shirai") -> Any:
    """Load a built-in scenario by name, or a TOML file of any registered domain by path.

    A built-in name wins over a file of that name in the working directory only
    when no such file exists.

    Raises:
        ScenarioError: neither a built-in nor a file, or what :func:`parse_scenario`
            refuses, prefixed by the file's path.
    """
    key = str(name_or_path)
    path = Path(key)
    if key in builtin_scenarios(plugins=False) or (
        not names_a_file(path) and key in builtin_scenarios()
    ):
        return parse_scenario(builtin_text(key), key)
    if not names_a_file(path):  # a symlink loop is read: ELOOP, not missing
        names = ", ".join(builtin_scenarios())
        raise ScenarioError(f"no built-in scenario or file named {key!r} (built-ins: {names})")
    text = read_bounded(path, MAX_FILE_BYTES, ScenarioError)  # its errors name the file
    try:
        return parse_scenario(text, path.stem)
    except ScenarioError as exc:  # malformed TOML, a missing or bad value: say which file
        raise type(exc)(f"{path}: {exc}") from None


def scenario_to_toml(scenario: Any) -> str:
    """A scenario of any registered domain as TOML that :func:`parse_scenario` reads back.

    The domain's ``to_toml`` may write the ``domain`` key or leave it out; the
    text has it either way (the default domain's files have none).

    Raises:
        ScenarioError: the codec wrote another domain's name, or TOML that does
            not parse.
    """
    found = spec_of(scenario)
    text = found.codec.to_toml(scenario)
    try:
        written = tomllib.loads(text).get("domain")
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"domain {found.name!r} wrote malformed TOML: {exc}") from None
    if written is not None:
        if written != found.name:
            raise ScenarioError(
                f"domain {found.name!r} wrote its scenario as domain {str(written)[:40]!r}"
            )
        return text
    return text if found.name == DEFAULT_DOMAIN else f'domain = "{found.name}"\n' + text
