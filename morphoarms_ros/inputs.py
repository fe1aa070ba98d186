"""Reading a file a user names (issue 21, item 4): one check that it is a regular file
before anything reads it. A FIFO, a device such as /dev/zero or /dev/stdin, a socket or a
folder given as a token file, a params file, an answers CSV or a trajectory would hang
the command or exhaust its memory; each is refused in one sentence. A regular file larger
than the reader's limit is refused too, before it is read."""
from __future__ import annotations

import os
import stat
from pathlib import Path

#: The default largest input read whole (a params file, a CSV, a token): 64 MiB.
MAX_INPUT_BYTES = 64 * 2 ** 20


class InputFileError(ValueError):
    """A named input that cannot or must not be read; the message is one sentence."""


def _kind(mode: int) -> str:
    if stat.S_ISDIR(mode):
        return "a folder"
    if stat.S_ISFIFO(mode):
        return "a FIFO (named pipe)"
    if stat.S_ISCHR(mode):
        return "a character device"
    if stat.S_ISBLK(mode):
        return "a block device"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "not a regular file"


def check_regular_file(path: str | os.PathLike, what: str,
                       max_bytes: int | None = MAX_INPUT_BYTES) -> Path:
    """``path`` if it is a regular file (a symlink to one is fine) of at most ``max_bytes``;
    else InputFileError: "WHAT PATH is a FIFO (named pipe), not a regular file; ..."."""
    path = Path(path)
    if not str(path).strip():
        raise InputFileError(f"{what}: the path is empty")
    try:
        info = os.stat(path)
    except FileNotFoundError:
        raise InputFileError(f"{what} {path}: no such file") from None
    except OSError as exc:
        raise InputFileError(f"{what} {path}: cannot be read ({exc.strerror})") from None
    if not stat.S_ISREG(info.st_mode):
        kind = _kind(info.st_mode)
        raise InputFileError(f"{what} {path} is {kind}, not a regular file; give a file")
    if max_bytes is not None and info.st_size > max_bytes:
        raise InputFileError(f"{what} {path} is {info.st_size / 2 ** 20:.0f} MiB, more than "
                             f"the {max_bytes / 2 ** 20:.0f} MiB such a file can be; is it the "
                             "right file?")
    return path


def read_input_bytes(path: str | os.PathLike, what: str,
                     max_bytes: int = MAX_INPUT_BYTES) -> bytes:
    """The bytes of a regular file (checked first), never more than ``max_bytes`` (a file
    that grows while it is read is cut off and refused)."""
    path = check_regular_file(path, what, max_bytes)
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0))
    except OSError as exc:
        raise InputFileError(f"{what} {path}: cannot be read ({exc.strerror})") from None
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode):      # swapped for a FIFO since the check
            raise InputFileError(f"{what} {path} is not a regular file; give a file")
        with os.fdopen(fd, "rb", closefd=False) as handle:
            data = handle.read(max_bytes + 1)
    except OSError as exc:
        raise InputFileError(f"{what} {path}: cannot be read ({exc.strerror})") from None
    finally:
        os.close(fd)
    if len(data) > max_bytes:
        raise InputFileError(f"{what} {path} is more than {max_bytes / 2 ** 20:.0f} MiB; is "
                             "it the right file?")
    return data


def read_input_text(path: str | os.PathLike, what: str, encoding: str = "utf-8",
                    max_bytes: int = MAX_INPUT_BYTES) -> str:
    """The text of a regular file (UnicodeDecodeError passes through for the caller's own
    sentence about the encoding)."""
    return read_input_bytes(path, what, max_bytes).decode(encoding)
