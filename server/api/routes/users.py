"""User administration (leads): add users, list them, change a role, deactivate or reactivate
one, set a new password."""

from fastapi import APIRouter

from server.api.deps import Db, Lead, State
from server.ids import Id
from server.schemas.users import UserAccount, UserCreate, UserUpdate
from server.services import users

router = APIRouter(tags=["users"])


@router.post("/users", response_model=UserAccount, status_code=201)
def create_user(body: UserCreate, _: Lead, state: State) -> UserAccount:
    """Add a user with a role."""
    with state.db.write() as session:
        user = users.create_user(
            session,
            passwords=state.passwords,
            username=body.username,
            password=body.password,
            role=body.role,
        )
    return UserAccount.model_validate(user)


@router.get("/users", response_model=list[UserAccount])
def list_users(_: Lead, db: Db) -> list[UserAccount]:
    """Every user."""
    with db.read() as session:
        return [UserAccount.model_validate(u) for u in users.list_users(session)]


@router.patch("/users/{user_id}", response_model=UserAccount)
def update_user(user_id: Id, body: UserUpdate, _: Lead, state: State) -> UserAccount:
    """Change a user's role, deactivate or reactivate them, or set a new password.
    Deactivating or a new password ends their sessions; tasks they may no longer do go back
    to the queue; 409 when no active lead would remain."""
    with state.db.write() as session:
        user = users.update_user(
            session,
            passwords=state.passwords,
            user_id=user_id,
            role=body.role,
            active=body.active,
            password=body.password,
        )
        return UserAccount.model_validate(user)
