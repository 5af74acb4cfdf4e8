"""Calibration and measurement the industry's way: the A2L (ASAM MCD-2 MC) of a built
target, with the addresses read from its executable (:mod:`~mbd.calibration.elf`), and a
thin XCP master on pyxcp that speaks in its names (:mod:`~mbd.calibration.xcp_master`).

The XCP slave itself is C in the POSIX target (``mbd/targets/posix/rt_xcp.c``): it reaches
only the memory the A2L describes and refuses writes outside the A2L limits.
"""

from mbd.calibration.a2l import A2lError, a2l_text, write_a2l
from mbd.calibration.elf import ElfImage, ElfReadError

__all__ = ["A2lError", "ElfImage", "ElfReadError", "a2l_text", "write_a2l"]
