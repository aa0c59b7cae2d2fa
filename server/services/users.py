"""Users (made, listed and changed by leads), login tokens and login throttling."""

from __future__ import annotations

import math
from datetime import datetime, timedelta

from sqlalchemy import select, update
from sqlalchemy.orm import Session

from server.auth import Passwords, lockout_remaining, new_token, token_hash
from server.db.models import ROLES, ApiToken, LoginFailure, User, utcnow
from server.errors import Conflict, NotFound, TooManyRequests, Unauthorized, Unprocessable
from server.services import tasks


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


def check_not_throttled(session: Session, *, username: str, free_failures: int) -> None:
    """Raise 429 while ``username`` must wait after repeated failures."""
    record = session.get(LoginFailure, username)
    if record is None:
        return
    wait = lockout_remaining(record.failures, record.last_failure_at, utcnow(), free_failures)
    if wait > 0:
        raise TooManyRequests(
            f"too many failed logins for {username!r}; try again in {math.ceil(wait)} s",
            headers={"Retry-After": str(math.ceil(wait))},
        )


def find_user(session: Session, *, username: str) -> User | None:
    return session.scalar(select(User).where(User.username == username, User.active.is_(True)))


def record_login_failure(session: Session, *, username: str) -> None:
    record = session.get(LoginFailure, username)
    if record is None:
        session.add(LoginFailure(username=username, failures=1, last_failure_at=utcnow()))
    else:
        record.failures += 1
        record.last_failure_at = utcnow()
    session.commit()


def issue_token(session: Session, *, user: User, ttl_hours: float) -> tuple[str, datetime]:
    """Clear the user's failure count and return a new bearer token and its expiry."""
    record = session.get(LoginFailure, user.username)
    if record is not None:
        session.delete(record)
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
    user = session.scalar(select(User).where(User.id == user_id).with_for_update())
    if user is None:
        raise NotFound(f"user {user_id} does not exist")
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
