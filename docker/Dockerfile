# tapvid-annotator: one image for the web service (and, later, separate job workers).
# Build from the repository root:  docker build -f docker/Dockerfile -t tapvid-annotator .
FROM python:3.11-slim

ENV PYTHONDONTWRITEBYTECODE=1 PYTHONUNBUFFERED=1 PIP_NO_CACHE_DIR=1 \
    TAPVID_DATA_DIR=/data
WORKDIR /app

# PyTorch's CPU wheel first, from its own index, so the pinned torch is not a CUDA build.
RUN pip install torch==2.13.0 --index-url https://download.pytorch.org/whl/cpu

COPY pyproject.toml README.md ./
COPY server ./server
COPY assist ./assist
COPY model ./model
COPY web ./web
RUN pip install -e .

RUN useradd --create-home --uid 10001 tapvid && mkdir -p /data && chown tapvid /data
USER tapvid
VOLUME ["/data"]
EXPOSE 8000
HEALTHCHECK CMD python -c "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8000/api/health')"
CMD ["tapvid-annotator", "serve", "--host", "0.0.0.0", "--port", "8000"]
