"""Users (made, listed and changed by leads), login tokens and login throttling."""

from __future__ import annotations

import math
from datetime import datetime, timedelta

from sqlalchemy import select, update
from sqlalchemy.orm import Session

from server.auth import MAX_LOCKOUT_S, Passwords, lockout_remaining, new_token, token_hash
from server.db.engine import upsert_insert
from server.db.models import ROLES, ApiToken, LoginFailure, User, utcnow
from server.errors import Conflict, TooManyRequests, Unauthorized, Unprocessable
from server.services import tasks
from server.services.lookup import get_or_404


def create_user(
    session: Session, *, passwords: Passwords, username: str, password: str, role: str
) -> User:
    if role not in ROLES:
        raise Unprocessable(f"role must be one of {', '.join(ROLES)}, got {role!r}")
    if not username or len(username) > 64:
        raise Unprocessable("username must be 1 to 64 characters")
    if session.scalar(select(User.id).where(User.username == username)) is not None:
        raise Conflict(f"user {username!r} already exists")
    user = User(username=username, password_hash=passwords.hash(password), role=role)
    session.add(user)
    session.commit()
    return user


ADDRESS_FREE_FACTOR = 4
"""A client address may fail this many times as often as one user name before it waits."""


def start_login(session: Session, *, username: str, address: str, free_failures: int) -> None:
    """Count a login attempt as failed for the user name and for the client's address
    *before* the password is checked, or raise 429 while either must wait (Retry-After).

    Counting first, in one write transaction with the rows locked, serialises parallel
    guesses: the sixth of forty at once already finds five failures. A success takes its
    count back (:func:`login_succeeded`). An address's count starts again once it has been
    quiet for the longest wait, so a shared address is not locked out for good.
    """
    now = utcnow()
    keys = ((username, free_failures), (f"ip:{address}", ADDRESS_FREE_FACTOR * free_failures))
    records = []
    for key, free in keys:
        record = _locked_failures(session, key, now)
        if key.startswith("ip:") and (now - record.last_failure_at).total_seconds() > (
            MAX_LOCKOUT_S
        ):
            record.failures = 0
        wait = lockout_remaining(record.failures, record.last_failure_at, now, free)
        if wait > 0:
            session.rollback()
            whom = f"for {username!r}" if key == username else "from your address"
            raise TooManyRequests(
                f"too many failed logins {whom}; try again in {math.ceil(wait)} s",
                headers={"Retry-After": str(math.ceil(wait))},
            )
        records.append(record)
    for record in records:
        record.failures += 1
        record.last_failure_at = now
    session.commit()


def _locked_failures(session: Session, key: str, now: datetime) -> LoginFailure:
    """The row of ``key``, made if missing (parallel first attempts make one) and locked."""
    session.execute(
        upsert_insert(session, LoginFailure)
        .values(username=key, failures=0, last_failure_at=now)
        .on_conflict_do_nothing()
    )
    record = session.get(LoginFailure, key, with_for_update=True, populate_existing=True)
    assert record is not None
    return record


def login_succeeded(session: Session, *, username: str, address: str) -> None:
    """Forget the user name's failures, and take this attempt back from the address's."""
    record = session.get(LoginFailure, username, with_for_update=True)
    if record is not None:
        session.delete(record)
    record = session.get(LoginFailure, f"ip:{address}", with_for_update=True)
    if record is not None and record.failures > 0:
        record.failures -= 1


def find_user(session: Session, *, username: str) -> User | None:
    return session.scalar(select(User).where(User.username == username, User.active.is_(True)))


def issue_token(session: Session, *, user: User, ttl_hours: float) -> tuple[str, datetime]:
    """A new bearer token for ``user`` and its expiry."""
    token, digest = new_token()
    expires = utcnow() + timedelta(hours=ttl_hours)
    session.add(ApiToken(token_hash=digest, user_id=user.id, expires_at=expires))
    session.commit()
    return token, expires


def issue_key(
    session: Session, *, user: User, scope: str, ttl_seconds: float
) -> tuple[str, datetime]:
    """A key for ``scope`` only (e.g. ``export:12``), valid ``ttl_seconds``, and its expiry."""
    key, digest = new_token()
    expires = utcnow() + timedelta(seconds=ttl_seconds)
    session.add(ApiToken(token_hash=digest, user_id=user.id, expires_at=expires, scope=scope))
    session.commit()
    return key, expires


def user_for_token(session: Session, *, token: str, scope: str | None = None) -> User:
    """The user of a bearer token (``scope`` None), or of a key for ``scope``; 401 for an
    unknown, expired or revoked one, or one of another scope."""
    row = session.execute(
        select(User, ApiToken)
        .join(ApiToken, ApiToken.user_id == User.id)
        .where(
            ApiToken.token_hash == token_hash(token),
            ApiToken.scope.is_(None) if scope is None else ApiToken.scope == scope,
        )
    ).first()
    if row is None:
        raise Unauthorized("invalid token; log in again", headers={"WWW-Authenticate": "Bearer"})
    user, api_token = row
    if api_token.revoked or api_token.expires_at <= utcnow() or not user.active:
        raise Unauthorized(
            "token expired or revoked; log in again", headers={"WWW-Authenticate": "Bearer"}
        )
    return user


def revoke_token(session: Session, *, token: str) -> None:
    session.execute(
        update(ApiToken).where(ApiToken.token_hash == token_hash(token)).values(revoked=True)
    )
    session.commit()


def list_users(session: Session) -> list[User]:
    return list(session.scalars(select(User).order_by(User.id)))


def update_user(
    session: Session,
    *,
    passwords: Passwords,
    user_id: int,
    role: str | None = None,
    active: bool | None = None,
    password: str | None = None,
) -> User:
    """A lead changes a user's role, deactivates or reactivates them, or sets a new password.

    Deactivating, or a new password, revokes the user's tokens (every session of theirs ends);
    deactivating gives the tasks they hold back to the queue (what a user may do in a
    project is their role there: ``services.members``). 409 when no active lead would
    remain.
    """
    if role is not None and role not in ROLES:
        raise Unprocessable(f"role must be one of {', '.join(ROLES)}, got {role!r}")
    leads: list[int] = []
    if role not in (None, "lead") or active is False:
        # Could leave fewer leads: lock every active lead first, in id order, so two leads
        # demoting each other at once are serialised (and never deadlock).
        leads = list(
            session.scalars(
                select(User.id)
                .where(User.role == "lead", User.active)
                .order_by(User.id)
                .with_for_update()
            )
        )
    user = get_or_404(session, User, user_id, what="user", lock=True)
    new_role = role if role is not None else user.role
    new_active = active if active is not None else user.active
    if user.role == "lead" and user.active and (new_role != "lead" or not new_active):
        if len(leads) <= 1:
            raise Conflict(f"{user.username} is the only active lead; make another lead first")
    if not new_active:
        tasks.release_held(session, user=user)
    if password is not None:
        user.password_hash = passwords.hash(password)
    if password is not None or not new_active:
        session.execute(update(ApiToken).where(ApiToken.user_id == user.id).values(revoked=True))
    user.role, user.active = new_role, new_active
    session.commit()
    return user
