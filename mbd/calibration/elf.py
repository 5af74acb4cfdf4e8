"""Addresses of a linked executable's static storage, read from its ELF file (pyelftools).

A variable's address comes from the symbol table (``.symtab``), the offset of a member
inside it from the DWARF description of its type (``-g``): the way an A2L updater finds
``instance.params.Kp`` in an ECU image.  A ``static`` variable is a local symbol of its
translation unit; it is looked up after the ``STT_FILE`` symbol of that unit, so two
units' ``static`` variables of one name never get mixed up.

References: *System V Application Binary Interface*, ch. 4 (symbol table, ``STT_FILE``
ordering of local symbols); *DWARF Debugging Information Format*, version 5, sections
2.5 and 5.7 (member locations, array subranges).

Example
-------
>>> image = ElfImage("out/pi_demo_rt")                                # doctest: +SKIP
>>> image.address("instance", "pi_demo_rt_glue.c", "params.Kp")       # doctest: +SKIP
StorageLocation(address=4210752, size=8, kind='float')
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

from elftools.common.exceptions import ELFError
from elftools.elf.elffile import ELFFile

from mbd.errors import MbdError

__all__ = ["ElfImage", "ElfReadError", "StorageLocation", "is_elf"]

_PATH_PART = re.compile(r"\.?([A-Za-z_]\w*)|\[(\d+)\]")
_QUALIFIERS = ("DW_TAG_typedef", "DW_TAG_const_type", "DW_TAG_volatile_type")
_ENCODINGS = {4: "float", 5: "signed", 7: "unsigned", 8: "unsigned", 6: "signed"}


class ElfReadError(MbdError, ValueError):
    """An executable whose symbols or debug information do not give an address."""


@dataclass(frozen=True)
class StorageLocation:
    """Where one scalar lives: its address, size in bytes and kind (``float``, ...)."""

    address: int
    size: int
    kind: str


def is_elf(path: str | Path) -> bool:
    """Whether ``path`` is an ELF file (the A2L needs its symbol table)."""
    try:
        with open(path, "rb") as f:
            return f.read(4) == b"\x7fELF"
    except OSError:
        return False


class ElfImage:
    """The symbol table and DWARF types of one executable (read once, at construction)."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        try:
            self._file = self.path.open("rb")
            self._elf = ELFFile(self._file)
        except (OSError, ELFError) as exc:
            raise ElfReadError(f"cannot read executable '{self.path}': {exc}") from None
        self.little_endian = self._elf.little_endian
        self.position_independent = self._elf.header["e_type"] == "ET_DYN"
        self._symbols: dict[tuple[str, str | None], int] = {}
        symtab = self._elf.get_section_by_name(".symtab")
        if symtab is None:
            raise ElfReadError(
                f"executable '{self.path}' has no symbol table (stripped?); build it again "
                "with `mbd build` and do not strip it"
            )
        unit: str | None = None
        for sym in symtab.iter_symbols():
            kind, bind = sym["st_info"]["type"], sym["st_info"]["bind"]
            if kind == "STT_FILE":
                unit = Path(sym.name).name
            elif kind == "STT_OBJECT":
                owner = unit if bind == "STB_LOCAL" else None
                self._symbols.setdefault((sym.name, owner), sym["st_value"])
        self._dwarf = self._elf.get_dwarf_info() if self._elf.has_dwarf_info() else None
        self._units: dict[str, object] = {}

    def close(self) -> None:
        self._file.close()

    def __enter__(self) -> ElfImage:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def symbol(self, name: str, unit: str | None = None) -> int:
        """The address of variable ``name``: a ``static`` one of source file ``unit``,
        else a global one."""
        for key in ((name, unit), (name, None)):
            if key in self._symbols:
                return self._symbols[key]
        where = f" of {unit}" if unit else ""
        raise ElfReadError(f"executable '{self.path}' has no variable '{name}'{where}")

    def _unit_die(self, unit: str):
        if self._dwarf is None:
            raise ElfReadError(
                f"executable '{self.path}' has no DWARF debug information; it is needed for "
                "the layout of its structs (build with -g, as `mbd build` does)"
            )
        if unit not in self._units:
            for cu in self._dwarf.iter_CUs():
                top = cu.get_top_DIE()
                name = top.attributes.get("DW_AT_name")
                if name is not None and Path(name.value.decode(errors="replace")).name == unit:
                    self._units[unit] = top
                    break
            else:
                raise ElfReadError(f"executable '{self.path}': no debug information of {unit}")
        return self._units[unit]

    def _variable_type(self, name: str, unit: str):
        for die in self._unit_die(unit).iter_children():
            attr = die.attributes.get("DW_AT_name")
            if die.tag == "DW_TAG_variable" and attr is not None and attr.value == name.encode():
                return die.get_DIE_from_attribute("DW_AT_type")
        raise ElfReadError(f"executable '{self.path}': {unit} describes no variable '{name}'")

    def members(self, variable: str, unit: str, path: str = "") -> list[str]:
        """The member names, in declaration order, of the struct ``variable.path``."""
        die, where = self._variable_type(variable, unit), variable
        for member, index in _PATH_PART.findall(path):
            where += f".{member}" if member else f"[{index}]"
            step = _member if member else _element
            die, _ = step(_strip(die), member or int(index), where, self.path)
        die = _strip(die)
        if die.tag != "DW_TAG_structure_type":
            raise ElfReadError(f"executable '{self.path}': {where} is not a struct")
        return [
            c.attributes["DW_AT_name"].value.decode()
            for c in die.iter_children()
            if c.tag == "DW_TAG_member" and "DW_AT_name" in c.attributes
        ]

    def address(self, variable: str, unit: str, path: str = "") -> StorageLocation:
        """The location of scalar ``variable.path`` (``path`` like ``params.Kp`` or
        ``z[2]``): the symbol's address plus the member's offset from DWARF."""
        base = self.symbol(variable, unit)
        die = self._variable_type(variable, unit)
        offset, where = 0, variable
        for member, index in _PATH_PART.findall(path):
            die = _strip(die)
            if member:
                where += f".{member}"
                die, off = _member(die, member, where, self.path)
            else:
                where += f"[{index}]"
                die, off = _element(die, int(index), where, self.path)
            offset += off
        die = _strip(die)
        if die.tag != "DW_TAG_base_type":
            raise ElfReadError(f"executable '{self.path}': {where} is not a scalar ({die.tag})")
        size = die.attributes["DW_AT_byte_size"].value
        kind = _ENCODINGS.get(die.attributes["DW_AT_encoding"].value, "other")
        return StorageLocation(base + offset, size, kind)


def _strip(die):
    while die.tag in _QUALIFIERS:
        die = die.get_DIE_from_attribute("DW_AT_type")
    return die


def _member(die, name: str, where: str, path: Path):
    if die.tag != "DW_TAG_structure_type":
        raise ElfReadError(f"executable '{path}': {where}: not a member of a struct")
    for child in die.iter_children():
        attr = child.attributes.get("DW_AT_name")
        if child.tag == "DW_TAG_member" and attr is not None and attr.value == name.encode():
            loc = child.attributes["DW_AT_data_member_location"].value
            if not isinstance(loc, int):
                raise ElfReadError(
                    f"executable '{path}': {where} has a computed member location; "
                    "build with DWARF 4 or later (gcc/clang's default)"
                )
            return child.get_DIE_from_attribute("DW_AT_type"), loc
    raise ElfReadError(f"executable '{path}': the struct has no member {where}")


def _element(die, index: int, where: str, path: Path):
    if die.tag != "DW_TAG_array_type":
        raise ElfReadError(f"executable '{path}': {where}: not an array")
    sub = next(c for c in die.iter_children() if c.tag == "DW_TAG_subrange_type")
    if "DW_AT_count" in sub.attributes:
        count = sub.attributes["DW_AT_count"].value
    else:
        count = sub.attributes["DW_AT_upper_bound"].value + 1
    if not 0 <= index < count:
        raise ElfReadError(f"executable '{path}': {where} is outside the array of {count}")
    element = die.get_DIE_from_attribute("DW_AT_type")
    size = _strip(element).attributes["DW_AT_byte_size"].value
    return element, index * size
