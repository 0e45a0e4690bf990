"""Checks and extraction of untrusted FMU archives.

An FMU is a zip from someone else. Before anything is extracted every member is checked:
no absolute paths or drive letters, no ``..`` components, no backslashes, no symbolic links
or other special files, no encrypted or duplicate members, no member larger than the limit
(the declared size is checked first and the real size again while extracting). Extraction
goes only into a private temporary folder (mode 0700) made for it. Every rejection raises
:class:`~coordsim.fmus.errors.FmuArchiveError` with a message naming the file and member.
:func:`refuse_dtd` refuses an XML document (``modelDescription.xml``) that declares a DOCTYPE
or an entity anywhere, in whatever encoding it is written.
"""
from __future__ import annotations

import os
import platform as _platform
import shutil
import stat
import tempfile
import zipfile
import xml.parsers.expat
from dataclasses import dataclass
from pathlib import Path

from .errors import FmuArchiveError

MIB = 1 << 20


@dataclass(frozen=True)
class ArchiveLimits:
    """Largest uncompressed member, total and member count accepted from an archive."""

    max_member_bytes: int = 256 * MIB
    max_total_bytes: int = 1024 * MIB
    max_members: int = 10_000


def _kind(info: zipfile.ZipInfo) -> str | None:
    """'symbolic link' / 'device or pipe' for special members (Unix attributes), else None."""
    mode = info.external_attr >> 16
    if info.create_system == 3 and stat.S_IFMT(mode):  # no type bits: a plain file
        if stat.S_ISLNK(mode):
            return "symbolic link"
        if not (stat.S_ISREG(mode) or stat.S_ISDIR(mode)):
            return "special file (device, pipe or socket)"
    return None


def check_members(path: str | os.PathLike, limits: ArchiveLimits = ArchiveLimits()) -> list[zipfile.ZipInfo]:
    """Return the members of the zip at ``path`` after checking each of them (see module doc)."""
    file = str(path)
    if not os.path.isfile(file):
        raise FmuArchiveError(f"{file}: no such FMU file", file)
    try:
        zf = zipfile.ZipFile(file)
    except (zipfile.BadZipFile, OSError) as exc:
        raise FmuArchiveError(f"{file}: not a valid zip archive ({exc})", file) from exc
    with zf:
        infos = zf.infolist()
    if len(infos) > limits.max_members:
        raise FmuArchiveError(f"{file}: {len(infos)} members, more than the limit of {limits.max_members}", file)
    seen: set[str] = set()
    total = 0
    for info in infos:
        name = info.orig_filename
        where = f"{file}: member '{name}'"
        if "\x00" in name or not name:
            raise FmuArchiveError(f"{where} has an invalid name", file)
        if "\\" in name:
            raise FmuArchiveError(f"{where} contains a backslash; FMU paths use forward slashes", file)
        if name.startswith("/") or (len(name) > 1 and name[1] == ":"):
            raise FmuArchiveError(f"{where} has an absolute path; refusing to extract it", file)
        parts = name.rstrip("/").split("/")
        if ".." in parts:
            raise FmuArchiveError(f"{where} leaves the extraction folder ('..' in its path); refusing to extract it", file)
        kind = _kind(info)
        if kind:
            raise FmuArchiveError(f"{where} is a {kind}; FMUs may contain only regular files and folders", file)
        if info.flag_bits & 0x1:
            raise FmuArchiveError(f"{where} is encrypted", file)
        norm = "/".join(p for p in parts if p not in ("", "."))
        if norm in seen:
            raise FmuArchiveError(f"{where} appears twice in the archive", file)
        seen.add(norm)
        if info.file_size > limits.max_member_bytes:
            raise FmuArchiveError(
                f"{where} is oversized: {info.file_size} bytes uncompressed, larger than the limit of "
                f"{limits.max_member_bytes} bytes", file)
        total += info.file_size
        if total > limits.max_total_bytes:
            raise FmuArchiveError(
                f"{file}: members total more than the limit of {limits.max_total_bytes} bytes uncompressed", file)
    return infos


def read_member(path: str | os.PathLike, name: str, limits: ArchiveLimits = ArchiveLimits()) -> bytes:
    """The bytes of one (checked) member, read with the size limit enforced."""
    file = str(path)
    with zipfile.ZipFile(file) as zf:
        try:
            info = zf.getinfo(name)
        except KeyError:
            raise FmuArchiveError(f"{file}: no member '{name}'", file) from None
        with zf.open(info) as src:
            data = src.read(limits.max_member_bytes + 1)
    if len(data) > limits.max_member_bytes:
        raise FmuArchiveError(f"{file}: member '{name}' is oversized (more than {limits.max_member_bytes} bytes)", file)
    return data


def read_head(path: str | os.PathLike, name: str, n: int = 64) -> bytes:
    """The first ``n`` bytes of one member."""
    with zipfile.ZipFile(str(path)) as zf:
        with zf.open(name) as src:
            return src.read(n)


def private_tempdir(prefix: str = "coordsim-fmu-") -> Path:
    """A new folder only the current user can read (mode 0700)."""
    return Path(tempfile.mkdtemp(prefix=prefix))


def extract(path: str | os.PathLike, dest: str | os.PathLike, limits: ArchiveLimits = ArchiveLimits()) -> Path:
    """Check every member of ``path`` and extract them into the existing folder ``dest``."""
    file = str(path)
    root = Path(dest).resolve()
    infos = check_members(file, limits)
    total = 0
    with zipfile.ZipFile(file) as zf:
        for info in infos:
            name = info.orig_filename
            target = (root / name).resolve()
            if target != root and root not in target.parents:
                raise FmuArchiveError(f"{file}: member '{name}' leaves the extraction folder", file)
            if info.is_dir():
                target.mkdir(parents=True, exist_ok=True, mode=0o700)
                continue
            target.parent.mkdir(parents=True, exist_ok=True, mode=0o700)
            written = 0
            try:
                with zf.open(info) as src, open(target, "xb") as out:
                    while True:
                        chunk = src.read(1 << 16)
                        if not chunk:
                            break
                        written += len(chunk)
                        total += len(chunk)
                        # zipfile stops at the declared size; this guards the limits regardless
                        if written > limits.max_member_bytes or total > limits.max_total_bytes:
                            raise FmuArchiveError(
                                f"{file}: member '{name}' is oversized: it inflates beyond the limit of "
                                f"{limits.max_member_bytes} bytes", file)
                        out.write(chunk)
            except (zipfile.BadZipFile, zipfile.LargeZipFile, EOFError, OSError) as exc:
                if isinstance(exc, FileExistsError):
                    raise FmuArchiveError(f"{file}: member '{name}' would overwrite an extracted file", file) from exc
                raise FmuArchiveError(f"{file}: member '{name}' is corrupt ({exc})", file) from exc
            os.chmod(target, 0o700 if name.endswith((".so", ".dylib", ".dll")) else 0o600)
    return root


def remove_tree(path: str | os.PathLike | None) -> None:
    if path and os.path.isdir(path):
        shutil.rmtree(path, ignore_errors=True)


_ELF_MACHINES = {62: "x86_64", 183: "aarch64", 3: "x86", 40: "arm", 243: "riscv", 21: "ppc64"}


def host_machine() -> str:
    m = _platform.machine().lower()
    return {"amd64": "x86_64", "arm64": "aarch64"}.get(m, m)


def describe_binary(head: bytes) -> tuple[bool, str]:
    """(loadable here, description) of a shared library from its first bytes."""
    if head[:4] == b"\x7fELF":
        bits = {1: "32-bit", 2: "64-bit"}.get(head[4], "unknown-class")
        order = "little" if head[5] == 1 else "big"
        machine = int.from_bytes(head[18:20], order) if len(head) >= 20 else -1
        arch = _ELF_MACHINES.get(machine, f"machine {machine}")
        ok = bits == "64-bit" and arch == host_machine() and os.name == "posix" and not _is_mac()
        return ok, f"{bits} ELF for {arch}"
    if head[:2] == b"MZ":
        return False, "Windows PE/DLL"
    if head[:4] in (b"\xcf\xfa\xed\xfe", b"\xce\xfa\xed\xfe", b"\xca\xfe\xba\xbe"):
        return False, "macOS Mach-O"
    return False, "not a shared library"


def _is_mac() -> bool:
    import sys

    return sys.platform == "darwin"


class _Declared(Exception):
    pass


def refuse_dtd(data: bytes, file: str, member: str = "modelDescription.xml") -> None:
    """Raise :class:`FmuArchiveError` if the XML document ``data`` declares a DOCTYPE, an entity
    or refers to an external entity. The check runs on the document as the XML parser decodes
    it (a byte order mark or the declared encoding: UTF-16 and UTF-32 included) and stops at the
    first declaration, before any entity is expanded, wherever in the document it is. A
    document that cannot be decoded or is not well-formed is left to the caller's parser."""
    def declared(*_args):
        raise _Declared

    parser = xml.parsers.expat.ParserCreate()
    parser.SetParamEntityParsing(xml.parsers.expat.XML_PARAM_ENTITY_PARSING_NEVER)
    parser.StartDoctypeDeclHandler = declared
    parser.EntityDeclHandler = declared
    parser.UnparsedEntityDeclHandler = declared
    parser.ExternalEntityRefHandler = declared
    try:
        parser.Parse(data, True)
    except _Declared:
        raise FmuArchiveError(f"{file}: {member} declares a DOCTYPE/ENTITY; refusing to parse it", file) from None
    except (xml.parsers.expat.ExpatError, ValueError, LookupError):
        return  # not well-formed or an unknown encoding: the caller's parser says so
