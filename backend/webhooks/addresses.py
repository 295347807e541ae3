"""Which URLs may be webhooks. A webhook makes the service's workers send requests where a
user says, so a URL is refused unless it is http or https, names a host, carries no user name
or password, and every address its host resolves to is public: loopback, private (RFC 1918,
unique-local), link-local (the cloud metadata service at 169.254.169.254), multicast, reserved
and unspecified addresses are refused, unless `GAITLAB_WEBHOOKS_ALLOW_PRIVATE` allows them.
The check runs when a webhook is created and again before every attempt (a name may resolve
elsewhere later); the attempt then connects by name, so a resolver that answers differently
within that moment is not defended against."""

from __future__ import annotations

import ipaddress
import socket
from urllib.parse import urlsplit

SCHEMES = ("http", "https")


class AddressError(ValueError):
    """Why a URL may not be a webhook's (a sentence that can follow "url: ")."""


class UnresolvedHost(AddressError):
    """The URL's host does not resolve (now: a resolver's failure may pass)."""


def _public(address: ipaddress.IPv4Address | ipaddress.IPv6Address) -> bool:
    if isinstance(address, ipaddress.IPv6Address) and address.ipv4_mapped is not None:
        address = address.ipv4_mapped
    return address.is_global and not address.is_multicast


def check_form(url: str) -> str:
    """The URL's host, if its form is one of a webhook's (scheme, host, no credentials)."""
    try:
        parts = urlsplit(url)
        port = parts.port  # raises on a port out of range or not a number
    except ValueError as exc:
        raise AddressError(f"is not a valid URL ({exc})") from None
    if parts.scheme.lower() not in SCHEMES:
        raise AddressError("must be an http:// or https:// URL")
    if not parts.hostname:
        raise AddressError("must name a host")
    if parts.username is not None or parts.password is not None:
        raise AddressError("must not carry a user name or password")
    if parts.fragment:
        raise AddressError("must not have a fragment (#…)")
    del port
    return parts.hostname


def resolve(host: str) -> list[ipaddress.IPv4Address | ipaddress.IPv6Address]:
    try:
        return [ipaddress.ip_address(host)]
    except ValueError:
        pass
    try:
        infos = socket.getaddrinfo(host, None, type=socket.SOCK_STREAM)
    except (socket.gaierror, UnicodeError) as exc:
        raise UnresolvedHost(f"its host {host!r} does not resolve ({exc})") from None
    return [ipaddress.ip_address(str(info[4][0]).split("%")[0]) for info in infos]


def check(url: str, *, allow_private: bool) -> None:
    """Raise AddressError if `url` may not be a webhook's."""
    host = check_form(url)
    if allow_private:
        return
    for address in resolve(host):
        if not _public(address):
            raise AddressError(
                f"its host {host!r} is a loopback, private or otherwise non-public address "
                f"({address}); set GAITLAB_WEBHOOKS_ALLOW_PRIVATE=true to allow one"
            )
