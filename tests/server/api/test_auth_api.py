"""Login, tokens, logout, throttling of repeated failures, and the stored password hashes."""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from datetime import timedelta

from sqlalchemy import select, update

from server.db.models import ApiToken, LoginFailure, User, utcnow
from server.services.users import ADDRESS_FREE_FACTOR
from tests.live import LiveServer


def test_login_me_logout(service: LiveServer) -> None:
    response = service.login("reviewer", "reviewer-password")
    assert response.status_code == 200
    body = response.json()
    assert body["user"] == {"id": body["user"]["id"], "username": "reviewer", "role": "reviewer"}
    headers = {"Authorization": f"Bearer {body['token']}"}
    with service.client() as client:
        assert client.get("/api/me", headers=headers).json()["username"] == "reviewer"
        assert client.post("/api/auth/logout", headers=headers).status_code == 204
        after = client.get("/api/me", headers=headers)
        assert after.status_code == 401 and "log in again" in after.json()["detail"]


def test_secrets_are_stored_hashed(service: LiveServer) -> None:
    token = service.tokens["lead"]
    with service.db.read() as session:
        user = session.scalar(select(User).where(User.username == "lead"))
        assert user is not None and user.password_hash.startswith("$argon2id$")
        assert "lead-password" not in user.password_hash
        hashes = session.scalars(select(ApiToken.token_hash)).all()
        assert token not in hashes and len(hashes[0]) == 64


def test_bad_credentials_and_tokens(service: LiveServer) -> None:
    assert service.login("lead", "wrong").status_code == 401
    assert service.login("nobody", "whatever").status_code == 401
    with service.client() as client:
        assert client.get("/api/me").status_code == 401
        for header in ("Bearer", "Bearer not-a-token", "Basic abc", "token"):
            response = client.get("/api/me", headers={"Authorization": header})
            assert response.status_code == 401, header
            assert response.headers["www-authenticate"] == "Bearer"
        missing = client.post("/api/auth/login", json={"username": "lead"})
        assert missing.status_code == 422 and "password" in missing.json()["detail"]


def test_expired_token_is_refused(service: LiveServer) -> None:
    with service.db.write() as session:
        session.execute(update(ApiToken).values(expires_at=utcnow() - timedelta(seconds=1)))
        session.commit()
    with service.client("annotator") as client:
        assert client.get("/api/me").status_code == 401


def test_repeated_failures_are_slowed_down(service: LiveServer) -> None:
    free = service.settings.login_free_failures
    for _ in range(free):
        assert service.login("annotator", "guess").status_code == 401
    throttled = service.login("annotator", "annotator-password")  # right, but too soon
    assert throttled.status_code == 429
    assert int(throttled.headers["retry-after"]) >= 1
    assert "too many failed logins" in throttled.json()["detail"]
    assert service.login("lead", "lead-password").status_code == 200  # others unaffected
    with service.db.write() as session:  # the wait has passed
        record = session.get(LoginFailure, "annotator")
        assert record is not None and record.failures == free
        record.last_failure_at -= timedelta(hours=1)
        session.commit()
    assert service.login("annotator", "annotator-password").status_code == 200
    with service.db.read() as session:
        assert session.get(LoginFailure, "annotator") is None


def test_parallel_guesses_are_counted_before_the_password_is_checked(
    service: LiveServer,
) -> None:
    free = service.settings.login_free_failures
    with ThreadPoolExecutor(max_workers=20) as pool:
        answers = list(pool.map(lambda _: service.login("annotator", "guess"), range(40)))
    statuses = [a.status_code for a in answers]
    assert set(statuses) == {401, 429}, statuses
    # free at once; then one more after each wait (1 s, 2 s, 4 s...) while the 40 still come in
    assert free <= statuses.count(401) <= free + 2, statuses


def test_many_user_names_from_one_address_are_slowed_down(service: LiveServer) -> None:
    allowed = ADDRESS_FREE_FACTOR * service.settings.login_free_failures
    statuses = [service.login(f"nobody{i}", "guess").status_code for i in range(allowed + 5)]
    assert statuses == [401] * allowed + [429] * 5, statuses
    refused = service.login("nobody-else", "guess")
    assert refused.status_code == 429 and "from your address" in refused.json()["detail"]


def test_leads_create_users(service: LiveServer) -> None:
    with service.client("lead") as client:
        body = {"username": "ann2", "password": "a-long-password", "role": "annotator"}
        created = client.post("/api/users", json=body)
        assert created.status_code == 201 and created.json()["role"] == "annotator"
        assert client.post("/api/users", json=body).status_code == 409
        short = client.post("/api/users", json={**body, "username": "x", "password": "short"})
        assert short.status_code == 422
        assert [u["username"] for u in client.get("/api/users").json()][-1] == "ann2"
    assert service.login("ann2", "a-long-password").status_code == 200
