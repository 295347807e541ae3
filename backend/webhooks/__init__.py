"""Per-user webhooks: notifications of a user's runs POSTed to a URL of theirs, signed.

signing.py     the signature (HMAC-SHA256 over timestamp and raw body) and its check
addresses.py   which URLs may be webhooks (http/https; no private address unless allowed)
notices.py     what is sent when: a run's state changes, its first generation whose best
               passes the 20 s criteria, its stagnation; the deliveries are created in the
               transaction that appends the run's event, and sent once it commits
delivery.py    one attempt of a delivery (the worker's retrying task calls it)
service.py     webhooks and their deliveries in the database
endpoints.py   the HTTP handlers, schemas.py their bodies
"""
