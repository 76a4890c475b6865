"""The Compose Specification schema (vendored, see compose-spec.SOURCE.md) and the example site."""
from __future__ import annotations

import copy
import json
import re
from pathlib import Path

import jsonschema
import yaml

from services.common.config import Site, site_from_dict
from services.deploy.compose import Options, compose

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
EXAMPLE_DIR = ROOT / "deploy" / "examples"
EXAMPLE = EXAMPLE_DIR / "site.yaml"
CHECKED_IN = ROOT / "docker-compose.yml"

# Compose durations are Go durations ("15s", "1m30s"), not ISO 8601 (draft 2019-09's "duration")
_GO_DURATION = re.compile(r"^(\d+(\.\d+)?(ns|us|ms|s|m|h))+$")
_PORTS = re.compile(r"^((\d{1,3}(\.\d{1,3}){3}:)?(\d+(-\d+)?:)?)?\d+(-\d+)?(/(tcp|udp|sctp))?$")

_checker = jsonschema.FormatChecker()
_checker.checks("duration")(lambda v: not isinstance(v, str) or bool(_GO_DURATION.match(v)))
_checker.checks("ports")(lambda v: not isinstance(v, str) or bool(_PORTS.match(v)))


def validator() -> jsonschema.protocols.Validator:
    schema = json.loads((HERE / "compose-spec.json").read_text())
    assert "2019-09" in schema["$schema"]  # the draft the schema declares
    jsonschema.Draft201909Validator.check_schema(schema)
    return jsonschema.Draft201909Validator(schema, format_checker=_checker)


def problems(doc: dict) -> list[str]:
    """Every violation of the Compose Specification, as 'path: message' lines."""
    return [f"{'/'.join(map(str, e.absolute_path)) or '(top)'}: {e.message}" for e in validator().iter_errors(doc)]


def example_data() -> dict:
    return yaml.safe_load(EXAMPLE.read_text())


def site_of(data: dict) -> Site:
    return site_from_dict(copy.deepcopy(data), "test-site", EXAMPLE_DIR)


def compose_of(data: dict, **opts) -> dict:
    return compose(site_of(data), "deploy/examples/site.yaml", Options(**opts))
