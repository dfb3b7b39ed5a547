"""Loading a scenario from YAML: the strict check of the text (:mod:`~rrc_drake.scenario.strict_yaml`),
Drake's ``yaml_load_typed``, and the field validation (:mod:`~rrc_drake.scenario.validation`). It reads
text only and builds no plant."""

from __future__ import annotations

from pathlib import Path

from pydrake.common.yaml import yaml_load_typed

from rrc_drake.console import first_line
from rrc_drake.scenario.errors import ScenarioError
from rrc_drake.scenario.schema import Scenario
from rrc_drake.scenario.strict_yaml import StrictYamlError, check_document, read_yaml_text, tag_mapping
from rrc_drake.scenario.validation import validate_scenario


def ReadScenario(*, filename: str | Path | None = None, data: str | None = None) -> Scenario:
    """A :class:`Scenario` from a YAML file or string, checked against the schema only (strict YAML, then
    Drake's ``yaml_load_typed``); its values are not validated (:func:`LoadScenario` does that). A relative
    ``model_file`` of a file's scenario names a file next to it (:func:`resolve_model_files`).

    Raises:
        ScenarioError: a missing file, malformed YAML, an unknown field or a value of the wrong kind.
    """
    if (filename is None) == (data is None):
        raise ScenarioError("LoadScenario needs exactly one of filename= or data=")
    try:
        if filename is not None:
            data = read_yaml_text(Path(filename))
        if not data or not data.strip():
            raise StrictYamlError("the YAML is empty")
        check_document(data, Scenario)  # what Drake's loader cannot see (module docstring)
        data = tag_mapping(data, "theta0", "!ToolPose")  # Drake's loader needs the Union's tag
    except StrictYamlError as e:
        problems = e.problems or [str(e)]
        raise ScenarioError(*(p if p.startswith("scenario") else f"scenario: {p}" for p in problems)) from e
    try:
        # The controllers are exactly the file's (by default Drake would keep the default "proposed" too).
        scenario = yaml_load_typed(schema=Scenario, data=data, retain_map_defaults=False)
    except (RuntimeError, ValueError, TypeError) as e:
        raise ScenarioError(f"scenario: {first_line(e)}") from e
    except Exception as e:  # the YAML parser's own errors (malformed text)
        raise ScenarioError(f"scenario: malformed YAML: {first_line(e)}") from e
    if filename is not None:
        resolve_model_files(scenario, Path(filename).parent)
    return scenario


def resolve_model_files(scenario: Scenario, folder: Path) -> None:
    """A relative ``model_file`` (of ``plant`` and ``controller_model``) made absolute against ``folder``,
    the scenario file's (docs/scenario-schema.md): the same file whatever the current directory. URLs
    (``package://``, ``file://``) and absolute paths stay as they are."""
    for section in (scenario.plant, scenario.controller_model):
        model_file = getattr(section, "model_file", None)
        if isinstance(model_file, str) and model_file and "://" not in model_file:
            if not Path(model_file).is_absolute():
                section.model_file = str((folder / model_file).resolve())


def LoadScenario(*, filename: str | Path | None = None, data: str | None = None) -> Scenario:
    """Loads a :class:`Scenario` from a YAML file or string (:func:`ReadScenario`) and validates its fields
    (:func:`validate_scenario`). It reads text only and builds no plant: the checks that need the model are
    :func:`rrc_drake.checks.LoadChecked`'s.

    Raises:
        ScenarioError: a missing file, malformed YAML, an unknown field or a bad value, naming it.
    """
    scenario = ReadScenario(filename=filename, data=data)
    validate_scenario(scenario)
    return scenario
