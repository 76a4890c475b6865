"""A test that plays other services on a secured router says each key as the bus user allowed to say it.

The router runs the access control that ``eldercare deploy bus-secrets`` generates for the site
(services.common.buspolicy): only ``capture.<room>.<camera>`` may put that camera's masks, only
``alarm`` may put alarms. A test that plays a tracker, a capture or the alarm service, or that
feeds a service bad messages, therefore sends each message as the service whose key it is (a
buggy or compromised service, which is what a bad message on a secured bus can still come from),
listens as a user allowed to hear the key, and holds a liveliness token as the service whose token
it is; one session per user, opened when first needed, with the password file
``eldercare deploy bus-secrets`` wrote for it.
"""
from __future__ import annotations

from pathlib import Path

import zenoh

from services.common import buspolicy
from services.common.bus import Bus
from services.common.config.site import BusConfig, Site

LISTENERS = (buspolicy.OPERATOR, "alarm")  # who listens for a test, in this order of preference


class KeyOwners:
    def __init__(self, site: Site, endpoint: str, passwords: Path, open_timeout_s: float = 15.0):
        self.site, self.endpoint, self.passwords, self.open_timeout_s = site, endpoint, Path(passwords), open_timeout_s
        self.identities = buspolicy.identities(site)
        self.buses: dict[str, Bus] = {}
        self._users: dict[tuple[str, str, tuple[str, ...]], str | None] = {}  # (key, what, preferred) -> user: a feeder asks 15 times a second

    def _first(self, key: str, attr: str, prefer: tuple[str, ...] = ()) -> str | None:
        """The first user (``prefer`` first) whose ``attr`` key expressions include ``key``; remembered per key."""
        if (key, attr, prefer) not in self._users:
            k = zenoh.KeyExpr(key)
            ranked = sorted(self.identities, key=lambda i: prefer.index(i.user) if i.user in prefer else len(prefer))
            self._users[key, attr, prefer] = next((i.user for i in ranked if any(zenoh.KeyExpr(p).includes(k) for p in getattr(i, attr))), None)
        return self._users[key, attr, prefer]

    def owner(self, key: str) -> str:
        """The user allowed to put ``key``; the tracker of the first room when no one is (the router drops it)."""
        return self._first(key, "publish") or buspolicy.user_of("tracker", self.site.rooms[0].id)

    def listener(self, key: str) -> str:
        """A user allowed to subscribe to ``key`` (the operator or the alarm service where they may)."""
        user = self._first(key, "subscribe", LISTENERS)
        if user is None:
            raise AssertionError(f"no bus user of site {self.site.site} may subscribe to {key}")
        return user

    def bus(self, user: str) -> Bus:
        if user not in self.buses:
            cfg = BusConfig(mode="client", connect=[self.endpoint], user=user, password_file=str(self.passwords / user))
            bus = Bus(cfg, f"test/{user}")
            bus.open_in_background()
            if not bus.wait_open(self.open_timeout_s):
                bus.close()
                raise AssertionError(f"bus user {user}: no session with {self.endpoint} after {self.open_timeout_s} s ({bus.readiness()})")
            self.buses[user] = bus
        return self.buses[user]

    def publish(self, key: str, payload) -> bool:
        return self.bus(self.owner(key)).publish(key, payload)

    def subscribe(self, key: str, handler, expected=None, **kw):
        return self.bus(self.listener(key)).subscribe(key, handler, expected, **kw)

    def liveliness_token(self, key: str) -> None:
        user = self._first(key, "tokens")
        if user is None:
            raise AssertionError(f"no bus user of site {self.site.site} may hold the liveliness token {key}")
        self.bus(user).liveliness_token(key)

    def close(self) -> None:
        for bus in self.buses.values():
            bus.close()
        self.buses.clear()
