"""Login, logout and who am I."""

from fastapi import APIRouter, Response

from server.api.deps import CurrentUser, ReadSession, State, Token, WriteSession
from server.errors import Unauthorized
from server.schemas import LoginIn, LoginOut, UserPublic
from server.services import users

router = APIRouter(tags=["auth"])


@router.post("/auth/login", response_model=LoginOut)
def login(body: LoginIn, state: State, reads: ReadSession, writes: WriteSession) -> LoginOut:
    """Exchange a user name and password for a bearer token."""
    free = state.settings.login_free_failures
    users.check_not_throttled(reads, username=body.username, free_failures=free)
    user = users.find_user(reads, username=body.username)
    if not state.passwords.verify(user.password_hash if user else None, body.password):
        users.record_login_failure(writes, username=body.username)
        raise Unauthorized("wrong user name or password")
    assert user is not None
    token, expires = users.issue_token(writes, user=user, ttl_hours=state.settings.token_ttl_hours)
    return LoginOut(token=token, expires_at=expires, user=UserPublic.model_validate(user))


@router.post("/auth/logout", status_code=204)
def logout(_: CurrentUser, token: Token, writes: WriteSession) -> Response:
    """Revoke the token this request was made with."""
    users.revoke_token(writes, token=token)
    return Response(status_code=204)


@router.get("/me", response_model=UserPublic)
def me(user: CurrentUser) -> UserPublic:
    """The logged-in user."""
    return UserPublic.model_validate(user)
