"""What a linux64 shared object needs, read from its ELF headers, and its run path taken out.

A build that copies a shared object into an FMU (a carried libpython, the standard library's
extension modules) checks what it needs from the machine it will run on (:func:`needed`: the
``DT_NEEDED`` libraries; :func:`glibc_versions`: the ``GLIBC_2.x`` symbol versions it asks for)
and removes the build machine's folders from it (:func:`without_run_path`: the ``DT_RPATH`` and
``DT_RUNPATH`` entries, their text blanked). 64-bit little-endian ELF only (x86-64).
"""

from __future__ import annotations

import struct

_DT_NULL, _DT_NEEDED, _DT_STRTAB, _DT_SONAME, _DT_RPATH, _DT_RUNPATH = 0, 1, 5, 14, 15, 29
_PT_LOAD, _PT_DYNAMIC = 1, 2
_SHT_GNU_VERNEED = 0x6FFFFFFE


class ElfError(ValueError):
    """Not a 64-bit little-endian ELF shared object, or one whose tables do not read."""


def _header(data: bytes) -> tuple[int, int, int, int, int, int]:
    if data[:4] != b"\x7fELF" or data[4] != 2 or data[5] != 1:
        raise ElfError("not a 64-bit little-endian ELF file")
    phoff, shoff = struct.unpack_from("<QQ", data, 0x20)
    phentsize, phnum, shentsize, shnum = struct.unpack_from("<HHHH", data, 0x36)
    return phoff, phentsize, phnum, shoff, shentsize, shnum


def _offset(data: bytes, vaddr: int) -> int:
    """The file offset of virtual address ``vaddr`` (through the PT_LOAD segments)."""
    phoff, phentsize, phnum, *_ = _header(data)
    for i in range(phnum):
        p_type, _flags, p_offset, p_vaddr, _paddr, p_filesz = struct.unpack_from("<IIQQQQ", data,
                                                                                 phoff + i * phentsize)
        if p_type == _PT_LOAD and p_vaddr <= vaddr < p_vaddr + p_filesz:
            return vaddr - p_vaddr + p_offset
    raise ElfError(f"address {vaddr:#x} is in no loaded segment")


def _dynamic(data: bytes) -> tuple[int, list[tuple[int, int]]]:
    """The file offset of the dynamic section and its (tag, value) entries up to DT_NULL."""
    phoff, phentsize, phnum, *_ = _header(data)
    for i in range(phnum):
        p_type, _flags, p_offset, _vaddr, _paddr, p_filesz = struct.unpack_from("<IIQQQQ", data,
                                                                                phoff + i * phentsize)
        if p_type == _PT_DYNAMIC:
            entries = []
            for k in range(p_filesz // 16):
                tag, value = struct.unpack_from("<qQ", data, p_offset + 16 * k)
                if tag == _DT_NULL:
                    break
                entries.append((tag, value))
            return p_offset, entries
    raise ElfError("no dynamic section (not a shared object)")


def _string(data: bytes, at: int) -> str:
    return data[at:data.index(b"\0", at)].decode("utf-8", "replace")


def _strtab(data: bytes, entries: list[tuple[int, int]]) -> int:
    for tag, value in entries:
        if tag == _DT_STRTAB:
            return _offset(data, value)
    raise ElfError("no string table")


def needed(data: bytes) -> list[str]:
    """The libraries the shared object names in ``DT_NEEDED``, in order."""
    _, entries = _dynamic(data)
    strtab = _strtab(data, entries)
    return [_string(data, strtab + v) for t, v in entries if t == _DT_NEEDED]


def soname(data: bytes) -> str | None:
    """Its ``DT_SONAME`` (the name others need it by), or None."""
    _, entries = _dynamic(data)
    strtab = _strtab(data, entries)
    return next((_string(data, strtab + v) for t, v in entries if t == _DT_SONAME), None)


def run_path(data: bytes) -> list[str]:
    """The folders of its ``DT_RPATH`` and ``DT_RUNPATH`` entries."""
    _, entries = _dynamic(data)
    strtab = _strtab(data, entries)
    return [d for t, v in entries if t in (_DT_RPATH, _DT_RUNPATH) for d in _string(data, strtab + v).split(":") if d]


def without_run_path(data: bytes) -> bytes:
    """``data`` with its ``DT_RPATH``/``DT_RUNPATH`` entries removed (the later entries move up,
    a ``DT_NULL`` fills the end) and their strings overwritten with NUL bytes."""
    at, entries = _dynamic(data)
    strtab = _strtab(data, entries)
    out = bytearray(data)
    keep = [(t, v) for t, v in entries if t not in (_DT_RPATH, _DT_RUNPATH)]
    for t, v in entries:
        if t in (_DT_RPATH, _DT_RUNPATH):
            end = data.index(b"\0", strtab + v)
            out[strtab + v:end] = bytes(end - strtab - v)
    for k, (t, v) in enumerate(keep + [(_DT_NULL, 0)] * (len(entries) - len(keep))):
        struct.pack_into("<qQ", out, at + 16 * k, t, v)
    return bytes(out)


def glibc_versions(data: bytes) -> set[tuple[int, ...]]:
    """The ``GLIBC_x.y[.z]`` versions its symbols ask for (the ``.gnu.version_r`` section), as tuples."""
    *_, shoff, shentsize, shnum = _header(data)
    sections = [struct.unpack_from("<IIQQQQIIQQ", data, shoff + i * shentsize) for i in range(shnum)]
    found: set[tuple[int, ...]] = set()
    for _name, sh_type, _flags, _addr, offset, _size, link, info, _align, _entsize in sections:
        if sh_type != _SHT_GNU_VERNEED:
            continue
        strtab = sections[link][4]
        at = offset
        for _ in range(info):
            _version, cnt, _file, aux, nxt = struct.unpack_from("<HHIII", data, at)
            a = at + aux
            for _ in range(cnt):
                _hash, _flags2, _other, name, anext = struct.unpack_from("<IHHII", data, a)
                text = _string(data, strtab + name)
                if text.startswith("GLIBC_") and text[6:].replace(".", "").isdigit():
                    found.add(tuple(int(x) for x in text[6:].split(".")))
                a += anext
            at += nxt
    return found
