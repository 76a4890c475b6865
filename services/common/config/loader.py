"""Load a site YAML file and turn every problem into ``path: message`` lines."""
from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml
from pydantic import ValidationError

from ..camera import CalibrationError
from .site import Site


class ConfigError(Exception):
    """The site configuration is invalid; ``errors`` holds one ``path: message`` line per problem."""

    def __init__(self, source: str, errors: list[str]):
        self.source = source
        self.errors = errors
        super().__init__(f"{source}: {len(errors)} error(s)\n" + "\n".join(f"  {e}" for e in errors))


def _path(loc: tuple[Any, ...]) -> str:
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + str(part)
    return out or "(top level)"


def _message(err: dict) -> str:
    msg = err["msg"]
    for prefix in ("Value error, ", "Assertion failed, "):
        if msg.startswith(prefix):
            msg = msg[len(prefix):]
    if err["type"] == "extra_forbidden":
        msg = "unknown key (check the spelling; see `eldercare config schema`)"
    elif err["type"] == "missing":
        msg = "missing value" if err["loc"] and isinstance(err["loc"][-1], int) else "required key is missing"
    return msg


def format_errors(exc: ValidationError) -> list[str]:
    lines = []
    for err in exc.errors():
        loc = tuple(p for p in err["loc"] if not (isinstance(p, str) and (p.startswith("function-") or p.endswith("]"))))
        lines.append(f"{_path(loc)}: {_message(err)}")
    return lines


def site_from_dict(data: Any, source: str = "<site>", base_dir: Path | None = None) -> Site:
    if not isinstance(data, dict):
        raise ConfigError(source, [f"(top level): expected a mapping of keys, got {type(data).__name__}"])
    try:
        site = Site.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(source, format_errors(exc)) from None
    site._base_dir = base_dir or Path(".")
    errors = []
    for ri, room in enumerate(site.rooms):
        for ci, cam in enumerate(room.cameras):
            try:
                cam.calibration.camera(site._base_dir)
            except CalibrationError as exc:
                errors.append(f"rooms[{ri}].cameras[{ci}].calibration: {exc}")
    if errors:
        raise ConfigError(source, errors)
    return site


def load_site(path: str | Path) -> Site:
    path = Path(path)
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise ConfigError(str(path), ["file not found"]) from None
    except OSError as exc:
        raise ConfigError(str(path), [f"cannot read: {exc.strerror}"]) from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}" if mark else "?"
        raise ConfigError(str(path), [f"YAML syntax error at {where}: {getattr(exc, 'problem', exc)}"]) from None
    return site_from_dict(data, str(path), path.parent.resolve())
