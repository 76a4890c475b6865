"""The tests' router: a real Zenoh router running exactly what ``eldercare deploy bus-secrets``
generates for the test's site (user/password for every session, default-deny access control), on
a free port of 127.0.0.1.

A service under test speaks as its own bus user: the site's ``bus`` section
(:meth:`SecureRouter.bus_section`) names the generated passwords directory (``bus.passwords_dir``),
from which every service, in the test's process or its own, takes the file of its instance's user.
A test playing other services speaks as the owner of each key (:meth:`SecureRouter.owners`,
helpers.key_owners).
"""
from __future__ import annotations

import subprocess
from pathlib import Path

from helpers.key_owners import KeyOwners
from helpers.procs import Router, eldercare, free_port, stop, wait_port
from services.common import buspolicy
from services.common.config.site import BusConfig, Site
from services.deploy import bussecrets


class SecureRouter(Router):
    def __init__(self, site: Site, out: Path, port: int | None = None):
        super().__init__(port or free_port())
        self.site, self.out = site, Path(out)
        layout = bussecrets.Layout(router_dir=str(self.out / "main" / "router"), listen=(self.endpoint,))
        bussecrets.write_bus_secrets(site, self.out, [buspolicy.one_box(site)], layout)
        self.config = self.out / "main" / "router" / "router.json5"
        self._owners: list[KeyOwners] = []

    # ------------------------------------------------------------------ the router process
    def start(self) -> None:
        log = self.out / "router.log"  # a file, not a pipe: a pipe nobody reads would stop the router once full
        with open(log, "a") as out:
            self.proc = eldercare("router", "--config", str(self.config), stdout=out, stderr=subprocess.STDOUT)
        try:
            wait_port(self.port)
        except TimeoutError:
            stop(self.proc)
            raise AssertionError(f"the test router did not start: {log.read_text()[-3000:]}") from None

    def close(self) -> None:
        for o in self._owners:
            o.close()
        self.stop()

    # ------------------------------------------------------------------ identities
    @property
    def passwords(self) -> Path:
        return self.out / "main" / "passwords"

    def bus_section(self) -> dict:
        """The site file's ``bus`` section: this router; each service its own user from the passwords directory."""
        return {"mode": "client", "connect": [self.endpoint], "passwords_dir": str(self.passwords)}

    def bus_config(self, user: str) -> BusConfig:
        return BusConfig(mode="client", connect=[self.endpoint], user=user, password_file=str(self.passwords / user))

    def owners(self) -> KeyOwners:
        """Sessions that say each key as its owner (closed with the router)."""
        o = KeyOwners(self.site, self.endpoint, self.passwords)
        self._owners.append(o)
        return o
