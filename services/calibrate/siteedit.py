"""Write one camera's calibration into a site YAML file, keeping the rest of the text as it was.

The file is parsed into nodes (``yaml.compose``, which knows where every value starts and ends
in the text) and only the camera's ``calibration`` value is replaced (or added, or the camera
appended to its room with ``source``); comments and layout elsewhere stay.  The result is
parsed again and must equal the old document with just that change; if it does not (an unusual
layout), the whole document is written out by ``yaml.safe_dump`` instead and ``kept_layout`` is
False (comments are then lost; the backup keeps them).
"""
from __future__ import annotations

import copy
from dataclasses import dataclass

import yaml

from . import CalibrateError
from .markers import yaml_problem


@dataclass
class SiteEdit:
    old_text: str
    new_text: str
    kept_layout: bool
    added_camera: bool


def _flow(value) -> str:
    text = yaml.safe_dump(value, default_flow_style=True, sort_keys=False, width=1 << 20).strip()
    return text[:-3].strip() if text.endswith("...") else text


def _block(mapping: dict, indent: int) -> list[str]:
    return [" " * indent + f"{k}: {_flow(v)}" for k, v in mapping.items()]


def _end(node) -> int:
    """Where a node's own text ends (a block collection ends with its last value, not at the next line)."""
    if isinstance(node, yaml.MappingNode) and not node.flow_style and node.value:
        return _end(node.value[-1][1])
    if isinstance(node, yaml.SequenceNode) and not node.flow_style and node.value:
        return _end(node.value[-1])
    return node.end_mark.index


def _line_end(text: str, i: int) -> int:
    j = text.find("\n", i)
    return len(text) if j < 0 else j


def _get(node, key: str):
    if isinstance(node, yaml.MappingNode):
        for k, v in node.value:
            if isinstance(k, yaml.ScalarNode) and k.value == key:
                return k, v
    return None, None


def _find(seq, ident: str):
    if not isinstance(seq, yaml.SequenceNode):
        return None, -1
    for i, item in enumerate(seq.value):
        _, v = _get(item, "id")
        if isinstance(v, yaml.ScalarNode) and v.value == ident:
            return item, i
    return None, -1


def _text_edit(text: str, room_id: str, camera_id: str, calibration: dict, source: str | None) -> str:
    root = yaml.compose(text)
    _, rooms = _get(root, "rooms")
    room, _ = _find(rooms, room_id)
    _, cams = _get(room, "cameras")
    cam, _ = _find(cams, camera_id)
    if cam is None:  # append the camera to the room
        if cams.flow_style or not cams.value:
            raise ValueError("flow-style camera list")
        first = cams.value[0]
        line_start = text.rfind("\n", 0, first.start_mark.index) + 1
        dash = text.index("-", line_start)
        col = dash - line_start
        lines = [" " * col + f"- id: {_flow(camera_id)}", " " * (col + 2) + f"source: {_flow(source)}",
                 " " * (col + 2) + "calibration:"] + _block(calibration, col + 4)
        at = _line_end(text, _end(cams))
        return text[:at] + "\n" + "\n".join(lines) + text[at:]
    key, value = _get(cam, "calibration")
    if cam.flow_style:
        if key is None:
            at = cam.end_mark.index - 1  # the closing brace
            return text[:at].rstrip() + f", calibration: {_flow(calibration)}" + text[at:]
        return text[:value.start_mark.index] + _flow(calibration) + text[_end(value):]
    col = cam.value[0][0].start_mark.column
    block = "\n".join(_block(calibration, col + 2))
    if key is None:
        at = _line_end(text, _end(cam))
        return text[:at] + "\n" + " " * col + "calibration:\n" + block + text[at:]
    end = _end(value)
    rest = text[end:_line_end(text, end)]
    if rest.strip().startswith("#"):  # a comment on the old value's last line went with it
        end += len(rest)
    return text[:key.end_mark.index] + ":\n" + block + text[end:]


def set_camera_calibration(text: str, source_name: str, room_id: str, camera_id: str, calibration: dict,
                           source: str | None = None) -> SiteEdit:
    """The site text with ``calibration`` (inline K, dist, rvec, tvec, image_size) for one camera.

    A camera not in the room is added when ``source`` is given; otherwise CalibrateError (exit 2),
    as for an unknown room or a file that is not a site document."""
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise CalibrateError(f"{source_name}: {yaml_problem(exc)}", 2) from None
    if not isinstance(data, dict) or not isinstance(data.get("rooms"), list):
        raise CalibrateError(f"{source_name}: not a site file (expected a mapping with a list of rooms)", 2)
    expected = copy.deepcopy(data)
    rooms = [r for r in expected["rooms"] if isinstance(r, dict)]
    room = next((r for r in rooms if str(r.get("id")) == room_id), None)
    if room is None:
        raise CalibrateError(f"{source_name}: no room {room_id!r} (rooms: {', '.join(str(r.get('id')) for r in rooms)})", 2)
    cams = room.setdefault("cameras", [])
    if not isinstance(cams, list):
        raise CalibrateError(f"{source_name}: room {room_id!r}: cameras is not a list", 2)
    cam = next((c for c in cams if isinstance(c, dict) and str(c.get("id")) == camera_id), None)
    added = cam is None
    if added:
        if not source:
            known = ", ".join(str(c.get("id")) for c in cams if isinstance(c, dict)) or "none"
            raise CalibrateError(f"{source_name}: no camera {camera_id!r} in room {room_id!r} (cameras: {known}); "
                                 "add it to the site file, or give --source to add it", 2)
        cams.append({"id": camera_id, "source": source, "calibration": calibration})
    else:
        cam["calibration"] = calibration
    try:
        new = _text_edit(text, room_id, camera_id, calibration, source)
        if yaml.safe_load(new) == expected:
            return SiteEdit(text, new if new.endswith("\n") else new + "\n", True, added)
    except (ValueError, AttributeError, TypeError, yaml.YAMLError):
        pass
    return SiteEdit(text, yaml.safe_dump(expected, sort_keys=False, width=120), False, added)
