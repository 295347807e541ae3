# One image for every service of docker-compose.yml: api, worker, migrate.
FROM python:3.11-slim

ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    UV_PROJECT_ENVIRONMENT=/opt/venv \
    UV_LINK_MODE=copy \
    PATH=/opt/venv/bin:$PATH

RUN pip install --no-cache-dir uv

WORKDIR /app
# dependencies first: this layer is rebuilt only when the lock file changes
COPY pyproject.toml uv.lock README.md ./
RUN uv sync --frozen --no-install-project

# the code, the dashboard, migrations and data (.dockerignore leaves out the rest)
COPY . .
RUN uv sync --frozen \
    && useradd --system --create-home --home-dir /var/lib/gaitlab gaitlab

USER gaitlab
ENV GAITLAB_VAR_DIR=/var/lib/gaitlab
EXPOSE 8000
CMD ["gaitlab", "api", "--host", "0.0.0.0", "--port", "8000"]
