"""Storage: the engine and session policy (``engine``), tables (``models``), migrations."""
