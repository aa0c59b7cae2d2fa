# tapvid-annotator: one image for the API (serve), the job workers (worker) and a single
# machine (serve with everything inside, the default command). docker/compose.yml runs it
# as api, worker and model services; the machines and CI here have no Docker engine, so it
# is not built here (tests/test_docker.py checks it against pyproject.toml and the compose
# file instead).
# Build from the repository root:  docker build -f docker/Dockerfile -t tapvid-annotator .
FROM python:3.11-slim

ENV PYTHONDONTWRITEBYTECODE=1 PYTHONUNBUFFERED=1 PIP_NO_CACHE_DIR=1 \
    TAPVID_DATA_DIR=/data
WORKDIR /app

# The pinned torch from PyPI is a CUDA build (what a GPU worker for the model queue wants);
# pass TORCH_INDEX (PyTorch's CPU wheel index) as a build argument for a much smaller image.
ARG TORCH_INDEX=""
RUN pip install torch==2.13.0 ${TORCH_INDEX:+--index-url "$TORCH_INDEX"}

# The packages of pyproject.toml's [tool.setuptools.packages.find], and the static client.
COPY pyproject.toml README.md ./
COPY server ./server
COPY assist ./assist
COPY model ./model
COPY scenes ./scenes
COPY opticalflow ./opticalflow
COPY web ./web
RUN pip install -e .

RUN useradd --create-home --uid 10001 tapvid && mkdir -p /data && chown tapvid /data
USER tapvid
# With media on S3 (TAPVID_MEDIA_URL) /data is scratch space; without, it holds everything.
VOLUME ["/data"]
EXPOSE 8000
HEALTHCHECK CMD python -c "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8000/api/health')"
CMD ["tapvid-annotator", "serve", "--host", "0.0.0.0", "--port", "8000"]
