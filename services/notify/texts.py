"""Short message texts per language: who, where and since when.

Built-in templates exist for English and Spanish; a site overrides or adds any of them under
``notify.languages.<lang>.<name>``. Placeholders: ``{who}`` (the person), ``{room}``, ``{since}``
(local time the situation began, HH:MM), ``{zone}``, ``{camera}``, ``{by}`` (who acknowledged),
``{why}`` (the alarm's reason: why a room is not watched).

A time that cannot be shown (a bad clock, a broken message) renders as ``?``, never an error:
an alarm with a strange ``started_ns`` is still sent.
"""
from __future__ import annotations

import string
from datetime import datetime, timezone
from zoneinfo import ZoneInfo, ZoneInfoNotFoundError

BUILTIN: dict[str, dict[str, str]] = {
    "en": {
        "fall": "eldercare ALARM: {who} may have fallen in {room}, on the floor since {since}. Please check now.",
        "zone": "eldercare ALERT: {who} is at the {zone} ({room}) since {since}. Please check.",
        "inactivity": "eldercare ALERT: nobody has moved at home since {since}. Please check on {who}.",
        "camera_offline": "eldercare technical: camera {camera} in {room} is offline since {since}.",
        "not_watching": "eldercare is not watching {room} since {since}: {why}. Please check the system.",
        "not_watching_resolved": "eldercare is watching {room} again (it was not watched since {since}).",
        "acknowledged": "eldercare: {by} is taking care of the alarm in {room} ({since}).",
        "resolved": "eldercare: the alarm in {room} ({since}) is over.",
        "cancelled": "eldercare: the alarm in {room} ({since}) was a false alarm and is cancelled.",
        "call_prompt": "Press 1 to acknowledge the alarm.",
        "call_thanks": "Thank you. The alarm is acknowledged.",
        "call_retry": "That was not 1.",
        "call_closed": "This alarm is already acknowledged or over. Nothing was changed.",
        "call_unknown_contact": "This number is not a contact of this alarm. Nothing was changed.",
        "someone": "someone",
        "every_room": "every room",
        "voice": "en-US",
    },
    "es": {
        "fall": "ALARMA eldercare: {who} puede haberse caído en {room}, en el suelo desde las {since}. Compruébelo ya.",
        "zone": "AVISO eldercare: {who} está en {zone} ({room}) desde las {since}. Compruébelo.",
        "inactivity": "AVISO eldercare: nadie se ha movido en casa desde las {since}. Compruebe cómo está {who}.",
        "camera_offline": "eldercare técnico: la cámara {camera} de {room} está desconectada desde las {since}.",
        "not_watching": "eldercare no está vigilando {room} desde las {since}: {why}. Revise el sistema.",
        "not_watching_resolved": "eldercare vuelve a vigilar {room} (sin vigilar desde las {since}).",
        "acknowledged": "eldercare: {by} se ocupa de la alarma en {room} ({since}).",
        "resolved": "eldercare: la alarma en {room} ({since}) ha terminado.",
        "cancelled": "eldercare: la alarma en {room} ({since}) era falsa y se ha cancelado.",
        "call_prompt": "Pulse 1 para confirmar la alarma.",
        "call_thanks": "Gracias. La alarma está confirmada.",
        "call_retry": "Eso no era un 1.",
        "call_closed": "Esta alarma ya está confirmada o ha terminado. No se ha cambiado nada.",
        "call_unknown_contact": "Este número no es un contacto de esta alarma. No se ha cambiado nada.",
        "someone": "alguien",
        "every_room": "todas las habitaciones",
        "voice": "es-ES",
    },
}
NAMES = tuple(BUILTIN["en"])
PLACEHOLDERS = ("who", "room", "since", "zone", "camera", "by", "why")


class _Blank(dict):
    def __missing__(self, key: str) -> str:
        return "?"


def check_templates(languages: dict[str, dict[str, str]]) -> list[str]:
    """Problems of the site's templates as ``notify.languages.<lang>.<name>: message`` lines."""
    errors = []
    for lang, table in languages.items():
        for name, text in table.items():
            where = f"notify.languages.{lang}.{name}"
            if name not in NAMES:
                errors.append(f"{where}: unknown template (known: {', '.join(NAMES)})")
                continue
            try:
                fields = [f for _, f, _, _ in string.Formatter().parse(text) if f is not None]
            except ValueError as exc:
                errors.append(f"{where}: {exc}")
                continue
            bad = [f for f in fields if f not in PLACEHOLDERS]
            if bad:
                errors.append(f"{where}: unknown placeholder {{{bad[0]}}} (known: {', '.join(PLACEHOLDERS)})")
    return errors


class Texts:
    """Renders templates; a language nobody configured falls back to English, per template."""

    def __init__(self, languages: dict[str, dict[str, str]] | None = None, tz: str = "UTC"):
        self.tables = {lang: dict(t) for lang, t in BUILTIN.items()}
        for lang, table in (languages or {}).items():
            self.tables.setdefault(lang, {}).update(table)
        try:
            self.tz = ZoneInfo(tz)
        except (ZoneInfoNotFoundError, ValueError):
            self.tz = timezone.utc

    def template(self, lang: str, name: str) -> str:
        return self.tables.get(lang, {}).get(name) or self.tables["en"][name]

    def since(self, t_ns: int) -> str:
        try:
            return datetime.fromtimestamp(t_ns / 1e9, self.tz).strftime("%H:%M")
        except (OverflowError, OSError, ValueError, TypeError):
            return "?"

    def render(self, lang: str, name: str, **values: str | None) -> str:
        vals = _Blank({k: v for k, v in values.items() if v is not None})
        vals.setdefault("who", self.template(lang, "someone"))
        try:
            return self.template(lang, name).format_map(vals)
        except (ValueError, KeyError, IndexError, AttributeError, TypeError):  # a site template we cannot fill: the English one
            return self.tables["en"][name].format_map(vals)
