"""Liveness, without authentication."""

from fastapi import APIRouter

router = APIRouter(tags=["health"])


@router.get("/health")
def health() -> dict[str, str]:
    """Say the service is up."""
    return {"status": "ok"}
