# The service on PostgreSQL, with media on a named volume.
#   docker compose -f docker/compose.yml up --build
#   docker compose -f docker/compose.yml exec app tapvid-annotator user add alice --role lead
services:
  db:
    image: postgres:15
    environment:
      POSTGRES_USER: tapvid
      POSTGRES_PASSWORD: tapvid
      POSTGRES_DB: tapvid
    volumes:
      - pgdata:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD-SHELL", "pg_isready -U tapvid"]
      interval: 5s
      retries: 10

  app:
    build:
      context: ..
      dockerfile: docker/Dockerfile
    environment:
      TAPVID_DATABASE_URL: postgresql+psycopg://tapvid:tapvid@db:5432/tapvid
      TAPVID_DATA_DIR: /data
    volumes:
      - media:/data
    ports:
      - "8000:8000"
    depends_on:
      db:
        condition: service_healthy

volumes:
  pgdata:
  media:
