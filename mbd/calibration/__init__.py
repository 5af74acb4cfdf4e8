"""Calibration and measurement the industry's way: the A2L (ASAM MCD-2 MC) of a built
target, with the addresses read from its executable (:mod:`~mbd.calibration.elf`).

The XCP slave in the POSIX target and the ``mbd xcp`` master of issue 19 are not built
yet: the A2L describes where everything lives and which CAN identifiers XCP will use.
"""

from mbd.calibration.a2l import A2lError, a2l_text, write_a2l
from mbd.calibration.elf import ElfImage, ElfReadError

__all__ = ["A2lError", "ElfImage", "ElfReadError", "a2l_text", "write_a2l"]
