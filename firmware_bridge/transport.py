"""The serial transport: pyserial's ``serial_for_url`` (``loop://``, a device path,
``/dev/serial/by-id/...``, a pty), with timeouts, a wake-up for the I/O thread, reconnect
backoff, and the port released on every exit path. Blocking calls here belong in the
bridge's own I/O thread, never in a ROS executor.
"""
from __future__ import annotations

import os
import select
from dataclasses import dataclass

import serial


class TransportError(OSError):
    """The port could not be opened, or a read or write failed (the device vanished)."""


@dataclass
class Backoff:
    """Exponential backoff between reconnection attempts: min, 2 min, 4 min ... max."""

    minimum: float = 0.1
    maximum: float = 2.0
    _next: float = 0.0

    def next_delay(self) -> float:
        delay = self._next or self.minimum
        self._next = min(self.maximum, delay * 2)
        return delay

    def reset(self) -> None:
        self._next = 0.0


class Transport:
    """One serial port, opened on demand. ``read`` waits at most ``timeout`` seconds and
    returns early on :meth:`wake`; every failure closes the port and raises TransportError."""

    def __init__(self, url: str, baud: int = 921600, timeout: float = 0.005,
                 write_timeout: float = 0.5):
        self.url = url
        self.baud = baud
        self.timeout = timeout
        self.write_timeout = write_timeout
        self.port: serial.SerialBase | None = None
        self.bytes_written = 0
        self.bytes_read = 0
        self._wake_r, self._wake_w = os.pipe()
        self._disposed = False
        os.set_blocking(self._wake_r, False)
        os.set_blocking(self._wake_w, False)

    @property
    def disposed(self) -> bool:
        return self._disposed

    @property
    def is_open(self) -> bool:
        return self.port is not None and self.port.is_open

    def open(self) -> None:
        self.close()
        try:
            port = serial.serial_for_url(self.url, do_not_open=True)
            port.baudrate = self.baud
            port.timeout = self.timeout
            port.write_timeout = self.write_timeout
            if "://" not in self.url:
                # A lock (flock) on the device: a second bridge on the same port is refused
                # instead of fighting over it.
                port.exclusive = True
            port.open()
        except (serial.SerialException, OSError, ValueError) as exc:
            if "exclusively lock" in str(exc):
                from firmware_bridge.ports import held_sentence

                raise TransportError(f"cannot open {self.url}: "
                                     f"{held_sentence(self.url)}") from exc
            raise TransportError(f"cannot open {self.url}: {exc}") from exc
        # The MorphoGear host holds RTS and DTR low; a pty or loop:// may not have them.
        for line in ("rts", "dtr"):
            try:
                setattr(port, line, False)
            except (serial.SerialException, OSError, ValueError):
                pass
        try:
            port.reset_input_buffer()
        except (serial.SerialException, OSError):
            pass
        self.port = port

    def _fileno(self) -> int | None:
        try:
            return self.port.fileno()  # type: ignore[union-attr]
        except (AttributeError, NotImplementedError, serial.SerialException, OSError):
            return None

    def read(self, timeout: float | None = None) -> bytes:
        """Bytes available within ``timeout`` (default: the port's), possibly none."""
        port = self._require()
        timeout = self.timeout if timeout is None else timeout
        try:
            fd = self._fileno()
            if fd is not None:
                readable, _, _ = select.select([fd, self._wake_r], [], [], timeout)
                self._drain_wake()
                if fd not in readable:
                    return b""
                waiting = port.in_waiting
                if not waiting:
                    # Readable with nothing to read: the device is gone (EOF / hang-up).
                    data = port.read(1)
                    if not data:
                        raise TransportError(f"{self.url}: device reports readiness but no data")
                    return data
                data = port.read(waiting)
            else:
                data = port.read(max(1, port.in_waiting))
        except TransportError:
            self.close()
            raise
        except (serial.SerialException, OSError, TypeError) as exc:
            self.close()
            raise TransportError(f"{self.url}: read failed: {exc}") from exc
        self.bytes_read += len(data)
        return data

    def write(self, data: bytes) -> None:
        port = self._require()
        try:
            port.write(data)
        except (serial.SerialException, OSError) as exc:
            self.close()
            raise TransportError(f"{self.url}: write failed: {exc}") from exc
        self.bytes_written += len(data)

    def wake(self) -> None:
        """Make a waiting :meth:`read` return now (from any thread)."""
        if self._disposed:
            return
        try:
            os.write(self._wake_w, b"\x00")
        except (BlockingIOError, OSError):
            pass

    def _drain_wake(self) -> None:
        try:
            while os.read(self._wake_r, 64):
                pass
        except (BlockingIOError, OSError):
            pass

    def _require(self) -> serial.SerialBase:
        if not self.is_open:
            raise TransportError(f"{self.url} is not open")
        return self.port  # type: ignore[return-value]

    def close(self) -> None:
        """Release the port (idempotent, never raises)."""
        port, self.port = self.port, None
        if port is not None:
            try:
                port.close()
            except Exception:  # noqa: BLE001 - closing must not fail an exit path
                pass

    def dispose(self) -> None:
        """Close the port and the wake-up pipe; the transport is unusable afterwards."""
        self.close()
        if self._disposed:
            return
        self._disposed = True
        for fd in (self._wake_r, self._wake_w):
            try:
                os.close(fd)
            except OSError:
                pass

    def __enter__(self) -> "Transport":
        return self

    def __exit__(self, *exc) -> None:
        self.dispose()
