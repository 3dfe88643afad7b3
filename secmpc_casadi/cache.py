"""The on-disk cache of compiled solvers, which loads only what it built.

A shared library in the cache is native code that this process will ``dlopen``, so a
file anyone else could have written there is code execution. The cache therefore
trusts a library only if

- the cache directory is owned by the user and writable by nobody else (it is created
  ``0700``);
- the library is a regular file owned by the user and not writable by group or others;
- its SHA-256 equals the one recorded in its sidecar ``<library>.sha256`` when it was
  compiled, and the sidecar itself passes the same ownership and permission checks.

:func:`verify` checks a file and raises :class:`~secmpc_casadi.exceptions.UntrustedLibraryError`
naming the file and the reason otherwise; the compiler (:mod:`secmpc_casadi.codegen`)
then rebuilds it with a warning, and never loads it. :func:`install` moves a freshly
compiled library into place and records its hash, each write atomic (a temporary file
in the same directory, then ``os.replace``), and :func:`lock` serializes two processes
that build the same library.

The directory is ``SECMPC_CACHE_DIR``, default ``~/.cache/secmpc-casadi``. A directory
that is not the user's is refused. One that is the user's but writable by group or
others is refused too when ``SECMPC_CACHE_DIR`` names it; the default directory (which
an earlier version created with the umask's permissions) is tightened to ``0700`` with
a warning.
"""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import json
import os
import stat
import tempfile
import warnings
from collections.abc import Callable, Iterator
from pathlib import Path

from secmpc_casadi.exceptions import CodegenError, UntrustedLibraryError

SIDECAR_SUFFIX = ".sha256"
_WRITABLE_BY_OTHERS = stat.S_IWGRP | stat.S_IWOTH


def default_cache_dir() -> Path:
    """``~/.cache/secmpc-casadi``."""
    return Path.home() / ".cache" / "secmpc-casadi"


def cache_dir() -> Path:
    """The folder of compiled solvers: created ``0700`` on first use, and checked to be
    the user's alone (raises :class:`CodegenError` otherwise)."""
    named = os.environ.get("SECMPC_CACHE_DIR")
    path = Path(named) if named else default_cache_dir()
    if not path.exists():
        path.parent.mkdir(parents=True, exist_ok=True)
        with contextlib.suppress(FileExistsError):  # another process created it first
            path.mkdir(mode=0o700)
            os.chmod(path, 0o700)  # mkdir's mode is masked by the umask
    _check_directory(path, tighten=not named)
    return path


def _check_directory(path: Path, tighten: bool) -> None:
    info = os.stat(path)
    if not stat.S_ISDIR(info.st_mode):
        raise CodegenError(f"the solver cache {path} is not a directory; set SECMPC_CACHE_DIR")
    if info.st_uid != os.geteuid():
        raise CodegenError(
            f"the solver cache {path} is owned by uid {info.st_uid}, not by you "
            f"(uid {os.geteuid()}): it could hold libraries someone else built. Set "
            "SECMPC_CACHE_DIR to a directory of your own"
        )
    mode = stat.S_IMODE(info.st_mode)
    if mode & _WRITABLE_BY_OTHERS:
        if not tighten:
            raise CodegenError(
                f"the solver cache {path} is writable by group or others (mode "
                f"{mode:#o}): anyone who can write there could have a library loaded. "
                f"Run `chmod 700 {path}` or set SECMPC_CACHE_DIR to a private directory"
            )
        warnings.warn(
            f"the solver cache {path} was writable by group or others (mode {mode:#o}); "
            "its mode is now 0700 (every library in it is still checked before loading)",
            stacklevel=3,
        )
        os.chmod(path, 0o700)


def sidecar(library: Path) -> Path:
    """The file recording ``library``'s SHA-256: ``<library>.sha256``."""
    return library.with_name(library.name + SIDECAR_SUFFIX)


def file_digest(path: Path) -> str:
    """SHA-256 of a file's content (hex)."""
    with open(path, "rb") as handle:
        return hashlib.file_digest(handle, "sha256").hexdigest()


def _check_file(path: Path, what: str) -> None:
    try:
        info = os.lstat(path)
    except FileNotFoundError:
        raise UntrustedLibraryError(f"{path}: {what} is missing") from None
    if not stat.S_ISREG(info.st_mode):
        raise UntrustedLibraryError(f"{path}: {what} is not a regular file")
    if info.st_uid != os.geteuid():
        raise UntrustedLibraryError(
            f"{path}: {what} is owned by uid {info.st_uid}, not by you (uid {os.geteuid()})"
        )
    mode = stat.S_IMODE(info.st_mode)
    if mode & _WRITABLE_BY_OTHERS:
        raise UntrustedLibraryError(
            f"{path}: {what} is writable by group or others (mode {mode:#o})"
        )


def verify(library: Path) -> str:
    """Check that ``library`` may be loaded; returns its SHA-256.

    Raises:
        UntrustedLibraryError: naming the file and the reason (wrong owner, writable by
            others, no or unreadable record, or a SHA-256 that is not the recorded one).
    """
    library = Path(library)
    _check_file(library, "the library")
    record_path = sidecar(library)
    _check_file(record_path, "the record of its SHA-256")
    try:
        recorded = json.loads(record_path.read_text())["sha256"]
    except (OSError, ValueError, KeyError, TypeError):
        raise UntrustedLibraryError(f"{record_path}: the record is unreadable") from None
    digest = file_digest(library)
    if digest != recorded:
        raise UntrustedLibraryError(
            f"{library}: its SHA-256 {digest[:16]}… is not the {str(recorded)[:16]}… "
            "recorded when it was compiled"
        )
    return digest


def _write_atomically(path: Path, data: bytes, mode: int) -> None:
    handle, temporary = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    try:
        with os.fdopen(handle, "wb") as file:
            file.write(data)
            file.flush()
            os.fsync(file.fileno())
        os.chmod(temporary, mode)
        os.replace(temporary, path)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise


def install(built: Path, library: Path, details: dict) -> str:
    """Move the freshly compiled ``built`` to ``library`` (same file system) and record
    its SHA-256 with ``details`` (how it was built) in the sidecar; returns the digest.

    Call it under :func:`lock` so a concurrent build of the same library cannot pair its
    library with this one's record.
    """
    os.chmod(built, 0o700)
    digest = file_digest(built)
    os.replace(built, library)
    record = {"sha256": digest, "library": library.name, **details}
    _write_atomically(sidecar(library), json.dumps(record, indent=1).encode(), 0o600)
    return digest


def discard(library: Path) -> None:
    """Remove an untrusted ``library`` and its record (whatever they are)."""
    for path in (library, sidecar(library)):
        with contextlib.suppress(FileNotFoundError, IsADirectoryError):
            path.unlink()


@contextlib.contextmanager
def lock(library: Path) -> Iterator[None]:
    """Exclusive lock of one library's build across processes (``<library>.lock``)."""
    path = library.with_name(library.name + ".lock")
    descriptor = os.open(path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW, 0o600)
    try:
        fcntl.flock(descriptor, fcntl.LOCK_EX)
        yield
    finally:
        os.close(descriptor)  # releases the lock


def build_once(path: Path, build: Callable[[], None], stacklevel: int = 2) -> bool:
    """Under :func:`lock`, keep ``path`` if :func:`verify` trusts it; otherwise remove it
    (with a warning naming the file and the reason) and call ``build``, which compiles
    it and puts it there with :func:`install`. Returns whether it was built. ``stacklevel`` is
    the warning's, counted from this function (2: its caller)."""
    with lock(path):
        if os.path.lexists(path):
            try:
                verify(path)
                return False
            except UntrustedLibraryError as error:
                warnings.warn(f"{error}; rebuilding it, not loading it", stacklevel=stacklevel)
                discard(path)
        build()
    return True
