"""Background jobs on Huey, with their state in the ``jobs`` table.

- ``outbox``: ``enqueue`` adds a job row in the caller's transaction; the kinds and queues.
- ``registry``: the table of kinds (body, undo on failure, time limit).
- ``media_jobs``, ``dataset_jobs``, ``prelabel_jobs``, ``score_jobs``: the bodies (ingest
  and flow; export and import; pre-label and accept; score); ``model_jobs``: the model's
  loading and lock that the pre-label bodies share.
- ``context``: what a body may use, and its progress report, where it stops when it must.
- ``runner``: one run of one job (claim, heartbeat, outcome) and the lease on dead workers.
- ``engine``: Huey's queues on a SQLite file (embedded) or Redis (``TAPVID_QUEUE_URL``).
- ``worker``: a process's dispatcher (outbox to queues) and consumers (``serve``, ``worker``).
"""
