"""Background jobs: persisted state in the ``jobs`` table, run by in-process worker threads.

``queue`` stores and claims jobs, ``worker`` runs them, ``tasks`` holds what each kind does.
A job is a plain function of ``(JobContext, payload)``; a queue engine (RQ, Celery) can run
the same function in a worker process by calling ``queue.run_job(context, job_id)``.
"""
