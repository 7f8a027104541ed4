# rotorphase on one host: API, scalable workers and a scheduler sharing one SQLite volume.
#   docker compose up -d --scale worker=3
# SQLite in WAL mode needs every process on the same host (a local volume, not NFS).
x-common: &common
  build: .
  image: rotorphase:latest
  restart: unless-stopped
  volumes:
    - rotorphase-data:/data
  environment:
    ROTORPHASE_DATABASE_URL: sqlite:////data/rotorphase.db
    ROTORPHASE_CACHE_DIR: /data/cache
    ROTORPHASE_API_KEYS: ${ROTORPHASE_API_KEYS:-}
    ROTORPHASE_GRACE_S: "30"

services:
  migrate:
    <<: *common
    restart: "no"
    command: ["rotorphase", "db", "upgrade"]

  api:
    <<: *common
    command: ["rotorphase", "serve", "--host", "0.0.0.0", "--port", "8000", "--workers", "0",
              "--no-scheduler", "--no-migrate"]
    ports:
      - "127.0.0.1:8000:8000"
    depends_on:
      migrate:
        condition: service_completed_successfully
    healthcheck:
      test: ["CMD", "python", "-c",
             "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8000/readyz', timeout=3)"]
      interval: 15s
      timeout: 5s
      retries: 5
      start_period: 20s

  worker:
    <<: *common
    command: ["rotorphase", "worker", "--concurrency", "1"]
    stop_grace_period: 40s
    depends_on:
      migrate:
        condition: service_completed_successfully
    deploy:
      replicas: 2
    healthcheck:
      test: ["CMD", "python", "-c",
             "import urllib.request; urllib.request.urlopen('http://api:8000/readyz', timeout=3)"]
      interval: 30s
      timeout: 5s
      retries: 3

  scheduler:
    <<: *common
    command: ["rotorphase", "scheduler"]
    depends_on:
      migrate:
        condition: service_completed_successfully
    healthcheck:
      test: ["CMD", "python", "-c",
             "import urllib.request; urllib.request.urlopen('http://api:8000/readyz', timeout=3)"]
      interval: 30s
      timeout: 5s
      retries: 3

volumes:
  rotorphase-data:
