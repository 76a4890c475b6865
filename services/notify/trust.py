"""What notify believes of the bus (defence in depth, behind the router's access control).

- **Closing events are checked.** A ``cancelled``, ``resolved`` or ``acknowledged`` event stops an
  escalation only once the alarm service's REST API (``GET /alarms/{id}``, bearer token) says the
  alarm is in that state (or closed): a forged cancel on the bus must not silence a real fall.
  While the API cannot be asked, the escalation goes on and the check is retried.
- **Texts say only what the site and the alarm's typed fields say.** The person is the site's
  resident, the room the site's name for it, a zone or a camera only when the site has one of
  that id in that room, and a ``not_watching`` reason only in the words of the causes the alarm
  service and notify raise (numbers re-formatted, names from the site): never free text that
  arrived on the bus.
"""
from __future__ import annotations

import json
import re
import urllib.error
import urllib.request

CAMERA_STATES = ("online", "offline", "reconnecting", "settling", "stopped")


def alarm_state(base_url: str, alarm_id: str, token: str | None, timeout: float) -> tuple[str | None, str | None]:
    """(state, None) as the alarm service has it; (None, error) when it cannot say: the error says
    whether it is worth asking again (``unknown alarm`` is final, network errors are not)."""
    req = urllib.request.Request(f"{base_url.rstrip('/')}/alarms/{urllib.request.quote(alarm_id, safe='')}",
                                 headers={"Authorization": f"Bearer {token}"} if token else {})
    try:
        with urllib.request.urlopen(req, timeout=timeout) as resp:
            state = json.loads(resp.read(1 << 20)).get("state")
    except urllib.error.HTTPError as exc:
        return None, "unknown alarm" if exc.code == 404 else f"HTTP {exc.code}"
    except (urllib.error.URLError, OSError, ValueError, AttributeError) as exc:
        return None, f"{type(exc).__name__}: {getattr(exc, 'reason', exc)}"
    return (state, None) if isinstance(state, str) else (None, "no state in the answer")


def confirms(event_state: str, api_state: str) -> bool:
    """Does the alarm service's state bear out a closing event? (An acknowledged alarm may be resolved since.)"""
    if event_state == "acknowledged":
        return api_state in ("acknowledged", "resolved")
    return api_state in ("resolved", "cancelled")


_CAMERAS_DOWN = re.compile(r"^no camera online \((?P<list>[^()]*)\)$")
_TRACKER_SILENT = re.compile(r"^its tracker sent nothing for (?P<s>\d{1,9}) s$")
_STORE = re.compile(r"^alarms cannot be stored\b")
_GONE = re.compile(r"^(?P<what>the alarm service is not running|notify cannot reach the Zenoh router) \(gone for (?P<s>\d{1,9}) s\)$")


def why_text(reason: str | None, cameras: frozenset[str]) -> str:
    """A not_watching reason, rebuilt from its known causes; anything else is not repeated."""
    out = []
    for part in (reason or "").split("; "):
        if m := _CAMERAS_DOWN.match(part):
            pairs = [p.split(" ", 1) for p in m["list"].split(", ") if " " in p]
            named = [f"{c} {s}" for c, s in pairs if c in cameras and s in CAMERA_STATES]
            out.append("no camera online" + (f" ({', '.join(named)})" if named else ""))
        elif m := _TRACKER_SILENT.match(part):
            out.append(f"its tracker sent nothing for {int(m['s'])} s")
        elif _STORE.match(part):
            out.append("alarms cannot be stored (they are still sent)")
        elif m := _GONE.match(part):
            out.append(f"{m['what']} (gone for {int(m['s'])} s)")
    return "; ".join(dict.fromkeys(out)) or "see the dashboard for why"
