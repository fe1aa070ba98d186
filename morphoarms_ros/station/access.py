"""Who may press the station's buttons (pure).

On loopback the page is the operator's own machine: buttons work without a token. Any
other interface must be asked for (``allow_remote``), and then every service call needs
the token, which is either generated and printed once (as Jupyter does) or read from a
file that only its owner can read (mode 0600). A request without the right token can
still watch (view-only). Tokens are compared in constant time.
"""
from __future__ import annotations

import hmac
import ipaddress
import os
import secrets
import socket
import stat
from dataclasses import dataclass
from pathlib import Path

TOKEN_HEADER = "X-Station-Token"
MIN_TOKEN_LENGTH = 16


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
    return AccessPolicy(secrets.token_urlsafe(24), generated=True)
