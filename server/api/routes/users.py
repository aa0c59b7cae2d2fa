"""User administration (leads)."""

from fastapi import APIRouter

from server.api.deps import Db, Lead, State
from server.schemas import UserCreate, UserPublic
from server.services import users

router = APIRouter(tags=["users"])


@router.post("/users", response_model=UserPublic, status_code=201)
def create_user(body: UserCreate, _: Lead, state: State) -> UserPublic:
    """Add a user with a role."""
    with state.db.write() as session:
        user = users.create_user(
            session,
            passwords=state.passwords,
            username=body.username,
            password=body.password,
            role=body.role,
        )
    return UserPublic.model_validate(user)


@router.get("/users", response_model=list[UserPublic])
def list_users(_: Lead, db: Db) -> list[UserPublic]:
    """Every user."""
    with db.read() as session:
        return [UserPublic.model_validate(u) for u in users.list_users(session)]
