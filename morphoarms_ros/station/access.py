"""Who may press the station's buttons (pure).

On loopback the page is the operator's own machine: buttons work without a token. Any
other interface must be asked for (``allow_remote``), and then every service call needs
the token, which is either generated and printed once (as Jupyter does) or read from a
file that only its owner can read (mode 0600). A request without the right token can
still watch (view-only). Tokens are compared in constant time, and a token file must hold
at least ``MIN_TOKEN_BITS`` of entropy by a conservative estimate. Also here: the Host
names a station answers to, and the counted, rate-limited log of refused requests.
"""
from __future__ import annotations

import collections
import fcntl
import hmac
import ipaddress
import math
import os
import secrets
import socket
import stat
import struct
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

TOKEN_HEADER = "X-Station-Token"
MIN_TOKEN_LENGTH = 16
#: A token file must hold at least this much entropy (estimated, see token_bits).
MIN_TOKEN_BITS = 128


_CHARSETS = (("0123456789", 10), ("0123456789abcdef", 16), ("0123456789ABCDEF", 16),
             ("0123456789abcdefghijklmnopqrstuvwxyz", 36),
             ("0123456789ABCDEFGHIJKLMNOPQRSTUVWXYZ", 36),
             ("0123456789abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ", 62),
             ("0123456789abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ-_+/=", 64))


def token_bits(token: str) -> float:
    """A conservative estimate of the entropy of ``token`` in bits. The alphabet is the
    smallest usual one that holds every character (digits, hex, alphanumerics, base64, or
    all 94 printable characters); a token counts ``log2(alphabet)`` bits per character
    only while its characters are spread over it (Shannon entropy at least 60 % of that,
    as any random string of 16 or more characters is), else its Shannon entropy per
    character: ``aaaa...`` or ``abab...`` count for little, however long."""
    if not token:
        return 0.0
    alphabet = next((size for chars, size in _CHARSETS if set(token) <= set(chars)), 94)
    counts = collections.Counter(token)
    shannon = -sum(n / len(token) * math.log2(n / len(token)) for n in counts.values())
    per_char = math.log2(alphabet)
    return max(0.0, len(token) * (per_char if shannon >= 0.6 * per_char else shannon))


def is_loopback(interface: str) -> bool:
    """Whether binding ``interface`` keeps the page on this machine. A name is resolved; an
    address that cannot be resolved counts as not loopback."""
    if interface == "localhost":
        return True
    try:
        return ipaddress.ip_address(interface).is_loopback
    except ValueError:
        pass
    try:
        return all(ipaddress.ip_address(info[4][0]).is_loopback
                   for info in socket.getaddrinfo(interface, None))
    except (OSError, ValueError):
        return False


def read_token_file(path: str | os.PathLike) -> str:
    """The token in ``path``; refuses a file others can read or write, and a short token."""
    from morphoarms_ros.inputs import read_input_text

    file = Path(path)
    try:
        info = file.stat()
        # checked as a regular file before it is read: a FIFO or /dev/zero would hang
        text = read_input_text(file, "the token file", max_bytes=64 * 1024).strip()
    except OSError as exc:
        raise ValueError(f"cannot read the token file {file}: {exc.strerror or exc}") from None
    if not stat.S_ISREG(info.st_mode):
        raise ValueError(f"the token file {file} is not a regular file")
    if info.st_mode & 0o077:
        raise ValueError(f"the token file {file} has mode {stat.S_IMODE(info.st_mode):04o}; "
                         f"make it readable by its owner only (chmod 600 {file})")
    if len(text) < MIN_TOKEN_LENGTH or any(c.isspace() for c in text):
        raise ValueError(f"the token in {file} must be at least {MIN_TOKEN_LENGTH} characters "
                         f"without spaces")
    if token_bits(text) < MIN_TOKEN_BITS:
        raise ValueError(f"the token in {file} is too easy to guess (about {token_bits(text):.0f} "
                         f"bits, at least {MIN_TOKEN_BITS} needed); make one with: python3 -c "
                         f"'import secrets; print(secrets.token_urlsafe(32))' > {file}")
    return text


@dataclass(frozen=True)
class AccessPolicy:
    """``token`` None: every request may call services (loopback without require_token)."""
    token: str | None
    #: True when the token was generated here and must be shown to the operator once.
    generated: bool = False

    @property
    def requires_token(self) -> bool:
        return self.token is not None

    def may_call(self, presented: str | None) -> bool:
        if self.token is None:
            return True
        if not presented:
            return False
        return hmac.compare_digest(presented.encode(), self.token.encode())


def access_policy(interface: str, allow_remote: bool, token_file: str = "",
                  require_token: bool = False) -> AccessPolicy:
    """The policy for a station bound to ``interface``; ValueError with one sentence when
    the combination is refused (a non-loopback bind without ``allow_remote``)."""
    loopback = is_loopback(interface)
    if not loopback and not allow_remote:
        raise ValueError(f"interface {interface} is not loopback; the station binds elsewhere "
                         f"only with allow_remote:=true (and then needs a token)")
    if token_file:
        return AccessPolicy(read_token_file(token_file))
    if loopback and not require_token:
        return AccessPolicy(None)
    return AccessPolicy(secrets.token_urlsafe(32), generated=True)


def interface_addresses() -> list[str]:
    """This machine's IPv4 addresses, one per interface that has one (read locally with
    SIOCGIFADDR: nothing is sent anywhere)."""
    found = []
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        for _, name in socket.if_nameindex():
            try:
                packed = fcntl.ioctl(probe.fileno(), 0x8915,  # SIOCGIFADDR
                                     struct.pack("256s", name.encode()[:15]))
            except OSError:
                continue
            address = socket.inet_ntoa(packed[20:24])
            if address not in found:
                found.append(address)
    return found


def allowed_hosts(interface: str, port: int) -> frozenset[str]:
    """The ``Host`` headers (``name:port``, lower case) that name a station bound to
    ``interface``: loopback's names, the interface itself and, off loopback, this machine's
    names and addresses. Any other name is a DNS-rebinding page."""
    names = {"127.0.0.1", "localhost", "[::1]"}
    if interface not in ("0.0.0.0", "::", ""):
        names.add(f"[{interface}]" if ":" in interface else interface)
    if not is_loopback(interface):
        hostname = socket.gethostname()
        names.update({hostname, f"{hostname}.local", socket.getfqdn()})
        if interface in ("0.0.0.0", "::", ""):
            names.update(interface_addresses())
    hosts = {f"{name.lower()}:{port}" for name in names}
    if port == 80:
        hosts.update(name.lower() for name in names)
    return frozenset(hosts)


class RefusalLog:
    """Refused requests, counted by cause; a log line for the first of a cause and then at
    most one per ``every`` seconds per cause, saying how many came in between (a probe
    of thousands of requests writes a few lines, not thousands)."""

    def __init__(self, log: Callable[[str], None], every: float = 10.0) -> None:
        self._log = log
        self._every = every
        self.counts: collections.Counter = collections.Counter()
        self._last: dict[str, tuple[float, int]] = {}

    @property
    def total(self) -> int:
        return sum(self.counts.values())

    def refuse(self, cause: str, line: str, now: float) -> bool:
        """Count one refusal; returns whether a line was logged."""
        self.counts[cause] += 1
        last = self._last.get(cause)
        if last is not None and now - last[0] < self._every:
            return False
        skipped = self.counts[cause] - 1 - (last[1] if last else 0)
        self._last[cause] = (now, self.counts[cause])
        self._log(line + (f" ({skipped} more refused as {cause} since the last line)" if skipped else ""))
        return True
