"""Secrets come from the environment or from secret files, never from the site YAML.

``secret("twilio_auth_token")`` looks, in order, at
1. the variable ``ELDERCARE_TWILIO_AUTH_TOKEN``;
2. the file named by ``ELDERCARE_TWILIO_AUTH_TOKEN_FILE``;
3. the file ``$ELDERCARE_SECRETS_DIR/twilio_auth_token`` (default directory ``/run/secrets``,
   where Docker mounts secrets).
Known aliases (``TWILIO_ACCOUNT_SID``, ``TWILIO_AUTH_TOKEN``) are honoured too.
Values are never logged; :func:`describe` tells where a secret came from without its value.
"""
from __future__ import annotations

import os
from pathlib import Path

ALIASES = {"twilio_account_sid": "TWILIO_ACCOUNT_SID", "twilio_auth_token": "TWILIO_AUTH_TOKEN"}
NAMES = ("twilio_account_sid", "twilio_auth_token", "api_token", "webhook_secret")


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
            raise RuntimeError(f"secret {name}: {file_var} points to {path}, which cannot be read ({exc.strerror})") from None
    path = Path(os.environ.get("ELDERCARE_SECRETS_DIR", "/run/secrets")) / name
    if path.is_file():
        return path.read_text().strip(), f"file {path}"
    return None, "not set"


def secret(name: str) -> str | None:
    """The secret's value, or None when it is not configured."""
    return _lookup(name)[0] or None


def describe(name: str) -> str:
    """Where a secret comes from (for /status), without its value."""
    return _lookup(name)[1]
