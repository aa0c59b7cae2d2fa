"""Login, logout and who am I."""

from fastapi import APIRouter, Request, Response

from server.api.deps import CurrentUser, State, Token
from server.errors import Unauthorized
from server.schemas.auth import LoginIn, LoginOut
from server.schemas.users import UserPublic
from server.services import users

router = APIRouter(tags=["auth"])


@router.post("/auth/login", response_model=LoginOut)
def login(body: LoginIn, request: Request, state: State) -> LoginOut:
    """Exchange a user name and password for a bearer token. Repeated failures for a user
    name, or from one address, make further attempts wait (429 with Retry-After)."""
    address = request.client.host if request.client else "unknown"
    with state.db.write() as writes:
        users.start_login(
            writes,
            username=body.username,
            address=address,
            free_failures=state.settings.login_free_failures,
        )
    with state.db.read() as reads:
        user = users.find_user(reads, username=body.username)
    if not state.passwords.verify(user.password_hash if user else None, body.password):
        raise Unauthorized("wrong user name or password")
    assert user is not None
    with state.db.write() as writes:
        users.login_succeeded(writes, username=body.username, address=address)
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
