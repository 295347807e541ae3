# The production-like stack: PostgreSQL, Redis, a one-shot migration, the API and workers.
#
#   GAITLAB_ADMIN_TOKEN=$(python -c 'import secrets; print("gla_" + secrets.token_urlsafe(32))') \
#     docker compose up --build --scale worker=4
#
# The API listens on 127.0.0.1:8000 of the host; the admin's token is GAITLAB_ADMIN_TOKEN (the
# API refuses to start without it).
#
# Workers on other hosts (README, "Workers on other hosts"): the first host adds
# docker-compose.multihost.yml, which publishes PostgreSQL and Redis on its private address;
# each other host runs workers only, on the first host's servers:
#   GAITLAB_DATABASE_URL=… GAITLAB_BROKER_URL=… GAITLAB_REDIS_URL=… \
#     docker compose up -d --no-deps --scale worker=N worker
# A worker needs nothing but those URLs: no volume, no admin token, no file of the first host.

x-gaitlab: &gaitlab
  build: .
  image: gaitlab:latest
  environment: &gaitlab-env
    GAITLAB_DATABASE_URL: ${GAITLAB_DATABASE_URL:-postgresql+psycopg://gaitlab:${GAITLAB_POSTGRES_PASSWORD:-gaitlab}@postgres:5432/gaitlab}
    GAITLAB_BROKER_URL: ${GAITLAB_BROKER_URL:-redis://redis:6379/0}
    GAITLAB_REDIS_URL: ${GAITLAB_REDIS_URL:-redis://redis:6379/1}
    GAITLAB_PUBLIC_URL: ${GAITLAB_PUBLIC_URL:-http://127.0.0.1:8000}

# the admin's token, for the API and the migration only (a worker never needs it); not a
# required variable of this file, so that a worker host need not hold it: the API refuses a
# public bind without it
x-admin-env: &admin-env
  <<: *gaitlab-env
  GAITLAB_ADMIN_TOKEN: ${GAITLAB_ADMIN_TOKEN:-}

services:
  postgres:
    image: postgres:16
    environment:
      POSTGRES_USER: gaitlab
      POSTGRES_PASSWORD: ${GAITLAB_POSTGRES_PASSWORD:-gaitlab}
      POSTGRES_DB: gaitlab
    volumes:
      - postgres-data:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD", "pg_isready", "-U", "gaitlab", "-d", "gaitlab"]
      interval: 5s
      timeout: 5s
      retries: 20
    restart: unless-stopped

  redis:
    image: redis:7
    command: ["redis-server", "--appendonly", "yes"]
    volumes:
      - redis-data:/data
    healthcheck:
      test: ["CMD", "redis-cli", "ping"]
      interval: 5s
      timeout: 5s
      retries: 20
    restart: unless-stopped

  migrate:
    <<: *gaitlab
    environment: *admin-env
    command: ["gaitlab", "migrate"]
    depends_on:
      postgres:
        condition: service_healthy
    restart: "no"

  api:
    <<: *gaitlab
    environment: *admin-env
    command: ["gaitlab", "api", "--host", "0.0.0.0", "--port", "8000"]
    ports:
      - "127.0.0.1:8000:8000"
    depends_on:
      migrate:
        condition: service_completed_successfully
      redis:
        condition: service_healthy
    healthcheck:
      test: ["CMD", "python", "-c", "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8000/api/health', timeout=5)"]
      interval: 10s
      timeout: 10s
      retries: 10
    restart: unless-stopped

  worker:
    <<: *gaitlab
    command: ["gaitlab", "worker"]
    depends_on:
      migrate:
        condition: service_completed_successfully
      redis:
        condition: service_healthy
    healthcheck:
      test: ["CMD-SHELL", "python -m celery -A worker.celery_app:app inspect ping -d gaitlab@$$HOSTNAME --timeout 10"]
      interval: 30s
      timeout: 30s
      retries: 5
      start_period: 60s
    stop_grace_period: 60s
    restart: unless-stopped

volumes:
  postgres-data:
  redis-data:
