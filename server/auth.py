"""Passwords (Argon2id), login tokens (random, stored as SHA-256, with expiry) and throttling.

Repeated failed logins for one user name are slowed down: after ``login_free_failures``
consecutive failures each further attempt must wait ``2 ** (excess)`` seconds (capped at
15 minutes) and gets a 429 with ``Retry-After`` until then, password right or wrong.
"""

from __future__ import annotations

import hashlib
import secrets
from datetime import datetime, timedelta

from argon2 import PasswordHasher
from argon2.exceptions import InvalidHashError, VerificationError

ROLE_RANK = {"annotator": 0, "reviewer": 1, "lead": 2}
MAX_LOCKOUT_S = 15 * 60


class Passwords:
    """Argon2id hashing with the configured cost."""

    def __init__(self, time_cost: int, memory_kib: int) -> None:
        self._hasher = PasswordHasher(time_cost=time_cost, memory_cost=memory_kib)
        self._dummy = self._hasher.hash(secrets.token_hex(8))

    def hash(self, password: str) -> str:
        return self._hasher.hash(password)

    def verify(self, password_hash: str | None, password: str) -> bool:
        """True when ``password`` matches; an unknown user costs as much as a known one."""
        try:
            return self._hasher.verify(password_hash or self._dummy, password) and bool(
                password_hash
            )
        except (VerificationError, InvalidHashError):
            return False


def new_token() -> tuple[str, str]:
    """A fresh bearer token and the hash that is stored for it."""
    token = secrets.token_urlsafe(32)
    return token, token_hash(token)


def token_hash(token: str) -> str:
    return hashlib.sha256(token.encode()).hexdigest()


def lockout_remaining(failures: int, last_failure_at: datetime, now: datetime, free: int) -> float:
    """Seconds until the next attempt is allowed (0 when it is allowed now)."""
    excess = failures - free
    if excess < 0:
        return 0.0
    wait = timedelta(seconds=min(2.0**excess, MAX_LOCKOUT_S))
    return max(0.0, (last_failure_at + wait - now).total_seconds())


def has_role(role: str, required: str) -> bool:
    return ROLE_RANK[role] >= ROLE_RANK[required]
