"""Jobs on the real Redis for tests: the server at ``TAPVID_TEST_REDIS_URL`` (default
127.0.0.1:6379, database 0), under queue names of one test alone, deleted after it. Outside
CI a test skips with a message when no Redis answers; in CI (``CI=true``) it fails instead."""

from __future__ import annotations

import os
import re
import uuid
from collections.abc import Iterator

import pytest
import redis

REDIS_URL = os.environ.get("TAPVID_TEST_REDIS_URL", "redis://127.0.0.1:6379/0")


def redis_queue() -> Iterator[dict[str, str]]:
    """``queue_url`` and ``queue_name`` settings for this test's own queues on Redis."""
    client = redis.Redis.from_url(REDIS_URL)
    try:
        client.ping()
    except redis.RedisError as exc:
        client.close()
        if os.environ.get("CI") == "true":
            raise
        pytest.skip(f"Redis not reachable at {REDIS_URL} ({type(exc).__name__})")
    name = f"tapvid-test-{uuid.uuid4().hex[:12]}"
    try:
        yield {"queue_url": REDIS_URL, "queue_name": name}
    finally:
        for key in client.scan_iter(match=f"huey.*{re.sub('[^A-Za-z0-9_]', '', name)}*"):
            client.delete(key)
        client.close()


def queue_env(queue: dict[str, str]) -> dict[str, str]:
    """The same settings as ``TAPVID_*`` variables, for the command line."""
    return {f"TAPVID_{key.upper()}": value for key, value in queue.items()}
