"""Scenario files by name, and controller names, checked before anything runs.

A scenario file is one YAML file of ``scenarios/`` (a partial override of
:class:`fallctl.config.Scenario` with its ``name`` and a ``description`` of what it tests);
its file stem is its name on the command line and in a comparison.
"""

from __future__ import annotations

from pathlib import Path

from fallctl.errors import ScenarioError

SCENARIO_DIR = Path(__file__).resolve().parents[2] / "scenarios"


def available_scenarios(directory: Path = SCENARIO_DIR) -> dict[str, Path]:
    """The scenario files of ``directory``: {file stem: path}.

    The paper's scenario (the name of the default :class:`~fallctl.config.Scenario`)
    first, the reference the others vary, then the rest by name.
    """
    from fallctl.config import Scenario

    paths = sorted(Path(directory).glob("*.yaml"), key=lambda p: (p.stem != Scenario.name, p.stem))
    return {p.stem: p for p in paths}


def resolve_scenarios(
    items: list[str] | None = None, directory: Path = SCENARIO_DIR
) -> list[tuple[str, Path]]:
    """Scenario names (file stems in ``directory``) or paths to (identifier, path) pairs.

    None or empty: every file of ``directory``. An item that names an existing file is a
    path, otherwise a name; an unknown name raises ScenarioError listing the valid names.
    Each file is loaded once here, so a file that does not parse stops before any run.
    """
    from fallctl.config import load_scenario

    known = available_scenarios(directory)
    if not items:
        if not known:
            raise ScenarioError(f"no scenario files (*.yaml) in '{directory}'")
        items = list(known)
    out, seen = [], set()
    for item in items:
        path = Path(item)
        if not path.is_file():
            if path.suffix in (".yaml", ".yml") or len(path.parts) > 1:
                raise ScenarioError(f"scenario file '{item}' does not exist")
            if item not in known:
                raise ScenarioError(
                    f"unknown scenario '{item}'; valid scenarios: {', '.join(known)} "
                    "(or a path to a YAML file)"
                )
            path = known[item]
        if path.stem in seen:
            raise ScenarioError(
                f"scenario '{path.stem}' is given twice (run folders are named by file stem)"
            )
        seen.add(path.stem)
        load_scenario(path)
        out.append((path.stem, path))
    return out


def resolve_controllers(items: list[str] | None = None) -> list[str]:
    """Controller names, checked against ``CONTROLLERS`` (None or empty: all of them)."""
    from fallctl.diagrams.controllers import CONTROLLERS, check_controller

    if not items:
        return list(CONTROLLERS)
    for item in items:
        check_controller(item)
    if len(set(items)) != len(items):
        raise ScenarioError(f"a controller is given twice: {', '.join(items)}")
    return list(items)


__all__ = ["SCENARIO_DIR", "available_scenarios", "resolve_controllers", "resolve_scenarios"]
