"""What every service's HTTP side checks before any route sees a request.

An ASGI middleware, in this order:
1. the ``Host`` header must be one of the box's names (DNS rebinding: a page on evil.example
   whose name later resolves to the box must not read it); IP literals, localhost, the box's
   host names, the names the site gives its services (compose names, configured URLs) and
   ``reliability.http.allowed_hosts`` pass; anything else gets 400;
2. a request body larger than ``reliability.http.max_body_bytes`` gets 413 before more than
   that is read (a declared ``Content-Length`` is refused before reading anything);
3. a route the service marks as protected gets 401 unless it carries the bearer token, before
   its body is parsed (so a bad body without a token is 401, not 422); 503 when no token is
   configured at all.
Tokens are compared as bytes in constant time (a non-ASCII token is a 401, never a 500).
"""
from __future__ import annotations

import hmac
import ipaddress
import json
import socket
from typing import Awaitable, Callable
from urllib.parse import urlsplit

from .config.site import Site

Scope = dict
BODY_METHODS = (b"POST", b"PUT", b"PATCH", b"DELETE")


def tokens_equal(given: str | bytes | None, expected: str | None) -> bool:
    """Constant-time comparison of two tokens as bytes (any characters)."""
    if given is None or expected is None:
        return False
    a = given if isinstance(given, bytes) else given.encode("utf-8", "surrogateescape")
    return hmac.compare_digest(a, expected.encode("utf-8", "surrogateescape"))


def site_hosts(site: Site) -> set[str]:
    """Host names this site's services answer to, besides IP literals and localhost."""
    names = {"localhost", "zenoh", "alarm", "notify"}
    try:
        hn = socket.gethostname()
        names |= {hn, f"{hn}.local", socket.getfqdn()}
    except OSError:  # pragma: no cover - no host name at all
        pass
    for room in site.rooms:
        names.add(f"tracker-{room.id}")
        names |= {f"capture-{room.id}-{c.id}" for c in room.cameras}
    for url in (site.notify.public_base_url, site.notify.alarm_api_url):
        if url:
            names.add(urlsplit(url).hostname or "")
    for ep in (site.services.capture, site.services.tracker, site.services.alarm, site.services.notify):
        names.add(ep.host)
    names |= set(site.reliability.http.allowed_hosts)
    return {n.lower().rstrip(".") for n in names if n}


def host_allowed(host: str | None, allowed: set[str]) -> bool:
    if host is None or "*" in allowed:
        return True
    name = host.strip().lower()
    if name.startswith("["):  # [::1]:8300
        name = name[1:name.find("]")] if "]" in name else name[1:]
    elif name.count(":") == 1:
        name = name.split(":", 1)[0]
    name = name.rstrip(".")
    try:
        ipaddress.ip_address(name)
        return True  # an IP literal cannot be a rebound name
    except ValueError:
        pass
    return name in allowed or name.endswith(".localhost")


async def _answer(send, status: int, detail: str, headers: list[tuple[bytes, bytes]] = ()) -> None:
    body = json.dumps({"detail": detail}).encode()
    await send({"type": "http.response.start", "status": status,
                "headers": [(b"content-type", b"application/json"), (b"content-length", str(len(body)).encode()), *headers]})
    await send({"type": "http.response.body", "body": body})


class Guard:
    """ASGI middleware: Host allow-list, body cap, bearer token on protected routes."""

    def __init__(self, app, *, allowed_hosts: Callable[[], set[str]], max_body: Callable[[], int],
                 protected: Callable[[dict], bool] = lambda scope: False,
                 token: Callable[[], str | None] = lambda: None):
        self.app, self.allowed_hosts, self.max_body, self.protected, self.token = app, allowed_hosts, max_body, protected, token
        self.refused: dict[str, int] = {}

    def _count(self, why: str) -> None:
        self.refused[why] = self.refused.get(why, 0) + 1

    async def __call__(self, scope: Scope, receive: Callable[[], Awaitable[dict]], send) -> None:
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        headers = {}
        for k, v in scope.get("headers", []):
            headers.setdefault(k.lower(), v)
        host = headers.get(b"host")
        if not host_allowed(host.decode("latin-1") if host is not None else None, self.allowed_hosts()):
            self._count("host")
            return await _answer(send, 400, "this service does not answer to that Host name "
                                            "(add it to reliability.http.allowed_hosts of the site file)")
        limit = self.max_body()
        declared = headers.get(b"content-length")
        if declared is not None:
            if not declared.strip().isdigit():
                self._count("content-length")
                return await _answer(send, 400, "bad Content-Length")
            if int(declared) > limit:
                self._count("body")
                return await _answer(send, 413, f"request body of {int(declared)} bytes is over the limit of {limit}")
        method, path = scope.get("method", "GET"), scope.get("path", "")
        if self.protected(scope):
            expected = self.token()
            if expected is None:
                self._count("no-token")
                return await _answer(send, 503, f"{path} needs the API token, and no API token is configured "
                                                "(set ELDERCARE_API_TOKEN or the secret file api_token)")
            auth = headers.get(b"authorization", b"")
            scheme, _, given = auth.partition(b" ")
            if scheme.lower() != b"bearer" or not tokens_equal(given.strip(), expected):
                self._count("token")
                return await _answer(send, 401, "missing or wrong bearer token (send Authorization: Bearer <token>)",
                                     [(b"www-authenticate", b"Bearer")])
        if method.encode() not in BODY_METHODS and declared in (None, b"0") and b"transfer-encoding" not in headers:
            return await self.app(scope, receive, send)  # no body: the app keeps the real receive (SSE disconnects)
        chunks, size = [], 0
        while True:
            message = await receive()
            if message["type"] != "http.request":
                return  # the client went away
            chunk = message.get("body", b"")
            size += len(chunk)
            if size > limit:
                self._count("body")
                return await _answer(send, 413, f"request body is over the limit of {limit} bytes")
            chunks.append(chunk)
            if not message.get("more_body", False):
                break
        body = b"".join(chunks)
        replayed = False

        async def replay() -> dict:
            nonlocal replayed
            if not replayed:
                replayed = True
                return {"type": "http.request", "body": body, "more_body": False}
            return await receive()

        return await self.app(scope, replay, send)
