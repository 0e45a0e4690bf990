"""The C toolchain and the compile cache, shared by every part that builds native code.

The cache folder is ``$COORDSIM_CACHE_DIR``, else ``<tmp>/coordsim-native-<uid>``. It must be a
folder owned by this user and writable by nobody else: code loaded from it runs inside this
process, so a folder another user can write into is never used (an explicit
``COORDSIM_CACHE_DIR`` is refused with a message; for the default one a private folder for
this process is used instead, with a warning).

A cached shared library is trusted only by its checksum: :func:`store_library` moves a freshly
built library into the cache and writes the SHA-256 of its bytes beside it (both renamed into
place, never half-written); :func:`cached_library` returns an entry only if its bytes still
have that checksum and the file is owned by this user, so a truncated, emptied or swapped
entry is rebuilt (and said so) instead of being loaded.
"""
from __future__ import annotations

import hashlib
import json
import os
import shutil
import stat
import tempfile
import uuid
import warnings
from pathlib import Path

from .errors import SimulationError

_private: Path | None = None


def compiler() -> str | None:
    """The C compiler: ``$CC``, else ``gcc``, else ``cc`` (absolute path), or None."""
    for name in (os.environ.get("CC"), "gcc", "cc"):
        if name and shutil.which(name):
            return shutil.which(name)
    return None


def _unsafe(path: Path) -> str | None:
    """Why ``path`` (an existing folder) may not hold code this process loads, or None."""
    st = path.lstat()
    if stat.S_ISLNK(st.st_mode):
        return "it is a symbolic link"
    if not stat.S_ISDIR(st.st_mode):
        return "it is not a folder"
    if st.st_uid != os.getuid():
        return f"it is owned by uid {st.st_uid}, not by this user (uid {os.getuid()})"
    if st.st_mode & (stat.S_IWGRP | stat.S_IWOTH):
        return f"other users can write into it (mode {stat.S_IMODE(st.st_mode):o})"
    return None


def cache_dir() -> Path:
    """The compile cache folder (created 0700 if missing), checked as the module docstring says."""
    global _private
    explicit = os.environ.get("COORDSIM_CACHE_DIR")
    folder = Path(explicit) if explicit else Path(tempfile.gettempdir()) / f"coordsim-native-{os.getuid()}"
    try:
        folder.mkdir(mode=0o700, parents=True, exist_ok=True)
    except OSError as exc:
        if explicit:
            raise SimulationError(f"COORDSIM_CACHE_DIR '{folder}' cannot be created: {exc.strerror or exc}") from None
    why = _unsafe(folder) if folder.exists() else "it cannot be created"
    if why is None:
        return folder
    if explicit:
        raise SimulationError(f"COORDSIM_CACHE_DIR '{folder}' is not a safe compile cache: {why}; "
                              f"use a folder of your own with mode 700")
    if _private is None:
        _private = Path(tempfile.mkdtemp(prefix="coordsim-private-cache-"))
        warnings.warn(f"the compile cache '{folder}' is not used ({why}); compiling into the private "
                      f"folder '{_private}' for this process", RuntimeWarning, stacklevel=2)
    return _private


def _digest_file(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _checksum_path(lib: Path) -> Path:
    return lib.with_name(lib.name + ".sha256")


def cached_library(lib: Path) -> tuple[bool, str | None]:
    """Whether the cache entry ``lib`` may be loaded, and if not, a note saying why (None when
    there simply is no entry)."""
    if not lib.exists() and not _checksum_path(lib).exists():
        return False, None
    try:
        if lib.lstat().st_uid != os.getuid() or not stat.S_ISREG(lib.lstat().st_mode):
            return False, f"compile cache entry {lib.name} is not a file of this user; rebuilt"
        expected = _checksum_path(lib).read_text().strip()
        actual = _digest_file(lib)
    except OSError:
        return False, f"compile cache entry {lib.name} is incomplete; rebuilt"
    if actual != expected:
        return False, f"compile cache entry {lib.name} does not match its checksum (changed or cut); rebuilt"
    return True, None


def store_library(built: Path, lib: Path) -> None:
    """Move the freshly built library ``built`` to the cache entry ``lib`` with its checksum."""
    tag = f"{os.getpid()}.{uuid.uuid4().hex[:8]}"
    digest = _digest_file(built)
    staged = lib.with_name(f".{lib.name}.{tag}.tmp")
    shutil.move(str(built), staged)
    check = _checksum_path(lib).with_name(f".{_checksum_path(lib).name}.{tag}.tmp")
    check.write_text(digest + "\n")
    # the library first, then its checksum: a reader between the two sees a mismatch and rebuilds
    os.replace(staged, lib)
    os.replace(check, _checksum_path(lib))


def _record_path(name: str, suffix: str = ".json") -> Path:
    if not name.replace("_", "").isalnum() or suffix not in (".json", ".txt"):
        raise ValueError(f"not a cache record name: {name!r}{suffix}")
    return cache_dir() / f"{name}{suffix}"


def cached_text(name: str, suffix: str = ".txt") -> tuple[str | None, str | None]:
    """The text entry ``name`` of the compile cache (written by :func:`store_text`), checked
    like a library (:func:`cached_library`): (text, None), or (None, a note why it is not used;
    None when there is no entry)."""
    path = _record_path(name, suffix)
    usable, note = cached_library(path)
    if not usable:
        return None, note
    try:
        return path.read_text(), None
    except (OSError, ValueError):
        return None, f"compile cache entry {path.name} is unreadable; rebuilt"


def store_text(name: str, text: str, suffix: str = ".txt") -> None:
    """Write ``text`` as the compile cache entry ``name``, checksummed and renamed into place
    like a library; a cache that cannot be written only costs time later."""
    path = _record_path(name, suffix)
    staged = path.with_name(f".{path.name}.{os.getpid()}.{uuid.uuid4().hex[:8]}.new")
    try:
        staged.write_text(text)
        store_library(staged, path)
    except OSError:
        staged.unlink(missing_ok=True)


def cached_record(name: str) -> tuple[dict | None, str | None]:
    """The JSON record ``name`` of the compile cache (written by :func:`store_record`), checked
    like a library (:func:`cached_library`): (record, None), or (None, a note why it is not
    used; None when there is no record)."""
    text, note = cached_text(name, ".json")
    if text is None:
        return None, note
    try:
        record = json.loads(text)
    except ValueError:
        return None, f"compile cache entry {name}.json is unreadable; rebuilt"
    if not isinstance(record, dict):
        return None, f"compile cache entry {name}.json is not a record; rebuilt"
    return record, None


def store_record(name: str, record: dict) -> None:
    """Write ``record`` (JSON-serialisable) as the compile cache record ``name`` (see
    :func:`store_text`)."""
    store_text(name, json.dumps(record), ".json")
