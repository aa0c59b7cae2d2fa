"""User administration (leads)."""

from fastapi import APIRouter

from server.api.deps import Lead, ReadSession, State, WriteSession
from server.schemas import UserCreate, UserPublic
from server.services import users

router = APIRouter(tags=["users"])


@router.post("/users", response_model=UserPublic, status_code=201)
def create_user(body: UserCreate, _: Lead, state: State, writes: WriteSession) -> UserPublic:
    """Add a user with a role."""
    user = users.create_user(
        writes,
        passwords=state.passwords,
        username=body.username,
        password=body.password,
        role=body.role,
    )
    return UserPublic.model_validate(user)


@router.get("/users", response_model=list[UserPublic])
def list_users(_: Lead, reads: ReadSession) -> list[UserPublic]:
    """Every user."""
    return [UserPublic.model_validate(u) for u in users.list_users(reads)]
