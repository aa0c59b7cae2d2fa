"""Login, logout and who am I."""

from fastapi import APIRouter, Response

from server.api.deps import CurrentUser, State, Token
from server.errors import Unauthorized
from server.schemas import LoginIn, LoginOut, UserPublic
from server.services import users

router = APIRouter(tags=["auth"])


@router.post("/auth/login", response_model=LoginOut)
def login(body: LoginIn, state: State) -> LoginOut:
    """Exchange a user name and password for a bearer token."""
    free = state.settings.login_free_failures
    with state.db.read() as reads:
        users.check_not_throttled(reads, username=body.username, free_failures=free)
        user = users.find_user(reads, username=body.username)
    if not state.passwords.verify(user.password_hash if user else None, body.password):
        with state.db.write() as writes:
            users.record_login_failure(writes, username=body.username)
        raise Unauthorized("wrong user name or password")
    assert user is not None
    with state.db.write() as writes:
        token, expires = users.issue_token(
            writes, user=user, ttl_hours=state.settings.token_ttl_hours
        )
    return LoginOut(token=token, expires_at=expires, user=UserPublic.model_validate(user))


@router.post("/auth/logout", status_code=204)
def logout(_: CurrentUser, token: Token, state: State) -> Response:
    """Revoke the token this request was made with."""
    with state.db.write() as session:
        users.revoke_token(session, token=token)
    return Response(status_code=204)


@router.get("/me", response_model=UserPublic)
def me(user: CurrentUser) -> UserPublic:
    """The logged-in user."""
    return UserPublic.model_validate(user)
