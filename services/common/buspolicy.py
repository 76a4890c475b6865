"""Who may say what on the bus: one Zenoh identity per service instance, generated from the site.

Every session of a box's router authenticates with Zenoh's user/password (``transport.auth.usrpwd``):
the user is the service instance (:func:`user_of`), its password a random secret that
``eldercare deploy bus-secrets`` writes (services/deploy/bussecrets.py). The router's
``access_control`` block (:func:`access_control`) then allows each user exactly what its service
does, and nothing else (``default_permission: deny``):

- ``capture.<room>.<camera>``: puts its own camera's masks and state; reads its room's colour models;
- ``tracker.<room>``: reads its room's masks and camera states; puts its room's tracks and colour models;
- ``alarm`` (it also serves the dashboard): reads every room's tracks, camera states, alarms and
  service status; the only user that may put on ``eldercare/<site>/<room>/alarms/*``;
- ``notify``: reads alarms; ``mqtt`` (only when the site's ``mqtt`` section is enabled): reads alarms,
  camera states, status and tracks; ``operator`` (the demo's follower and other tools): reads alarms,
  camera states and status, puts nothing;
- every service puts its own ``status/<service>/<instance>`` and holds its own liveliness token
  ``alive/<service>/<instance>``; alarm, notify, mqtt and operator watch the site's tokens.

Zenoh checks a message against the rules of the session it comes from (``ingress``) and of the
session it goes to (``egress``); a rule's key expression must *include* the message's key. So an
identity gets: ingress ``put`` on what it publishes, ingress ``declare_subscriber`` and egress
``put`` on what it subscribes to, and egress ``declare_subscriber`` on the subscriptions of the
others that intersect what it publishes: without that a client never learns that anyone listens,
and Zenoh 1.x clients do not send a put nobody has subscribed to (capture also stops making
masks then). Deletes, queries and queryables are used by no service and stay denied.

Routers of other boxes of the site (linked over mutual TLS, docs/DEPLOY.md) are subjects by the
common name of their certificate (``box-<name>``), with the union of the rights of the services
that run on that box (:class:`Box`): masks and colour models never leave their box because no
service of another box subscribes to them.
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable

import zenoh

from . import keys, secrets
from .config.site import BusConfig, Site

OPERATOR = "operator"
SITE_SERVICES = ("alarm", "notify", "mqtt")


@dataclass(frozen=True)
class Identity:
    """What one session may do: keys it puts, subscribes to, holds tokens on, watches tokens on."""

    user: str
    service: str
    instance: str
    publish: tuple[str, ...] = ()
    subscribe: tuple[str, ...] = ()
    tokens: tuple[str, ...] = ()
    watch_alive: tuple[str, ...] = ()
    cert_common_name: str | None = None  # a linked box's router: matched by its certificate, not a user

    @property
    def subject(self) -> str:
        return f"box {self.cert_common_name}" if self.cert_common_name else self.user


@dataclass(frozen=True)
class Box:
    """One edge box of the site: its name, the rooms whose capture and tracker run there, and
    whether it runs the site services (alarm, notify, mqtt). A site with one box: :func:`one_box`."""

    name: str
    rooms: tuple[str, ...]
    site_services: bool = True

    @property
    def router_user(self) -> str:
        """The user this box's router gives when it dials another box's router."""
        return f"box.{self.name}"

    @property
    def common_name(self) -> str:
        return f"box-{self.name}"


def user_of(service: str, instance: str) -> str:
    """The Zenoh user of a service instance: ``capture.living.cam1``, ``tracker.living``, ``alarm``."""
    return service if instance == "main" else f"{service}.{instance}"


def credentials(cfg: BusConfig) -> tuple[str, str] | None:
    """The (user, password) this process's session gives its router, or None (no authentication).

    The user: ``bus.user`` when the configuration names one (tools, tests), else
    ``ELDERCARE_BUS_USER`` (set per container: every instance has its own). The password: the
    file ``bus.password_file`` when set, else the secret
    ``bus_password`` (``ELDERCARE_BUS_PASSWORD``, ``ELDERCARE_BUS_PASSWORD_FILE`` or
    ``$ELDERCARE_SECRETS_DIR/bus_password``). A user without a password is an error that names
    both (raised as zenoh.ZError, so the bus reports it in /readyz and keeps retrying)."""
    user = cfg.user or os.environ.get("ELDERCARE_BUS_USER", "").strip()
    if not user:
        return None
    try:
        if cfg.password_file:
            password, where = Path(cfg.password_file).read_text().strip(), f"file {cfg.password_file}"
        else:
            password, where = secrets.secret("bus_password"), secrets.describe("bus_password")
    except (OSError, RuntimeError) as exc:
        raise zenoh.ZError(f"bus user {user}: cannot read its password ({exc})") from None
    if not password:
        raise zenoh.ZError(f"bus user {user} has no password ({where}): set ELDERCARE_BUS_PASSWORD_FILE or "
                           f"$ELDERCARE_SECRETS_DIR/bus_password (eldercare deploy bus-secrets writes one per service)")
    if ":" in user:
        raise zenoh.ZError(f"bus user {user!r}: a Zenoh user name cannot contain ':'")
    return user, password


def own_session(cfg: BusConfig, service: str, instance: str, base_dir: Path) -> BusConfig:
    """The bus configuration a service instance opens its session with: ``cfg`` itself, unless it
    names ``passwords_dir`` and neither ``bus.user`` nor ``ELDERCARE_BUS_USER`` gives a user: then
    the instance's own user (:func:`user_of`) with that user's file in the directory (relative paths
    from ``base_dir``, the site file's directory)."""
    if cfg.user or os.environ.get("ELDERCARE_BUS_USER", "").strip() or not cfg.passwords_dir:
        return cfg
    user = user_of(service, instance)
    return cfg.model_copy(update={"user": user, "password_file": str(base_dir / cfg.passwords_dir / user)})


def describe_credentials(cfg: BusConfig) -> str:
    """Which bus user this process gives and where its password comes from, without the password."""
    user = cfg.user or os.environ.get("ELDERCARE_BUS_USER", "").strip()
    if not user:
        return "no bus user set (ELDERCARE_BUS_USER): a router with authentication refuses the session"
    where = f"file {cfg.password_file}" if cfg.password_file else secrets.describe("bus_password")
    return f"bus user {user}, password from {where}"


def one_box(site: Site, name: str = "main") -> Box:
    return Box(name, tuple(r.id for r in site.rooms), True)


def _own(site: str, service: str, instance: str) -> dict:
    return {"publish": (keys.status(site, service, instance),), "tokens": (keys.alive(site, service, instance),)}


def identities(site: Site, box: Box | None = None, operator: bool = True) -> list[Identity]:
    """The identities of the services that run on ``box`` (default: every service of the site)."""
    box = box or one_box(site)
    s = site.site
    unknown = sorted(set(box.rooms) - {r.id for r in site.rooms})
    if unknown:
        raise KeyError(f"box {box.name}: no room {', '.join(unknown)} in site {s!r} (rooms: {', '.join(r.id for r in site.rooms)})")
    out: list[Identity] = []
    for room in site.rooms:
        if room.id not in box.rooms:
            continue
        for cam in room.cameras:
            inst = f"{room.id}.{cam.id}"
            own = _own(s, "capture", inst)
            out.append(Identity(user_of("capture", inst), "capture", inst,
                                publish=(keys.masks(s, room.id, cam.id), keys.camera_state(s, room.id, cam.id), *own["publish"]),
                                subscribe=(keys.colour_models(s, room.id),), tokens=own["tokens"]))
        own = _own(s, "tracker", room.id)
        out.append(Identity(user_of("tracker", room.id), "tracker", room.id,
                            publish=(keys.tracks(s, room.id), keys.colour_models(s, room.id), *own["publish"]),
                            subscribe=(keys.all_masks(s, room.id), keys.all_camera_states(s, room.id)), tokens=own["tokens"]))
    if box.site_services:
        own = _own(s, "alarm", "main")
        out.append(Identity("alarm", "alarm", "main",
                            publish=(keys.all_alarms(s), *own["publish"]),
                            subscribe=(keys.all_tracks(s), keys.all_camera_states(s), keys.all_alarms(s), keys.all_status(s)),
                            tokens=own["tokens"], watch_alive=(keys.all_alive(s),)))
        own = _own(s, "notify", "main")
        out.append(Identity("notify", "notify", "main", publish=own["publish"], subscribe=(keys.all_alarms(s),),
                            tokens=own["tokens"], watch_alive=(keys.all_alive(s),)))
        if site.mqtt.enabled:
            own = _own(s, "mqtt", "main")
            out.append(Identity("mqtt", "mqtt", "main", publish=own["publish"],
                                subscribe=(keys.all_alarms(s), keys.all_camera_states(s), keys.all_status(s), keys.all_tracks(s)),
                                tokens=own["tokens"], watch_alive=(keys.all_alive(s),)))
    if operator:
        out.append(Identity(OPERATOR, OPERATOR, "main", subscribe=(keys.all_alarms(s), keys.all_camera_states(s), keys.all_status(s)),
                            watch_alive=(keys.all_alive(s),)))
    return out


def box_identity(site: Site, box: Box) -> Identity:
    """A linked box's router, as the router of another box sees it: the union of its services' rights."""
    ids = identities(site, box, operator=False)

    def union(attr: str) -> tuple[str, ...]:
        return tuple(dict.fromkeys(k for i in ids for k in getattr(i, attr)))
    return Identity(box.router_user, "router", box.name, publish=union("publish"), subscribe=union("subscribe"),
                    tokens=union("tokens"), watch_alive=union("watch_alive"), cert_common_name=box.common_name)


def _intersects(a: str, b: str) -> bool:
    return zenoh.KeyExpr(a).intersects(zenoh.KeyExpr(b))


def _rule(rid: str, flow: str, messages: list[str], key_exprs: Iterable[str]) -> dict | None:
    ke = list(dict.fromkeys(key_exprs))
    if not ke:
        return None
    return {"id": rid, "permission": "allow", "flows": [flow], "messages": messages, "key_exprs": ke}


def rules_of(ident: Identity, everyone: list[Identity]) -> list[dict]:
    """The allow rules of one identity (``everyone``: all identities that subscribe anywhere on the site)."""
    heard = [s for other in everyone if other is not ident for s in other.subscribe
             if any(_intersects(s, p) for p in ident.publish)]
    rid = ident.subject
    rules = [
        _rule(f"{rid}: put", "ingress", ["put"], ident.publish),
        _rule(f"{rid}: subscribe", "ingress", ["declare_subscriber"], ident.subscribe),
        _rule(f"{rid}: receive", "egress", ["put"], ident.subscribe),
        _rule(f"{rid}: see subscribers", "egress", ["declare_subscriber"], heard),
        _rule(f"{rid}: liveliness token", "ingress", ["liveliness_token"], ident.tokens),
        _rule(f"{rid}: watch liveliness", "ingress", ["declare_liveliness_subscriber", "liveliness_query"], ident.watch_alive),
        _rule(f"{rid}: see liveliness", "egress", ["liveliness_token"], ident.watch_alive),
    ]
    return [r for r in rules if r is not None]


def access_control(local: list[Identity], linked: list[Identity] = ()) -> dict:
    """The router's ``access_control`` block: ``local`` sessions by user name, ``linked`` box routers
    by certificate common name; everything not allowed is denied."""
    everyone = [*local, *linked]
    rules: list[dict] = []
    subjects: list[dict] = []
    policies: list[dict] = []
    for ident in everyone:
        mine = rules_of(ident, everyone)
        if not mine:
            continue
        rules.extend(mine)
        subject = {"id": ident.subject}
        if ident.cert_common_name:
            subject["cert_common_names"] = [ident.cert_common_name]
        else:
            subject["usernames"] = [ident.user]
        subjects.append(subject)
        policies.append({"id": ident.subject, "rules": [r["id"] for r in mine], "subjects": [ident.subject]})
    return {"enabled": True, "default_permission": "deny", "rules": rules, "subjects": subjects, "policies": policies}
