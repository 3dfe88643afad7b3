import json
import os
import stat

import pytest

from secmpc_casadi import cache
from secmpc_casadi.exceptions import CodegenError, UntrustedLibraryError


def mode(path):
    return stat.S_IMODE(os.stat(path).st_mode)


@pytest.fixture
def library(tmp_path):
    """A file installed in a private folder as a library would be, and its digest."""
    folder = tmp_path / "cache"
    folder.mkdir(mode=0o700)
    built = folder / "built.tmp"
    built.write_bytes(b"\x7fELF pretend library")
    target = folder / "thing_0123.so"
    digest = cache.install(built, target, {"flags": ["-O1"]})
    return target, digest


def test_the_cache_directory_is_created_user_only(tmp_path, monkeypatch):
    path = tmp_path / "deep" / "cache"
    monkeypatch.setenv("SECMPC_CACHE_DIR", str(path))
    old = os.umask(0o002)  # a permissive umask must not leak into the cache
    try:
        assert cache.cache_dir() == path
    finally:
        os.umask(old)
    assert mode(path) == 0o700


def test_a_named_directory_writable_by_others_is_refused(tmp_path, monkeypatch):
    path = tmp_path / "shared"
    path.mkdir()
    os.chmod(path, 0o777)
    monkeypatch.setenv("SECMPC_CACHE_DIR", str(path))
    with pytest.raises(CodegenError, match=r"writable by group or others \(mode 0o777\)"):
        cache.cache_dir()
    assert mode(path) == 0o777  # a directory the user named is never changed


def test_a_directory_of_another_user_is_refused(tmp_path, monkeypatch):
    path = tmp_path / "theirs"
    path.mkdir(mode=0o700)
    monkeypatch.setenv("SECMPC_CACHE_DIR", str(path))
    monkeypatch.setattr(os, "geteuid", lambda: os.stat(path).st_uid + 1)
    with pytest.raises(CodegenError, match="not by you"):
        cache.cache_dir()


def test_the_default_directory_writable_by_others_is_tightened_with_a_warning(
    tmp_path, monkeypatch
):
    monkeypatch.delenv("SECMPC_CACHE_DIR")
    monkeypatch.setenv("HOME", str(tmp_path))
    path = cache.default_cache_dir()
    path.mkdir(parents=True)
    os.chmod(path, 0o775)
    with pytest.warns(UserWarning, match="mode 0o775.*now 0700"):
        assert cache.cache_dir() == path
    assert mode(path) == 0o700


def test_an_installed_library_is_trusted_and_its_files_are_private(library):
    target, digest = library
    assert cache.verify(target) == digest == cache.file_digest(target)
    assert mode(target) == 0o700 and mode(cache.sidecar(target)) == 0o600
    record = json.loads(cache.sidecar(target).read_text())
    assert record["sha256"] == digest and record["flags"] == ["-O1"]


def tamper_content(target):
    with open(target, "ab") as file:
        file.write(b"payload")


def tamper_mode(target):
    os.chmod(target, 0o666)


def tamper_record(target):
    record = cache.sidecar(target)
    record.write_text(json.dumps({"sha256": "0" * 64}))


def tamper_record_mode(target):
    os.chmod(cache.sidecar(target), 0o666)


def drop_record(target):
    cache.sidecar(target).unlink()


def garble_record(target):
    cache.sidecar(target).write_text("not json")


def replace_by_a_link(target):
    real = target.with_name("elsewhere.so")
    os.replace(target, real)
    target.symlink_to(real)


@pytest.mark.parametrize(
    ("tamper", "reason"),
    [
        (tamper_content, "is not the .* recorded when it was compiled"),
        (tamper_mode, r"the library is writable by group or others \(mode 0o666\)"),
        (tamper_record, "is not the 0000000000000000… recorded"),
        (tamper_record_mode, r"record of its SHA-256 is writable by group or others"),
        (drop_record, "record of its SHA-256 is missing"),
        (garble_record, "the record is unreadable"),
        (replace_by_a_link, "the library is not a regular file"),
    ],
)
def test_a_tampered_library_is_not_trusted(library, tamper, reason):
    target, _ = library
    tamper(target)
    with pytest.raises(UntrustedLibraryError, match=reason) as error:
        cache.verify(target)
    assert target.name in str(error.value)


def test_a_library_of_another_user_is_not_trusted(library, monkeypatch):
    target, _ = library
    monkeypatch.setattr(os, "geteuid", lambda: os.lstat(target).st_uid + 1)
    with pytest.raises(UntrustedLibraryError, match="the library is owned by uid"):
        cache.verify(target)


def test_discard_removes_the_library_and_its_record(library):
    target, _ = library
    cache.discard(target)
    assert not target.exists() and not cache.sidecar(target).exists()
