"""Key expressions of the bus (see docs/ARCHITECTURE.md).

    eldercare/<site>/<room>/cam/<camera>/masks        capture -> tracker   (masks, statistics)
    eldercare/<site>/<room>/cam/<camera>/state        capture -> all       (online/offline)
    eldercare/<site>/<room>/colour                    tracker -> capture   (race colour models)
    eldercare/<site>/<room>/tracks                    tracker -> alarm     (tracks per iteration)
    eldercare/<site>/<room>/alarms/<alarm-id>         alarm   -> notify    (alarm state changes)
    eldercare/<site>/status/<service>/<instance>      every service        (periodic status)
    eldercare/<site>/alive/<service>/<instance>       liveliness tokens
"""
from __future__ import annotations

import re

ROOT = "eldercare"
_CHUNK = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")


def chunk(value: str, what: str = "key chunk") -> str:
    if not isinstance(value, str) or not _CHUNK.match(value):
        raise ValueError(f"{what} {value!r} is not a valid key-expression chunk (letters, digits, '_', '-', '.'; no '@', '/', '*')")
    return value


def _key(*parts: str) -> str:
    return "/".join((ROOT, *parts))


def masks(site: str, room: str, camera: str) -> str:
    return _key(chunk(site, "site"), chunk(room, "room"), "cam", chunk(camera, "camera"), "masks")


def camera_state(site: str, room: str, camera: str) -> str:
    return _key(chunk(site, "site"), chunk(room, "room"), "cam", chunk(camera, "camera"), "state")


def colour_models(site: str, room: str) -> str:
    return _key(chunk(site, "site"), chunk(room, "room"), "colour")


def tracks(site: str, room: str) -> str:
    return _key(chunk(site, "site"), chunk(room, "room"), "tracks")


def alarm(site: str, room: str, alarm_id: str) -> str:
    return _key(chunk(site, "site"), chunk(room, "room"), "alarms", chunk(alarm_id, "alarm id"))


def status(site: str, service: str, instance: str) -> str:
    return _key(chunk(site, "site"), "status", chunk(service, "service"), chunk(instance, "instance"))


def alive(site: str, service: str, instance: str) -> str:
    return _key(chunk(site, "site"), "alive", chunk(service, "service"), chunk(instance, "instance"))


def all_masks(site: str, room: str = "*") -> str:
    return _key(chunk(site, "site"), room, "cam", "*", "masks")


def all_camera_states(site: str, room: str = "*") -> str:
    return _key(chunk(site, "site"), room, "cam", "*", "state")


def all_tracks(site: str) -> str:
    return _key(chunk(site, "site"), "*", "tracks")


def all_alarms(site: str) -> str:
    return _key(chunk(site, "site"), "*", "alarms", "*")


def all_status(site: str) -> str:
    return _key(chunk(site, "site"), "status", "**")


def all_alive(site: str) -> str:
    return _key(chunk(site, "site"), "alive", "*", "*")


def everything(site: str) -> str:
    return _key(chunk(site, "site"), "**")


def parts(key: str) -> list[str]:
    return str(key).split("/")
