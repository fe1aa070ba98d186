"""What may be named as the STM32's serial port (issue 21, item 5): one check for `up
--port`, `doctor --port` and the bridge, and who holds a port that another process has
locked. Pure (no rclpy); pyserial is imported only to list its URL handlers."""
from __future__ import annotations

import os
import stat
from pathlib import Path

#: pyserial URL schemes (serial.protocol_handler_packages' modules), for a port like
#: loop:// or socket://host:port.
PYSERIAL_SCHEMES = ("alt", "cp2110", "hwgrep", "loop", "rfc2217", "socket", "spy")


def has_url_handler(scheme: str) -> bool:
    """Whether pyserial's serial_for_url can open ``scheme://``: one of its own handlers,
    or a ``protocol_<scheme>`` module in a package registered in
    ``serial.protocol_handler_packages`` (as the in-process ``stm32sim://`` of a lockstep
    replay)."""
    import importlib.util

    if scheme in PYSERIAL_SCHEMES:
        return True
    if not scheme.isidentifier():
        return False
    try:
        import serial
    except ImportError:
        return False
    for package in getattr(serial, "protocol_handler_packages", ()):
        try:
            if importlib.util.find_spec(f"{package}.protocol_{scheme}") is not None:
                return True
        except (ImportError, ValueError):
            continue
    return False


def port_problem(port: str) -> str | None:
    """Why ``port`` cannot be the STM32's serial port, as one sentence, or None: an empty
    name, an unknown URL scheme (bogus://x), a path that does not exist, a regular file or
    a folder (not a device), a device this user may not open."""
    if not port.strip():
        return "the serial port is empty; name a device such as /dev/ttyUSB0 or a pyserial URL"
    if "://" in port:
        scheme = port.split("://", 1)[0].lower()
        if not has_url_handler(scheme):
            return (f"{port} is no serial port: pyserial has no {scheme}:// handler (use a "
                    f"device path, or one of {', '.join(s + '://' for s in PYSERIAL_SCHEMES)})")
        return None
    try:
        info = os.stat(port)
    except FileNotFoundError:
        return f"the serial port {port} does not exist"
    except OSError as exc:
        return f"the serial port {port} cannot be examined ({exc.strerror})"
    if stat.S_ISDIR(info.st_mode):
        return f"{port} is a folder, not a serial device"
    if stat.S_ISREG(info.st_mode):
        return f"{port} is a regular file, not a serial device"
    if not stat.S_ISCHR(info.st_mode):
        return f"{port} is not a character device, so not a serial port"
    if not os.access(port, os.R_OK | os.W_OK):
        return f"no permission to open {port} (add yourself to the dialout group)"
    return None


def holders(port: str) -> list[str]:
    """The processes (``pid NAME``) that have ``port`` open, from /proc (empty when none is
    found or /proc cannot be read)."""
    try:
        target = os.path.realpath(port)
        me = os.getpid()
    except OSError:
        return []
    found = []
    proc = Path("/proc")
    try:
        pids = [p for p in proc.iterdir() if p.name.isdigit() and int(p.name) != me]
    except OSError:
        return []
    for pid in pids:
        try:
            for fd in (pid / "fd").iterdir():
                if os.path.realpath(fd) == target:
                    name = (pid / "comm").read_text().strip()
                    cmdline = " ".join((pid / "cmdline").read_bytes().replace(b"\0", b" ")
                                       .decode(errors="replace").split())
                    found.append(f"pid {pid.name} ({cmdline[:80] or name})")
                    break
        except OSError:
            continue
    return found


def held_sentence(port: str) -> str:
    """The port is locked by another process: who, and what to do."""
    who = holders(port)
    by = f" by {', '.join(who)}" if who else " by another process"
    return (f"the serial port {port} is held{by} (another `morphoarms up`?); stop it first, "
            "two bridges on one port would fight over it")
