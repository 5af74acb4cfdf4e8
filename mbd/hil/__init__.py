"""Hardware-in-the-loop sessions: target executable against a plant simulator over CAN.

``mbd hil MODEL`` (:mod:`mbd.hil.cli`) builds the controller's POSIX target, starts it as
its own process and runs the Python plant simulator against it over a python-can bus:

- :mod:`~mbd.hil.bus`: SocketCAN (vcan0 by default when it exists) or udp_multicast in a
  private network namespace the tool sets up itself;
- :mod:`~mbd.hil.plant`: the plant (MIL's RK4 kernel, one CasADi call per step), lock-step
  or paced to the wall clock, with sensor emulation and actuator limits;
- :mod:`~mbd.hil.session`: the session, with timeouts everywhere and a clean stop;
- :mod:`~mbd.hil.virtual_target`: the generated controller in process (``--bus virtual``);
- :mod:`~mbd.hil.faults`: dropped, delayed, duplicated, corrupt frames; a stopped plant, a
  killed target, bus-off;
- :mod:`~mbd.hil.recording`: ASC frames, CSV signals, JSON metadata, flushed as it runs;
- :mod:`~mbd.hil.tuning`: live parameter changes over CAN (calibration frames);
- :mod:`~mbd.hil.report`: timing, frame loss, latency, bus load, tracking, HIL vs SIL.

Public API (each name is imported on first use):

- sessions (:mod:`~mbd.hil.session`): :func:`run_session` with a :class:`HilConfig`,
  giving a :class:`HilResult`; :class:`SessionError`;
- buses (:mod:`~mbd.hil.bus`): :func:`parse_bus` and :func:`default_bus` give a
  :class:`BusSpec`, :func:`open_bus` opens it; :class:`BusError`;
- the plant (:mod:`~mbd.hil.plant`): :class:`PlantSimulator`, :class:`Sensors`,
  :class:`PlantError`; the in-process target :class:`InProcessTarget`
  (:mod:`~mbd.hil.virtual_target`);
- faults (:mod:`~mbd.hil.faults`): :func:`parse_fault`, :class:`Fault`,
  :class:`FaultError`;
- live tuning (:mod:`~mbd.hil.tuning`): :func:`parse_tune`, :class:`Tune`,
  :class:`Tuner`, :class:`LiveTuningError`;
- recording and reports: :class:`Recorder` (:mod:`~mbd.hil.recording`);
  :func:`summarize`, :func:`compare_with_sil` and :func:`write_report`
  (:mod:`~mbd.hil.report`).

Example
-------
A lock-step session on the in-process ``virtual`` bus, which needs no network namespace
(the udp_multicast and SocketCAN buses do); it builds the target first (a few seconds):

>>> import tempfile
>>> from mbd.catalog import load
>>> from mbd.hil import HilConfig, parse_bus, run_session, summarize
>>> with tempfile.TemporaryDirectory() as out:
...     result = run_session(load("dc_motor_speed_pi"),
...                          HilConfig(parse_bus("virtual"), duration=0.1, workdir=out))
>>> summary = summarize(result)
>>> summary["exit_reason"], summary["samples"], summary["frames"]["sensor_frames_lost"]
('duration', 100, 0)
"""

from mbd._lazy import lazy_exports

__all__, __getattr__, __dir__ = lazy_exports(
    __name__,
    {
        "mbd.hil.session": ["HilConfig", "HilResult", "SessionError", "run_session"],
        "mbd.hil.bus": ["BusError", "BusSpec", "default_bus", "open_bus", "parse_bus"],
        "mbd.hil.plant": ["PlantError", "PlantSimulator", "Sensors"],
        "mbd.hil.virtual_target": ["InProcessTarget"],
        "mbd.hil.faults": ["Fault", "FaultError", "parse_fault"],
        "mbd.hil.tuning": ["LiveTuningError", "Tune", "Tuner", "parse_tune"],
        "mbd.hil.recording": ["Recorder"],
        "mbd.hil.report": ["compare_with_sil", "summarize", "write_report"],
    },
)
