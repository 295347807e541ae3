# The first host of a deployment whose workers run on other hosts (README, "Workers on other
# hosts"): PostgreSQL and Redis published on this host's private address, which the worker
# hosts reach, with a password of your own for PostgreSQL (set it before the first start: the
# database keeps the password it was created with). Redis has no password: publish it on a
# private network only (anyone who reaches it can queue work and read the runs' events).
#
#   export GAITLAB_SERVICES_ADDRESS=10.0.0.5 GAITLAB_POSTGRES_PASSWORD=… GAITLAB_ADMIN_TOKEN=gla_…
#   docker compose -f docker-compose.yml -f docker-compose.multihost.yml up -d --build api postgres redis

services:
  postgres:
    environment:
      POSTGRES_PASSWORD: "${GAITLAB_POSTGRES_PASSWORD:?set GAITLAB_POSTGRES_PASSWORD, PostgreSQL is reachable from other hosts}"
    ports:
      - "${GAITLAB_SERVICES_ADDRESS:?set GAITLAB_SERVICES_ADDRESS to the address the worker hosts reach}:5432:5432"

  redis:
    ports:
      - "${GAITLAB_SERVICES_ADDRESS:?set GAITLAB_SERVICES_ADDRESS to the address the worker hosts reach}:6379:6379"
