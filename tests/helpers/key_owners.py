"""A test that plays other services on a secured router says each key as the bus user allowed to say it.

The router runs the access control that ``eldercare deploy bus-secrets`` generates for the site
(services.common.buspolicy): only ``capture.<room>.<camera>`` may put that camera's masks, only
``alarm`` may put alarms. A drill that feeds a service bad messages therefore sends each one as
the service whose key it is (a buggy or compromised service, which is what a bad message on a
secured bus can still come from); one session per user, opened when first needed, with the
password file ``eldercare deploy bus-secrets`` wrote for it.
"""
from __future__ import annotations

from pathlib import Path

import zenoh

from services.common import buspolicy
from services.common.bus import Bus
from services.common.config.site import BusConfig, Site


class KeyOwners:
    def __init__(self, site: Site, endpoint: str, passwords: Path, open_timeout_s: float = 15.0):
        self.site, self.endpoint, self.passwords, self.open_timeout_s = site, endpoint, Path(passwords), open_timeout_s
        self.identities = buspolicy.identities(site)
        self.buses: dict[str, Bus] = {}

    def owner(self, key: str) -> str:
        """The user allowed to put ``key``; the tracker of the room when no one is (a room the site does not have)."""
        k = zenoh.KeyExpr(key)
        for ident in self.identities:
            if any(zenoh.KeyExpr(p).includes(k) for p in ident.publish):
                return ident.user
        return buspolicy.user_of("tracker", self.site.rooms[0].id)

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

    def close(self) -> None:
        for bus in self.buses.values():
            bus.close()
        self.buses.clear()
