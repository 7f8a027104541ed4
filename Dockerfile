# rotorphase service image: the API, the workers and the scheduler run from it
# (docker-compose.yml picks the command), and so do the Dask scheduler and workers of the
# cluster profile. SQLite (the default) lives on the /data volume.
FROM python:3.11-slim

ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    ROTORPHASE_DATABASE_URL=sqlite:////data/rotorphase.db \
    ROTORPHASE_CACHE_DIR=/data/cache \
    ROTORPHASE_HOST=0.0.0.0 \
    ROTORPHASE_PORT=8000

WORKDIR /app
COPY pyproject.toml setup.py README.md alembic.ini ./
COPY engine ./engine
COPY optimizer ./optimizer
COPY studies ./studies
COPY cli ./cli
COPY service ./service
COPY migrations ./migrations
RUN pip install --no-cache-dir '.[dask,postgres]' \
    && useradd --create-home --uid 1000 rotorphase \
    && mkdir -p /data && chown rotorphase /data
USER rotorphase
VOLUME ["/data"]
EXPOSE 8000
CMD ["rotorphase", "serve", "--host", "0.0.0.0", "--port", "8000"]
