"""Where an SSD is: inside an ``.ssp`` (a zip, extracted once into a cache), a folder's
``SystemStructure.ssd``, or a bare ``.ssd``; and the files its relative URIs name.

An ``.ssp`` is extracted to ``$TMPDIR/suspension-ssp/<sha256>`` (:func:`ssp_cache`): its members
checked first (safe paths, the SSD at the root, a bounded size), a cached folder used only if
every member is there unchanged, old entries pruned.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import tempfile
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from urllib.parse import unquote, urlsplit
from xml.etree import ElementTree as ET

from plant_fmu.errors import InputError

from .format import SSD_FILE


@dataclass
class Source:
    """Where an SSD lives: its file, the folder its relative URIs start from, how messages name it."""

    ssd: Path
    base: Path
    label: str  # e.g. "x.ssp: SystemStructure.ssd"
    archive: str | None = None  # the .ssp as given, None for a bare .ssd
    problems: list[str] = field(default_factory=list)

    def name(self, file: Path) -> str:
        """How a file beside the SSD is named in messages."""
        if self.archive is None:
            return str(file)
        try:
            return f"{self.archive}: {file.relative_to(self.base).as_posix()}"
        except ValueError:
            return str(file)


def open_ssd(path: Path) -> Source:
    """Locate the SSD: inside an extracted ``.ssp``, a folder's ``SystemStructure.ssd``, or the file."""
    if path.is_dir():
        return Source(path / SSD_FILE, path, str(path / SSD_FILE),
                       problems=[] if (path / SSD_FILE).is_file() else [f"{path}: no {SSD_FILE} in this folder"])
    if not path.is_file():
        return Source(path, path.parent, str(path), problems=[f"{path}: no such file"])
    if zipfile.is_zipfile(path):
        problems: list[str] = []
        folder = _extract(path, problems)
        return Source(folder / SSD_FILE if folder else path, folder or path.parent, f"{path}: {SSD_FILE}",
                       archive=str(path), problems=problems)
    if path.suffix.lower() == ".ssp":
        return Source(path, path.parent, str(path),
                       problems=[f"{path}: not a zip archive (an .ssp is a zip holding {SSD_FILE} and resources/)"])
    return Source(path, path.parent, str(path))


#: Largest uncompressed size of an ``.ssp`` extracted into the cache (bytes): the bundle's are about 3 MB.
MAX_SSP_BYTES = int(float(os.environ.get("SUSPENSION_MAX_SSP_MB", "512")) * 2**20)
#: The cache keeps the archives used most recently, at most this many ...
CACHE_ENTRIES = 16
#: ... and none unused for longer than this (s); an entry used in the last hour is never removed.
CACHE_MAX_AGE_S = 7 * 86400
_CACHE_KEEP_S = 3600


def ssp_cache() -> Path:
    """Where ``.ssp`` archives are extracted: ``$TMPDIR/suspension-ssp``, one folder per archive's SHA-256."""
    return Path(tempfile.gettempdir()) / "suspension-ssp"


def _extract(path: Path, problems: list[str]) -> Path | None:
    """Extract an ``.ssp`` once into the cache (keyed by its SHA-256); the folder, or None.

    The archive's members are checked first (safe paths, the SSD at the root, an uncompressed
    size within :data:`MAX_SSP_BYTES`); a cached folder is used only if every member is there
    with the archive's size and CRC-32 (else it is extracted again); old entries are pruned."""
    import zlib

    data = path.read_bytes()
    digest = hashlib.sha256(data).hexdigest()
    cache = ssp_cache()
    dest = cache / digest
    tmp: Path | None = None
    try:
        with zipfile.ZipFile(path) as zf:
            infos = [i for i in zf.infolist() if not i.is_dir()]
            names = [i.filename for i in infos]
            bad = [n for n in names if n.startswith(("/", "\\")) or ".." in Path(n).parts or ":" in n]
            if bad:
                problems.append(f"{path}: archive members with unsafe paths: {', '.join(bad)}")
            if SSD_FILE not in names:
                found = ", ".join(names[:8]) + (", ..." if len(names) > 8 else "") or "nothing"
                problems.append(f"{path}: no {SSD_FILE} at the root of the archive (it holds {found})")
            total = sum(i.file_size for i in infos)
            if total > MAX_SSP_BYTES:
                problems.append(f"{path}: its members unpack to {total / 2**20:.0f} MiB, more than the "
                                f"{MAX_SSP_BYTES / 2**20:.0f} MiB allowed (SUSPENSION_MAX_SSP_MB)")
            if problems:
                return None
            if dest.is_dir() and all(_cached_ok(dest / i.filename, i) for i in infos):
                os.utime(dest)  # used now: the pruning keeps it
                return dest
            cache.mkdir(parents=True, exist_ok=True)
            tmp = Path(tempfile.mkdtemp(dir=cache, prefix=f".{digest[:16]}-"))
            _extract_members(zf, infos, tmp, path)
    except (zipfile.BadZipFile, zipfile.LargeZipFile, zlib.error, EOFError, NotImplementedError, RuntimeError,
            ValueError) as exc:
        problems.append(f"{path}: broken zip archive ({exc})")
    except InputError as exc:
        problems.append(str(exc))
    except OSError as exc:
        problems.append(f"{path}: cannot extract into {cache} ({exc.strerror or exc})")
    if problems:
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)
        return None
    shutil.rmtree(dest, ignore_errors=True)
    try:
        os.replace(tmp, dest)
    except OSError:  # another process put it in place meanwhile
        shutil.rmtree(tmp, ignore_errors=True)
    _prune_cache(cache, keep=dest)
    return dest


def _extract_members(zf: zipfile.ZipFile, infos: list, folder: Path, path: Path) -> None:
    """Every member into ``folder``, never more bytes than the archive declares (zipfile checks each CRC)."""
    budget = MAX_SSP_BYTES
    for info in infos:
        target = folder / info.filename
        target.parent.mkdir(parents=True, exist_ok=True)
        with zf.open(info) as src, open(target, "wb") as dst:
            while True:
                chunk = src.read(1 << 20)
                if not chunk:
                    break
                budget -= len(chunk)
                if budget < 0:
                    raise InputError(f"{path}: its members unpack to more than the {MAX_SSP_BYTES / 2**20:.0f} MiB "
                                     "allowed (SUSPENSION_MAX_SSP_MB)")
                dst.write(chunk)


def _cached_ok(file: Path, info: zipfile.ZipInfo) -> bool:
    """True if ``file`` holds what the archive's member ``info`` holds (size, then CRC-32)."""
    import zlib

    try:
        if file.stat().st_size != info.file_size:
            return False
        crc = 0
        with open(file, "rb") as f:
            while chunk := f.read(1 << 20):
                crc = zlib.crc32(chunk, crc)
        return crc == info.CRC
    except OSError:
        return False


def _prune_cache(cache: Path, keep: Path) -> None:
    """Keep the :data:`CACHE_ENTRIES` entries used last and none older than :data:`CACHE_MAX_AGE_S`;
    an entry used within the last hour stays (another process may be about to run it), and so
    do extractions under way (folders ``.<digest>-*`` younger than an hour)."""
    import time

    now = time.time()
    entries = []
    for d in cache.iterdir() if cache.is_dir() else ():
        try:
            age = now - d.stat().st_mtime
        except OSError:
            continue
        if d.name.startswith("."):
            if age > _CACHE_KEEP_S:  # left by an extraction that died
                shutil.rmtree(d, ignore_errors=True)
            continue
        entries.append((age, d))
    entries.sort()
    for rank, (age, d) in enumerate(entries):
        if d == keep or age < _CACHE_KEEP_S:
            continue
        if rank >= CACHE_ENTRIES or age > CACHE_MAX_AGE_S:
            shutil.rmtree(d, ignore_errors=True)


def parse_xml(file: Path, label: str, problems: list[str]) -> ET.Element | None:
    try:
        return ET.parse(file).getroot()
    except ET.ParseError as exc:
        problems.append(f"{label}: not well-formed XML ({exc})")
    except OSError as exc:
        problems.append(f"{label}: cannot read ({exc.strerror})")
    return None


def resolve(source: str, src: Source, label: str) -> Path | None:
    """The file a relative URI (from the SSD) names, if it exists; else a problem is noted."""
    parts = urlsplit(source)
    if parts.scheme or parts.netloc:
        src.problems.append(f"{label}: source {source!r}: only relative references are supported")
        return None
    file = Path(os.path.normpath(src.base / unquote(parts.path)))
    if src.archive is not None and not file.is_relative_to(src.base):
        src.problems.append(f"{label}: source {source!r} points outside the archive")
        return None
    if not file.is_file():
        where = "is not in the archive" if src.archive is not None else f"not found ({file})"
        src.problems.append(f"{label}: source {source!r} {where}")
        return None
    return file
