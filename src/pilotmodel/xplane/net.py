"""UDP addresses and sockets for talking to X-Plane (standard library only).

X-Plane receives on port 49000 and sends its Data Output from 49001 to the address set
in its network settings (X-Plane 9/10: Net Connections; 11/12: Data Output, "Send
network data output"); replies to ``RREF`` go back to the address and port the
request came from.  So one socket does everything here: bound where the Data Output
arrives, it also sends the ``RREF`` requests and ``DREF`` writes to X-Plane's port.
"""

from __future__ import annotations

import errno
import ipaddress
import socket

from ..errors import ParameterError

__all__ = ["Address", "is_loopback", "open_udp", "parse_address"]

Address = tuple[str, int]

#: Receive buffer asked for (the kernel may cap it): ~ 20 s of 50 Hz DATA packets.
RCVBUF_BYTES = 4 * 1024 * 1024


def parse_address(text: str, *, option: str, default_host: str = "0.0.0.0",
                  allow_port_zero: bool = True) -> Address:
    """Parse ``[ADDR:]PORT`` into (numeric IPv4 address, port).

    Examples
    --------
    >>> parse_address("49001", option="--listen")
    ('0.0.0.0', 49001)
    >>> parse_address("127.0.0.1:49000", option="--xplane")
    ('127.0.0.1', 49000)
    >>> parse_address("localhost:70000", option="--xplane")
    Traceback (most recent call last):
    ...
    pilotmodel.errors.ParameterError: --xplane 'localhost:70000': port must be 0..65535, got 70000
    """
    raw = text.strip()
    host, sep, port_s = raw.rpartition(":")
    if not sep:
        host = default_host
    if not port_s.isdigit():
        raise ParameterError(f"{option} {text!r}: expected [ADDR:]PORT with a numeric port, "
                             "e.g. 127.0.0.1:49001")
    port = int(port_s)
    low = 0 if allow_port_zero else 1
    if not low <= port <= 65535:
        raise ParameterError(f"{option} {text!r}: port must be {low}..65535, got {port}")
    if not host:
        raise ParameterError(f"{option} {text!r}: empty address before ':'")
    try:
        ipaddress.IPv4Address(host)
        return host, port
    except ValueError:
        pass
    try:
        infos = socket.getaddrinfo(host, port, socket.AF_INET, socket.SOCK_DGRAM)
    except (socket.gaierror, UnicodeError) as exc:
        raise ParameterError(f"{option} {text!r}: cannot resolve address {host!r} ({exc})") from None
    return str(infos[0][4][0]), port


def is_loopback(host: str) -> bool:
    """True for 127.0.0.0/8 addresses.

    Examples
    --------
    >>> is_loopback("127.0.0.1"), is_loopback("10.0.0.1")
    (True, False)
    """
    try:
        return ipaddress.IPv4Address(host).is_loopback
    except ValueError:
        return False


def open_udp(address: Address, *, option: str = "--listen") -> socket.socket:
    """A UDP socket bound to ``address`` with a large receive buffer.

    Raises
    ------
    ParameterError
        The port is in use, the address is not on this machine, or binding is refused.

    Examples
    --------
    >>> s = open_udp(("127.0.0.1", 0))
    >>> s.getsockname()[0]
    '127.0.0.1'
    >>> open_udp(s.getsockname()[:2])                 # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    pilotmodel.errors.ParameterError: --listen 127.0.0.1:...: port ... is in use ...
    >>> s.close()
    """
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RCVBUF_BYTES)
        sock.bind(address)
    except OSError as exc:
        sock.close()
        where = f"{option} {address[0]}:{address[1]}"
        if exc.errno == errno.EADDRINUSE:
            raise ParameterError(f"{where}: port {address[1]} is in use (another recorder or X-Plane "
                                 "itself?); choose another port") from None
        if exc.errno == errno.EADDRNOTAVAIL:
            raise ParameterError(f"{where}: address {address[0]} is not one of this machine's") from None
        if exc.errno == errno.EACCES:
            raise ParameterError(f"{where}: binding is not permitted (ports below 1024 need privileges)"
                                 ) from None
        raise ParameterError(f"{where}: cannot bind ({exc.strerror or exc})") from None
    return sock
