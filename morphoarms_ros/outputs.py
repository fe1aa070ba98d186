"""Where a command may write: one check for every path a user names (pure, no rclpy).

Every command that writes a file or folder it is given (``--json``, ``--picture``,
``--plot``, ``record OUT``, ``--record``, ``stm32-sim --link``, ``--update-golden``) checks
the path here before it starts any work, so a mistake costs one sentence and never a
finished run, and nothing the command did not create is overwritten: an existing file
needs ``--force``, unless it lies in a folder the command made itself (marked with
:data:`MARKER`, as ``out/demo/``).

Each check raises :class:`OutputError` with one sentence naming the option and the path.

Writing (issue 21): every output is written to a temporary name in its own folder and
renamed into place only when it is complete (:func:`output_file`, :func:`write_output`), so
a full disk or a Ctrl-C leaves the old file or nothing, never a truncated one; a folder of
outputs is built in a temporary sibling and swapped in whole (:func:`output_folder`).
Nothing is written through a symlink unless ``--force`` is given, and then the message
names the target; a backup never overwrites an earlier one (:func:`fresh_backup`); an
output that is one of the command's inputs is refused (:func:`check_not_input`).
"""
from __future__ import annotations

import contextlib
import errno
import os
import shutil
import tempfile
from pathlib import Path
from typing import Iterator

#: Suffixes of a JSON report.
JSON_SUFFIXES = (".json",)
#: Suffixes matplotlib writes a picture as (the format follows the suffix).
PICTURE_SUFFIXES = (".png", ".svg", ".pdf")
#: A file in a folder that a command created; files in such a folder may be rewritten.
MARKER = ".morphoarms-output"


class OutputError(ValueError):
    """An output path that cannot or must not be written; the message is one sentence."""


def check_file(path: str | os.PathLike, option: str, suffixes: tuple[str, ...] | None = None,
               force: bool = False) -> Path:
    """Check that ``path`` may be written as a file (new, or existing with ``force`` or in
    a folder this suite made); returns it as a Path."""
    target = _nonempty(path, option)
    if target.is_symlink():
        real = os.path.realpath(target)
        if not force:
            raise OutputError(f"{option} {path} is a symlink to {real}; choose another path, "
                              f"or pass --force to write to {real} through it")
        if os.path.isdir(real) or (os.path.lexists(real) and not os.path.isfile(real)):
            raise OutputError(f"{option} {path} is a symlink to {real}, which is not a "
                              "regular file; choose another path")
        _check_parent(Path(real), option)
        return target
    if target.is_dir():
        raise OutputError(f"{option} {path} is a folder; name a file, "
                          f"for example {target / ('out' + (suffixes[0] if suffixes else ''))}")
    if suffixes and target.suffix.lower() not in suffixes:
        found = f"the suffix {target.suffix!r}" if target.suffix else "no suffix"
        raise OutputError(f"{option} {path}: {found} is not supported; "
                          f"name a {_either(suffixes)} file")
    if os.path.lexists(target):
        if not target.is_file():
            raise OutputError(f"{option} {path} exists and is not a regular file; choose another path")
        if not (force or made_by_suite(target)):
            raise OutputError(f"{option} {path} exists already; choose a new name, "
                              "or pass --force to overwrite it")
        if not os.access(target, os.W_OK):
            raise OutputError(f"{option} {path} is not writable by this user")
    _check_parent(target, option)
    return target


def check_new_folder(path: str | os.PathLike, option: str) -> Path:
    """Check that ``path`` does not exist and its parent folder is writable (a new bag)."""
    target = _nonempty(path, option)
    if os.path.lexists(target):
        raise OutputError(f"{option} {path} exists already; choose a new folder")
    _check_parent(target, option)
    return target


def check_link(path: str | os.PathLike, option: str, force: bool = False) -> Path:
    """Check that a symlink may be made at ``path``: nothing there, or (with ``force``)
    a symlink, never a file or folder."""
    target = _nonempty(path, option)
    if os.path.lexists(target):
        if not target.is_symlink():
            raise OutputError(f"{option} {path} exists and is not a symlink; choose another path")
        if not force:
            raise OutputError(f"{option} {path} exists already (a symlink to "
                              f"{os.readlink(target)}); choose another path, or pass --force "
                              "to replace the symlink")
    _check_parent(target, option)
    return target


def check_folder(path: str | os.PathLike, option: str) -> Path:
    """Check, without creating anything, that ``path`` may become a folder of this suite's
    outputs: absent, an empty folder, or one with :data:`MARKER`; never a symlink."""
    folder = _nonempty(path, option)
    if folder.is_symlink():
        raise OutputError(f"{option} {path} is a symlink to {os.path.realpath(folder)}; "
                          "name the folder itself")
    if os.path.lexists(folder) and not folder.is_dir():
        raise OutputError(f"{option} {path} exists and is not a folder; choose another path")
    if folder.is_dir() and not (folder / MARKER).is_file() and any(folder.iterdir()):
        raise OutputError(f"{option} {path} is a folder this command did not make and it "
                          "is not empty; choose a new or empty folder")
    _check_parent(folder, option, create=True)
    return folder


def own_folder(path: str | os.PathLike, option: str) -> Path:
    """Create ``path`` as a folder of this suite's outputs (with :data:`MARKER`), or accept
    it if it is one already or empty; refuse a folder with other contents."""
    folder = _nonempty(path, option)
    if os.path.lexists(folder) and not folder.is_dir():
        raise OutputError(f"{option} {path} exists and is not a folder; choose another path")
    if folder.is_dir():
        if (folder / MARKER).is_file():
            return folder
        if any(folder.iterdir()):
            raise OutputError(f"{option} {path} is a folder this command did not make and it "
                              "is not empty; choose a new or empty folder")
    else:
        _check_parent(folder, option, create=True)
    try:
        folder.mkdir(parents=True, exist_ok=True)
        (folder / MARKER).write_text("made by morphoarms; files in this folder may be rewritten\n")
    except OSError as exc:
        raise OutputError(f"{option} {path}: cannot create the folder ({exc.strerror})") from None
    return folder


def made_by_suite(path: str | os.PathLike) -> bool:
    """Whether ``path`` lies in a folder one of this suite's commands created."""
    return (Path(path).parent / MARKER).is_file()


def check_distinct(paths: dict[str, str | os.PathLike | None]) -> None:
    """Refuse two options naming the same path ({option: path}; None entries ignored)."""
    seen: dict[str, str] = {}
    for option, path in paths.items():
        if path is None:
            continue
        key = os.path.realpath(path)
        if key in seen:
            raise OutputError(f"{seen[key]} and {option} name the same path {path}; "
                              "give each its own")
        seen[key] = option


def check_not_input(output: str | os.PathLike | None, option: str,
                    inputs: dict[str, str | os.PathLike | None]) -> None:
    """Refuse an output that is one of the command's inputs ({what: path}), whatever
    --force says: the same file by inode (a hard link, a symlink) or by resolved path."""
    if output is None:
        return
    for what, path in inputs.items():
        if path is None:
            continue
        same = os.path.realpath(output) == os.path.realpath(path)
        if not same and os.path.exists(output) and os.path.exists(path):
            try:
                same = os.path.samefile(output, path)
            except OSError:
                same = False
        if same:
            raise OutputError(f"{option} {output} is {what} {path}; writing it would destroy "
                              "the input, so choose another path")


def fresh_backup(path: str | os.PathLike) -> Path:
    """A backup name for ``path`` that nothing uses yet: NAME.bak, else NAME.bak.1, .2 ...
    (an existing backup, or a symlink named like one, is never overwritten)."""
    path = Path(path)
    candidate = path.with_name(path.name + ".bak")
    n = 0
    while os.path.lexists(candidate):
        n += 1
        candidate = path.with_name(f"{path.name}.bak.{n}")
    return candidate


class WrittenFile:
    """Where an output went: ``path`` as the user named it, ``target`` the file written
    (the symlink's target when --force wrote through one)."""

    def __init__(self, path: Path, target: Path):
        self.path, self.target = path, target

    def __str__(self) -> str:
        if self.path != self.target:
            return f"{self.target} (through the symlink {self.path})"
        return str(self.path)

    def __fspath__(self) -> str:
        return str(self.target)


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def why_not_written(exc: OSError) -> str:
    """Why a write failed, in words (a full disk named as such)."""
    return {errno.ENOSPC: "the disk is full", errno.EFBIG: "the file size limit is reached",
            errno.EDQUOT: "the disk quota is used up"}.get(exc.errno, exc.strerror or str(exc))


def _failure(option: str, path, exc: OSError) -> OutputError:
    why = why_not_written(exc)
    return OutputError(f"{option} {path}: cannot write it ({why}); nothing was written and "
                       "no partial file is left")


@contextlib.contextmanager
def output_file(path: str | os.PathLike, option: str,
                force: bool = False) -> Iterator[Path]:
    """Yield a temporary path in the output's own folder (the suffix of the name given, so
    matplotlib picks the format the user named, also through a symlink) for the caller to write; when the block ends without an error the file is
    renamed over ``path`` (with ``force``, over a symlink's target; without, a symlink is
    refused), else it is removed and ``path`` is left as it was. An OSError (disk full,
    file size limit) becomes one OutputError sentence."""
    given = _nonempty(path, option)
    if given.is_symlink():
        if not force:
            raise OutputError(f"{option} {path} is a symlink to {os.path.realpath(given)}; "
                              "pass --force to write through it")
        target = Path(os.path.realpath(given))
    else:
        target = given
    folder = target.absolute().parent
    try:
        folder.mkdir(parents=True, exist_ok=True)
        fd, name = tempfile.mkstemp(dir=folder, prefix=f".{target.stem}.",
                                    suffix=f".part{given.suffix}")
        os.close(fd)
    except OSError as exc:
        raise _failure(option, path, exc) from None
    temporary = Path(name)
    try:
        yield temporary
        mode = (os.stat(target).st_mode & 0o7777 if target.is_file()
                else 0o666 & ~_umask())
        os.chmod(temporary, mode)
        with open(temporary, "rb") as handle:
            os.fsync(handle.fileno())
        os.replace(temporary, target)
    except OSError as exc:
        _remove(temporary)
        raise _failure(option, path, exc) from None
    except BaseException:
        _remove(temporary)
        raise


def write_output(path: str | os.PathLike, data: str | bytes, option: str,
                 force: bool = False) -> WrittenFile:
    """Write ``data`` to ``path`` whole or not at all (see :func:`output_file`)."""
    given = Path(path)
    with output_file(given, option, force) as temporary:
        with open(temporary, "wb") as handle:
            handle.write(data.encode() if isinstance(data, str) else data)
            handle.flush()
    return WrittenFile(given, Path(os.path.realpath(given)) if given.is_symlink() else given)


def _remove(path: Path) -> None:
    with contextlib.suppress(OSError):
        if path.is_dir() and not path.is_symlink():
            shutil.rmtree(path)
        else:
            path.unlink()


def _exchange(a: Path, b: Path) -> bool:
    """Swap two paths atomically (Linux renameat2 RENAME_EXCHANGE); False if unsupported."""
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        renameat2 = libc.renameat2
    except (OSError, AttributeError):
        return False
    AT_FDCWD, RENAME_EXCHANGE = -100, 2
    result = renameat2(AT_FDCWD, os.fsencode(a), AT_FDCWD, os.fsencode(b), RENAME_EXCHANGE)
    return result == 0


@contextlib.contextmanager
def output_folder(path: str | os.PathLike, option: str,
                  marker: bool = True) -> Iterator[Path]:
    """Yield a new temporary sibling folder (with :data:`MARKER`) to build the outputs in;
    when the block ends without an error it takes the place of ``path`` (which
    :func:`check_folder` accepted) in one swap, else it is removed and ``path`` is left as
    it was. Entries of the old folder that the new one does not have (a user's own notes)
    are moved over, never lost; the rest of the old folder is removed. An OSError becomes
    one OutputError sentence. ``marker=False`` leaves :data:`MARKER` out of the result (a
    folder the user goes on to fill, as ``study init``'s)."""
    target = check_folder(path, option).absolute()
    target.parent.mkdir(parents=True, exist_ok=True)
    try:
        building = Path(tempfile.mkdtemp(dir=target.parent, prefix=f".{target.name}.",
                                         suffix=".part"))
        (building / MARKER).write_text("made by morphoarms; files in this folder may be "
                                       "rewritten\n")
    except OSError as exc:
        raise OutputError(f"{option} {path}: cannot create the folder "
                          f"({why_not_written(exc)}); nothing was written") from None
    try:
        yield building
        os.chmod(building, 0o777 & ~_umask())
        if not marker:
            (building / MARKER).unlink()
    except OSError as exc:
        _remove(building)
        raise OutputError(f"{option} {path}: cannot write the folder "
                          f"({why_not_written(exc)}); nothing was written, the old folder (if "
                          "any) is unchanged") from None
    except BaseException:
        _remove(building)
        raise
    _swap_in(building, target, option, path)


def _swap_in(building: Path, target: Path, option: str, path) -> None:
    """Put the finished ``building`` folder in the place of ``target``; the old folder's
    entries that the new one lacks are moved over, the rest of it is removed."""
    if not target.is_dir():
        try:
            os.rename(building, target)
        except OSError as exc:
            _remove(building)
            raise OutputError(f"{option} {path}: cannot create the folder ({exc.strerror}); "
                              "nothing was written") from None
        return
    if _exchange(building, target):
        old = building                          # the old folder now has the temporary name
    else:
        try:
            old = Path(tempfile.mkdtemp(dir=target.parent, prefix=f".{target.name}.",
                                        suffix=".old")) / target.name
            os.rename(target, old)
        except OSError as exc:
            _remove(building)
            raise OutputError(f"{option} {path}: cannot replace the folder ({exc.strerror}); "
                              "the old folder is unchanged") from None
        try:
            os.rename(building, target)
        except OSError as exc:
            os.rename(old, target)
            _remove(building)
            raise OutputError(f"{option} {path}: cannot replace the folder ({exc.strerror}); "
                              "the old folder is unchanged") from None
    for entry in list(old.iterdir()):
        if not os.path.lexists(target / entry.name):
            with contextlib.suppress(OSError):
                os.rename(entry, target / entry.name)
    _remove(old)
    if old.parent.name.endswith(".old") and old.parent != target.parent:
        _remove(old.parent)


def _either(words: tuple[str, ...]) -> str:
    return words[0] if len(words) == 1 else f"{', '.join(words[:-1])} or {words[-1]}"


def _nonempty(path, option: str) -> Path:
    if not str(path).strip():
        raise OutputError(f"{option}: the path is empty")
    return Path(path)


def _check_parent(target: Path, option: str, create: bool = False) -> None:
    """The folder ``target`` goes into exists (or, with ``create``, its nearest existing
    ancestor does) and this user can create files there (tried, as root passes any
    permission test but not a read-only file system)."""
    parent = target.absolute().parent
    if create:
        while not parent.exists() and parent != parent.parent:
            parent = parent.parent
    if not parent.exists():
        raise OutputError(f"{option} {target}: the folder {parent} does not exist; create it first")
    if not parent.is_dir():
        raise OutputError(f"{option} {target}: {parent} is not a folder")
    try:
        fd, probe = tempfile.mkstemp(dir=parent, prefix=".morphoarms-probe-")
    except OSError as exc:
        raise OutputError(f"{option} {target}: cannot write in {parent} ({exc.strerror})") from None
    os.close(fd)
    os.unlink(probe)
