"""Secrets come from the environment or from secret files, never from the site YAML.

``secret("twilio_auth_token")`` looks, in order, at
1. the variable ``ELDERCARE_TWILIO_AUTH_TOKEN``;
2. the file named by ``ELDERCARE_TWILIO_AUTH_TOKEN_FILE``;
3. the file ``$ELDERCARE_SECRETS_DIR/twilio_auth_token`` (default directory ``/run/secrets``,
   where Docker mounts secrets).
Known aliases (``TWILIO_ACCOUNT_SID``, ``TWILIO_AUTH_TOKEN``) are honoured too.
Values are never logged; :func:`describe` tells where a secret came from without its value.

Bearer tokens (``api_token``) must be at least ``reliability.http.min_token_chars`` (32)
characters and must not be a placeholder such as the one of ``deploy/secrets.env.example``:
:func:`token_problem` says why one cannot be used, and the services refuse to start with it.
"""
from __future__ import annotations

import os
from pathlib import Path

ALIASES = {"twilio_account_sid": "TWILIO_ACCOUNT_SID", "twilio_auth_token": "TWILIO_AUTH_TOKEN"}
NAMES = ("twilio_account_sid", "twilio_auth_token", "api_token", "webhook_secret")


class SecretError(RuntimeError):
    """A secret is configured (``..._FILE``) but cannot be read; the message names the file."""


def _lookup(name: str) -> tuple[str | None, str]:
    var = f"ELDERCARE_{name.upper()}"
    if os.environ.get(var):
        return os.environ[var].strip(), f"environment {var}"
    alias = ALIASES.get(name)
    if alias and os.environ.get(alias):
        return os.environ[alias].strip(), f"environment {alias}"
    file_var = f"{var}_FILE"
    if os.environ.get(file_var):
        path = Path(os.environ[file_var])
        try:
            return path.read_text().strip(), f"file {path}"
        except OSError as exc:
            raise SecretError(f"secret {name}: {file_var} points to {path}, which cannot be read ({exc.strerror})") from None
    path = Path(os.environ.get("ELDERCARE_SECRETS_DIR", "/run/secrets")) / name
    if path.is_file():
        return path.read_text().strip(), f"file {path}"
    return None, "not set"


PLACEHOLDERS = frozenset({"change-me-to-a-long-random-string", "change-me", "changeme", "secret", "password", "token",
                          "replace-me", "your-token-here", "xxx"})
TOKENS = ("api_token",)


def token_problem(name: str, min_chars: int = 32) -> str | None:
    """Why the bearer token ``name`` cannot be used (unreadable, a placeholder, too short), or None
    (also when it is not configured at all: the features that need it are off and say so)."""
    try:
        value, where = _lookup(name)
    except SecretError as exc:
        return str(exc)
    if not value:
        return None
    if value.lower() in PLACEHOLDERS or value.lower().startswith("change-me"):
        return f"secret {name} ({where}) is the placeholder of deploy/secrets.env.example; set a random one (e.g. openssl rand -hex 32)"
    if len(value) < min_chars:
        return f"secret {name} ({where}) has {len(value)} characters; at least {min_chars} are needed (e.g. openssl rand -hex 32)"
    if not value.isascii() or not value.isprintable():
        return f"secret {name} ({where}) holds characters that cannot travel in an HTTP header (use letters, digits, - and _)"
    return None


def secret(name: str) -> str | None:
    """The secret's value, or None when it is not configured (SecretError when its file cannot be read)."""
    return _lookup(name)[0] or None


def describe(name: str) -> str:
    """Where a secret comes from (for /status), without its value."""
    try:
        return _lookup(name)[1]
    except SecretError as exc:
        return f"unreadable: {exc}"
