"""What a compiled kernel's ELF object file defines, needs and can reach.

Private helper of :mod:`poise._native`. An object file that numba compiled for one kernel
holds the kernel's native function, the functions it calls (linked in) and numba's wrappers
(the CPython entry and a C entry), which need the Python C API and numba's run-time helpers.
:func:`analyse` lists the external symbols the object file needs and the subset of them that
is *reachable* from the kernel's native function, following the relocations of the
executable sections from function to function. Only that subset can run when the native
function is called, so the loader checks it and may leave the rest unresolved.

Only 64-bit little-endian ELF (Linux) is understood; anything else is refused with
:class:`ValueError`, and the caller then does without the native path.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

_SHT_SYMTAB = 2
_SHT_RELA = 4
_SHF_EXECINSTR = 0x4
_STT_FUNC = 2
_STT_SECTION = 3
#: relocation types whose target is ``symbol + addend + 4`` (x86-64 PC-relative ones)
_PC_RELATIVE = {2, 4, 9, 41, 42}  # PC32, PLT32, GOTPCREL, GOTPCRELX, REX_GOTPCRELX


@dataclass(frozen=True)
class ObjectSymbols:
    """The external symbols of an object file.

    Attributes
    ----------
    undefined : tuple of str
        Every symbol the object file needs from outside it.
    reachable : tuple of str
        Those of ``undefined`` that the entry function can reach.
    """

    undefined: tuple[str, ...]
    reachable: tuple[str, ...]


@dataclass(frozen=True)
class _Section:
    name: str
    kind: int
    flags: int
    offset: int
    size: int
    link: int
    info: int


def _sections(data: bytes) -> list[_Section]:
    if data[:4] != b"\x7fELF" or data[4] != 2 or data[5] != 1:
        raise ValueError("not a 64-bit little-endian ELF object file")
    (shoff,) = struct.unpack_from("<Q", data, 0x28)
    shentsize, shnum, shstrndx = struct.unpack_from("<HHH", data, 0x3A)
    raw = [struct.unpack_from("<IIQQQQIIQQ", data, shoff + i * shentsize) for i in range(shnum)]
    strtab_off = raw[shstrndx][4]
    out = []
    for name, kind, flags, _addr, off, size, link, info, _align, _ent in raw:
        end = data.index(b"\0", strtab_off + name)
        out.append(
            _Section(data[strtab_off + name : end].decode(), kind, flags, off, size, link, info)
        )
    return out


def analyse(data: bytes, entry: str) -> ObjectSymbols:
    """The external symbols of an ELF object file, and those reachable from ``entry``.

    Parameters
    ----------
    data : bytes
        The object file.
    entry : str
        Name of the function whose reachable externals are wanted (defined in ``data``).

    Returns
    -------
    ObjectSymbols

    Raises
    ------
    ValueError
        Not a 64-bit little-endian ELF file, no symbol table, or ``entry`` not defined.

    Notes
    -----
    A relocation in an executable section belongs to the function whose range holds its
    offset; its target is a named symbol, or for a section symbol the function at
    ``addend + 4`` (PC-relative types) or ``addend`` in that section. Relocations in data
    sections (jump tables) are not followed: numba's code keeps no function pointers there.
    """
    secs = _sections(data)
    symtab = next((s for s in secs if s.kind == _SHT_SYMTAB), None)
    if symtab is None:
        raise ValueError("the object file has no symbol table")
    strs = secs[symtab.link]
    syms = []  # (name, type, shndx, value, size)
    for k in range(symtab.size // 24):
        st_name, st_info, _other, shndx, value, size = struct.unpack_from(
            "<IBBHQQ", data, symtab.offset + 24 * k
        )
        end = data.index(b"\0", strs.offset + st_name)
        syms.append((data[strs.offset + st_name : end].decode(), st_info & 0xF, shndx, value, size))
    funcs: dict[int, list[tuple[int, int, str]]] = {}  # shndx -> [(start, end, name)]
    for name, kind, shndx, value, size in syms:
        if kind == _STT_FUNC and shndx != 0:
            funcs.setdefault(shndx, []).append((value, value + max(size, 1), name))
    undefined = sorted({s[0] for s in syms if s[2] == 0 and s[0]})

    def function_at(shndx: int, offset: int) -> str | None:
        for start, end, name in funcs.get(shndx, ()):
            if start <= offset < end:
                return name
        return None

    calls: dict[str, set[str]] = {}  # function -> symbols it refers to
    for rel in secs:
        if rel.kind != _SHT_RELA or not secs[rel.info].flags & _SHF_EXECINSTR:
            continue
        for k in range(rel.size // 24):
            r_off, r_info, addend = struct.unpack_from("<QQq", data, rel.offset + 24 * k)
            caller = function_at(rel.info, r_off)
            if caller is None:
                continue
            name, kind, shndx, value, _ = syms[r_info >> 32]
            if kind == _STT_SECTION:
                where = value + addend + (4 if (r_info & 0xFFFFFFFF) in _PC_RELATIVE else 0)
                name = function_at(shndx, where) or ""
            if name:
                calls.setdefault(caller, set()).add(name)
    if not any(entry == f[2] for fs in funcs.values() for f in fs):
        raise ValueError(f"the object file does not define {entry!r}")
    seen, todo = {entry}, [entry]
    while todo:
        for callee in calls.get(todo.pop(), ()):
            if callee not in seen:
                seen.add(callee)
                todo.append(callee)
    return ObjectSymbols(tuple(undefined), tuple(s for s in undefined if s in seen))
