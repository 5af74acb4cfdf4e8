"""One HIL session: the target executable and the plant simulator on one CAN bus.

:func:`run_session` runs a :class:`Session`: it builds the controller's POSIX target
(:mod:`mbd.targets.posix`), starts it as its own process, steps the plant simulator
(:mod:`mbd.hil.plant`) against it through python-can, and stops both: at the end of the
duration, on a fault, on Ctrl-C or SIGTERM.  Every wait has a timeout, so a silent or
dead peer ends the session with its reason instead of hanging it.

Lock-step: per sample the plant sends the sensor frames, waits for the command frames the
target answers with (``--lockstep``), and integrates one period: the trace is the SIL
trace.  Real time: the plant is paced to the wall clock (:class:`~mbd.hil.plant.Pacer`),
sends the sensor frames every period and applies the newest commands (zero-order hold),
while the target runs its own ``clock_nanosleep`` loop.

Every session has a wall-clock cap (:func:`wall_cap`, derived from the requested
duration unless ``max_wall`` gives one): a lock-step plant that waits for a slow
controller, or a real-time plant that fell far behind (catch-up pacing on a loaded
machine), ends there with ``exit_reason``
"wall-clock cap" and an event that says how far it got, instead of running on.  The
target's own ``--duration`` is a backstop set after the cap.

Before the first step the session compares the parameter values the target starts with
(what its ``<model>_init()`` leaves, reported by ``<model>_rt --info``) with the model's
(:func:`mbd.sil.deployed.compare_parameters`); the result carries the verdicts.
"""

from __future__ import annotations

import contextlib
import heapq
import json
import math
import os
import signal
import subprocess
import threading
import time
from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from mbd.errors import MbdError
from mbd.hil.bus import RECEIVE_BUFFER, BusSpec, open_bus, receive_buffer, receive_drops
from mbd.hil.faults import Fault, FaultInjector
from mbd.hil.lifecycle import announce_record_dir, die_with_parent, parent_exited
from mbd.hil.plant import FmuPlant, Pacer, PlantSimulator, Sensors, plant_fmu
from mbd.hil.recording import Recorder
from mbd.hil.scheduling import PlantScheduling, default_plant_priority
from mbd.hil.timing import TimingHistogram
from mbd.hil.tuning import CAL_ID, LiveTuningError
from mbd.sil.deployed import ParameterVerdict, compare_parameters
from mbd.simulation import InputSpec, SimulationResult
from mbd.system import System

__all__ = [
    "FrameCodec",
    "HilConfig",
    "HilResult",
    "Session",
    "SessionConfigError",
    "SessionError",
    "TargetProcess",
    "prepare_target",
    "run_session",
    "target_defaults",
    "wall_cap",
]


class SessionError(MbdError):
    """A session that could not start or run (target build, start-up, bus)."""


class SessionConfigError(SessionError, ValueError):
    """A session configuration that cannot run (duration, wall-clock cap, faults, plant)."""


#: The longest --duration the target takes (rt_runtime.c, DURATION_MAX_S) [s].
TARGET_DURATION_MAX = 1e9
#: How many times slower than real time a session may run by default (lock-step, the
#: library's heaviest loop, the Puma's computed torque, runs about 10 x slower on a
#: loaded 2-core VM; a real-time plant with catch-up pacing falls behind as much under
#: load, which its deadline misses report), and the wall-clock seconds granted on top.
SLOWDOWN = 40
WALL_MARGIN = 60.0
#: Seconds the target has to report ready, and after the cap to be stopped by the plant.
READY_TIMEOUT = 60.0
_STOP_SLACK = 30.0


def wall_cap(duration: float) -> float:
    """The default wall-clock cap [s] of a session of ``duration`` simulated seconds,
    counted from the target's ready line: ``SLOWDOWN * duration + WALL_MARGIN``."""
    return SLOWDOWN * duration + WALL_MARGIN


def _target_backstop(cap: float) -> float:
    """The target's --duration: after the plant's cap, whatever its start-up took."""
    return cap + READY_TIMEOUT + _STOP_SLACK


@dataclass
class HilConfig:
    """How to run a session (see :func:`run_session`)."""

    bus: BusSpec
    duration: float = 10.0
    lockstep: bool = True
    period: float | None = None  # default: the controller's Ts
    workdir: Path | None = None  # default: out/hil_<model>
    record_dir: Path | None = None  # default: <workdir>/recording
    faults: Sequence[Fault] = ()
    sensors: Sensors | None = None
    actuator_limits: Mapping[str, tuple[float, float]] = field(default_factory=dict)
    inputs: Mapping[str, InputSpec] = field(default_factory=dict)
    watchdog: int | None = None  # target cycles; default 10 (real time), 2 s (lock-step)
    priority: int | None = None  # target SCHED_FIFO priority; default 80 real time, 0 lock-step
    plant_priority: int | None = None  # the plant loop's (mbd.hil.scheduling); 70 rt, 0 ls
    cpu: int | None = None
    pacing: str = "catch-up"
    reply_timeout: float = 2.0  # lock-step: seconds to wait for the commands of one step
    silence_timeout: float = 0.5  # real time: seconds without commands => target lost
    tuning: Sequence[Any] = ()  # mbd.hil.tuning.Tune: parameter changes over CAN
    calibration: str = "frames"  # how tuning reaches the target: mbd's frames, or "xcp"
    measure: Sequence[Any] = ()  # mbd.hil.xcp_measure.Measurement: XCP DAQ into the recording
    seed: int = 0
    keep_trace: bool = True  # False (soaks): rows only in the recording, bounded memory
    plant: str = "casadi"  # or "fmu": the plant FMU through fmpy
    fmu: Path | None = None  # the plant FMU (default: exported into the workdir)
    formats: Sequence[str] = ("asc",)  # recording formats: asc, blf, mf4 (recording_formats)
    max_wall: float | None = None  # wall-clock cap [s]; default wall_cap(duration)


@dataclass
class HilResult:
    """What a session produced: traces, timing samples, counters and events."""

    system: System
    config: HilConfig
    period: float
    trace: SimulationResult
    exit_reason: str
    events: list[dict[str, Any]]
    target_stats: dict[str, Any]
    target_returncode: int | None
    plant_wake: TimingHistogram
    plant_exec: TimingHistogram
    plant_misses: int
    plant_skipped: int
    e2e_latency: TimingHistogram
    frames: dict[str, int]
    fault_counts: dict[str, int]
    command_log: list[tuple[float, np.ndarray]]  # (seconds since start, commands)
    record_dir: Path
    wall_seconds: float
    frame_lengths: dict[str, list[int]] = field(default_factory=dict)
    actuator_saturations: int = 0
    tuning: list[dict[str, Any]] = field(default_factory=list)
    samples: int = 0  # sample periods the plant advanced
    parameters: list[ParameterVerdict] = field(default_factory=list)  # target defaults
    stop_signal: str | None = None  # the signal that interrupted the session (SIGINT, ...)
    parent_exited: bool = False  # interrupted because the command that started it died
    error: str | None = None  # what ended a session with exit_reason "error"
    wall_cap: float = math.inf  # the wall-clock cap the session ran under [s]
    measured: dict[str, int] = field(default_factory=dict)  # XCP DAQ samples per event
    # per event, the DAQ samples the target took that did not arrive (None: unknown)
    measured_lost: dict[str, int | None] = field(default_factory=dict)
    plant_scheduling: dict[str, Any] = field(default_factory=dict)  # PlantScheduling.report

    @property
    def completed(self) -> bool:
        return self.exit_reason == "duration"


class FrameCodec:
    """Sensor frames out, command frames in, through the cantools database of the DBC.

    ``groups`` are the controller's rate groups (:attr:`mbd.system.Discrete.groups`): a
    multi-rate target sends a command frame in the steps its group runs.
    """

    def __init__(
        self,
        layout,
        input_names: Sequence[str],
        output_names: Sequence[str],
        groups: Sequence[Any] = (),
    ) -> None:
        db = layout.database
        self._frame_groups = [groups[f.group] for f in layout.tx if f.group >= 0 and groups]
        self._rx = [
            (db.get_message_by_frame_id(f.frame_id), f, [(s.name, s.index) for s in f.signals])
            for f in layout.rx
        ]
        self._tx = {
            f.frame_id: (
                db.get_message_by_frame_id(f.frame_id),
                [(s.name, s.index) for s in f.signals],
            )
            for f in layout.tx
        }
        self.sensor_ids = {f.frame_id for f in layout.rx}
        self.command_ids = set(self._tx)
        self.n_outputs = len(output_names)

    def commands_due(self, tick: int) -> int:
        """How many command frames the target sends in step ``tick`` (0 is the first)."""
        if not self._frame_groups:
            return len(self._tx)
        return sum(1 for g in self._frame_groups if g.due(tick))

    def sensor_messages(self, u: np.ndarray) -> list:
        import can

        out = []
        for msg, f, sigs in self._rx:
            data = msg.encode({n: float(u[i]) for n, i in sigs}, scaling=True, strict=False)
            out.append(
                can.Message(
                    arbitration_id=f.frame_id,
                    data=data,
                    is_fd=f.fd,
                    is_extended_id=f.extended,
                    bitrate_switch=f.fd,
                )
            )
        return out

    def decode_command(self, m, y: np.ndarray) -> bool:
        """Write the signals of command frame ``m`` into ``y``; False for other frames."""
        entry = self._tx.get(m.arbitration_id)
        if entry is None:
            return False
        msg, sigs = entry
        values = msg.decode(bytes(m.data), decode_choices=False, scaling=True)
        for name, i in sigs:
            y[i] = float(values[name])
        return True


def _child_setup(niceness: int):
    parent = os.getpid()

    def setup() -> None:  # pragma: no cover - runs in the child
        """The target dies with the session process (PR_SET_PDEATHSIG), even on SIGKILL,
        and does not start when the session died before the request; a lock-step target
        runs niced so that its wake-ups do not preempt the plant."""
        die_with_parent(signal.SIGTERM)
        if os.getppid() != parent:
            os._exit(1)
        if niceness:
            os.nice(niceness)

    return setup


class TargetProcess:
    """The target executable as a child process; its stderr is drained to a file."""

    def __init__(self, cmd: Sequence[str], stderr_path: Path, *, niceness: int = 0) -> None:
        self.cmd = [str(c) for c in cmd]
        self._err = stderr_path.open("w")
        # the newest lines only (a watchdog that trips all session long writes thousands);
        # every line is in the stderr file
        self.lines: deque[str] = deque(maxlen=100)
        self._ready = threading.Event()
        self.proc = subprocess.Popen(
            self.cmd,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            stdin=subprocess.DEVNULL,
            text=True,
            start_new_session=True,  # Ctrl-C reaches the session, which stops the target
            preexec_fn=_child_setup(niceness),
        )
        self._reader = threading.Thread(target=self._drain, daemon=True)
        self._reader.start()

    def _drain(self) -> None:
        for line in self.proc.stderr:
            self.lines.append(line.rstrip("\n"))
            self._err.write(line)
            self._err.flush()
            if ": ready" in line:
                self._ready.set()

    def wait_ready(self, timeout: float) -> None:
        end = time.monotonic() + timeout
        while not self._ready.wait(0.05):
            if self.proc.poll() is not None or time.monotonic() > end:
                self.stop(2.0)
                what = "exited" if self.proc.returncode is not None else "did not get ready"
                raise SessionError(
                    f"target {Path(self.cmd[0]).name} {what} (exit status "
                    f"{self.proc.returncode}): " + " | ".join(list(self.lines)[-5:])
                )

    @property
    def alive(self) -> bool:
        return self.proc.poll() is None

    @property
    def returncode(self) -> int | None:
        return self.proc.poll()

    def kill(self) -> None:
        with contextlib.suppress(ProcessLookupError):
            self.proc.kill()

    def stop(self, timeout: float = 10.0) -> int:
        """SIGTERM (the target sends safe outputs, flushes its logs), then SIGKILL."""
        if self.proc.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                self.proc.terminate()
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                self.kill()
                self.proc.wait(timeout)
        self._reader.join(timeout)
        self._err.close()
        return self.proc.returncode


def prepare_target(system: System, target_dir: str | Path):
    """Build (or reuse, when up to date) the session's target in ``target_dir``: the
    controller's DBC with the calibration frames of :mod:`mbd.hil.tuning`."""
    from mbd.hil.tuning import calibration_dbc
    from mbd.targets.posix.build import build

    target_dir = Path(target_dir)
    target_dir.mkdir(parents=True, exist_ok=True)
    dbc = target_dir / "hil_bus.dbc"
    text = calibration_dbc(system)
    if not dbc.exists() or dbc.read_text() != text:
        dbc.write_text(text)
    return build(system, target_dir, dbc=dbc)


def target_defaults(executable: str | Path) -> dict[str, float]:
    """The tunable parameters as the target executable's ``init()`` leaves them, by name
    (its ``--info``; a value it could not report is NaN, so it compares unequal)."""
    exe = Path(executable)
    try:
        proc = subprocess.run([str(exe), "--info"], capture_output=True, text=True, timeout=60)
        info = json.loads(proc.stdout) if proc.returncode == 0 else None
    except (OSError, subprocess.TimeoutExpired, ValueError) as exc:
        raise SessionError(f"{exe} --info failed: {exc}") from None
    params = info.get("params") if isinstance(info, dict) else None
    if not isinstance(params, dict):
        raise SessionError(
            f"{exe} --info reports no parameters (exit status {proc.returncode}: "
            f"{proc.stderr.strip()[:200]}); rebuild it with `mbd build`"
        )
    return {str(k): math.nan if v is None else float(v) for k, v in params.items()}


def _safe_values(system: System) -> np.ndarray:
    return np.array(
        [0.0 if s.safe is None else float(s.safe) for s in system.discrete.outputs], dtype=float
    )


class _BusDown(MbdError):
    """A send failed: the bus is off or its interface is down."""


def _link(channel: str, state: str) -> None:
    subprocess.run(["ip", "link", "set", channel, state], capture_output=True, timeout=10)


def _metadata(system: System, cfg: HilConfig, period: float, cap: float) -> dict[str, Any]:
    c = dict(
        bus=str(cfg.bus),
        duration=cfg.duration,
        wall_cap=cap,
        mode="lockstep" if cfg.lockstep else "realtime",
        period=period,
        faults=[asdict(f) for f in cfg.faults],
        sensors=asdict(cfg.sensors) if cfg.sensors else None,
        actuator_limits={k: list(v) for k, v in cfg.actuator_limits.items()},
        inputs={k: v for k, v in cfg.inputs.items() if isinstance(v, (int, float))},
        watchdog=cfg.watchdog,
        priority=cfg.priority,
        plant_priority=_plant_priority(cfg),
        pacing=cfg.pacing,
        seed=cfg.seed,
        formats=list(cfg.formats),
        measure=[asdict(m) for m in cfg.measure],
    )
    return {
        "model": system.name,
        "description": system.description,
        "model_hash": system.hash,
        "parameters": {p.name: p.value for p in system.parameters},
        "config": c,
        "started": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    }


def _plant_priority(cfg: HilConfig) -> int:
    """The plant loop's SCHED_FIFO priority: ``cfg.plant_priority`` or the mode's default."""
    if cfg.plant_priority is None:
        return default_plant_priority(cfg.lockstep)
    return cfg.plant_priority


def _session_cap(cfg: HilConfig) -> float:
    """The session's wall-clock cap [s]: ``cfg.max_wall``, else :func:`wall_cap`."""
    return wall_cap(cfg.duration) if cfg.max_wall is None else cfg.max_wall


def _check_config(cfg: HilConfig) -> None:
    """Refuse a configuration that cannot run, before anything is built or opened."""
    if not (math.isfinite(cfg.duration) and cfg.duration > 0):
        raise SessionConfigError(f"session duration must be > 0 s, got {cfg.duration}")
    cap = _session_cap(cfg)
    if not (math.isfinite(cap) and cap > 0):
        raise SessionConfigError(f"wall-clock cap (max_wall) must be > 0 s, got {cap}")
    # the target's own end (its --duration) is a backstop after the session's cap
    if _target_backstop(cap) > TARGET_DURATION_MAX:
        longest = TARGET_DURATION_MAX - READY_TIMEOUT - _STOP_SLACK
        if cfg.max_wall is not None:
            raise SessionConfigError(
                f"wall-clock cap (max_wall) {cap:g} s is too long for the target (its "
                f"limit is {TARGET_DURATION_MAX:g} s); use at most {longest:.10g} s"
            )
        raise SessionConfigError(
            f"session duration {cfg.duration:g} s is too long: its wall-clock cap "
            f"({SLOWDOWN} x duration + {WALL_MARGIN:g} s) would exceed the target's limit of "
            f"{TARGET_DURATION_MAX:g} s; use at most {(longest - WALL_MARGIN) / SLOWDOWN:.10g} s"
        )
    lossy = sorted({f.kind for f in cfg.faults if f.kind in ("drop", "corrupt", "duplicate")})
    if cfg.lockstep and lossy:
        raise SessionConfigError(
            f"fault(s) {', '.join(lossy)} would leave a lock-step sensor set incomplete or "
            "step the controller twice; run them in real time, not lock-step (delay works in both)"
        )
    if cfg.bus.kind == "virtual" and (cfg.calibration == "xcp" or cfg.measure):
        raise SessionConfigError(
            "XCP (calibration xcp, measure) talks to the target executable's slave; the "
            "virtual bus runs the controller in process without one; use udp_multicast or "
            "socketcan"
        )
    if not 0 <= _plant_priority(cfg) <= 99:
        raise SessionConfigError(
            f"plant priority {cfg.plant_priority} is not in 0..99 (0: normal scheduling)"
        )
    if cfg.plant not in ("casadi", "fmu"):
        raise SessionConfigError(f"plant {cfg.plant!r} is not 'casadi' or 'fmu'")


def _check_lockstep_groups(system: System, cfg: HilConfig) -> None:
    """A lock-step plant knows a step is done when its command frames came, so some rate
    group with outputs must run at every tick (a sufficient condition, checked cheaply)."""
    disc = system.discrete
    if not (cfg.lockstep and disc is not None and disc.multirate):
        return
    if not any(g.every == 1 and g.outputs for g in disc.groups):
        raise SessionError(
            f"model '{system.name}': a lock-step session needs a command frame in every "
            "step to know the step is done, and no rate group with outputs runs at every "
            "tick; run in real time (--realtime) or give the base rate an output"
        )


def _read_target_stats(path: Path) -> dict[str, Any]:
    """The target's statistics JSON; empty when it wrote none (killed, never started)."""
    with contextlib.suppress(OSError, ValueError):
        return json.loads(path.read_text())
    return {}


class Session:
    """One HIL session, built completely by its constructor and run once by :meth:`run`.

    The constructor creates the plant simulator, opens the bus, builds the target (or
    reuses it), opens the recording, installs the signal handlers and starts the target,
    registering the release of each on an :class:`contextlib.ExitStack` as soon as it is
    acquired.  :meth:`close` (or the end of a ``with`` block) releases them in reverse
    order on every path: the normal end, an exception, a signal; a constructor that fails
    half-way releases what it had acquired before it re-raises.  The teardown, last
    acquired first: stop the target (SIGTERM, then SIGKILL) and read its statistics, set
    a SocketCAN link that a bus-off fault set down up again, take the frames the target
    sent while it stopped (its safe outputs), restore the signal handlers, complete the
    recording with the outcome, shut the bus down, close the plant FMU.

    Raises
    ------
    SessionError, BusError, MbdError
        When the target cannot be built or started or the bus cannot be opened.
    """

    def __init__(self, system: System, cfg: HilConfig) -> None:
        _check_config(cfg)
        _check_lockstep_groups(system, cfg)
        self.system, self.cfg = system, cfg
        self.workdir = Path(cfg.workdir or Path("out") / f"hil_{system.name}")
        self.record_dir = Path(cfg.record_dir or self.workdir / "recording")
        # the outcome, completed by run() and by the teardown
        self.reason, self.error = "not started", None
        self.cap = _session_cap(cfg)  # the wall-clock cap [s], counted from the ready line
        self.stop_signal: str | None = None  # set by the SIGINT/SIGTERM/SIGHUP handler
        self.parent_exited = False  # the signal came because the parent died
        self.returncode: int | None = None
        self.target_stats: dict[str, Any] = {}
        self.measured_lost: dict[str, int | None] = {}  # XCP DAQ, after the target stopped
        self.parameters: list[ParameterVerdict] = []
        self.pacer: Pacer | None = None  # real time only
        self.scheduling = PlantScheduling(0, period=1.0)  # replaced by run()
        self.plant_running = True
        self.link_down = False  # a bus-off fault set the SocketCAN interface down
        self._resources = contextlib.ExitStack()
        try:
            self._open_plant()
            self._open_bus()
            self._build_target()
            self._open_recording()
            self._catch_signals()
            self._resources.callback(self._drain_bus)
            self._resources.callback(self._restore_link)
            self.t_wall = time.monotonic()
            self._start_target()
            self._start_xcp()
            self._check_receive_buffers()
        except BaseException:
            self._resources.close()
            raise

    # -- construction: each step registers the release of what it acquires -------------
    def _open_plant(self) -> None:
        cfg, system = self.cfg, self.system
        options = dict(
            period=cfg.period,
            inputs=cfg.inputs,
            sensors=cfg.sensors,
            actuator_limits=cfg.actuator_limits,
        )
        if cfg.plant == "fmu":
            fmu = cfg.fmu
            if fmu is None:
                fmu = self.workdir / f"plant_{system.hash[:16]}.fmu"
                if not fmu.exists():
                    plant_fmu(system, fmu)
            plant = self.plant = FmuPlant(system, fmu, **options)
            self._resources.callback(plant.close)
        else:
            self.plant = PlantSimulator(system, **options)
        self.period = self.plant.period

    def _open_bus(self) -> None:
        self.bus = open_bus(self.cfg.bus)
        self._resources.callback(self.bus.shutdown)

    def _build_target(self) -> None:
        """Build the target and set up the state the loops keep (nothing to release)."""
        from mbd.hil.tuning import Tuner

        system, cfg, plant = self.system, self.cfg, self.plant
        self.target = prepare_target(system, self.workdir / "target")
        self.measurer = self.xcp = None
        if cfg.calibration == "xcp" or cfg.measure:
            from mbd.hil.xcp_measure import XcpMeasurer
            from mbd.hil.xcp_tuning import XcpTuner

            xcp = self.xcp = self._xcp_connection()  # one master: tuning and measurement
            if cfg.measure:
                self.measurer = XcpMeasurer(
                    system.name,
                    xcp,
                    cfg.measure,
                    cfg.duration,
                    plant.period,
                    groups=system.discrete.groups,
                )
        if cfg.calibration == "xcp":
            self.tuner = XcpTuner(system, cfg.tuning, xcp)
        else:
            self.tuner = Tuner(system, self.target, cfg.tuning)
        disc = self.system.discrete
        self.codec = FrameCodec(
            self.target.layout, plant.input_names, plant.command_names, disc.groups
        )

        self.injector = FaultInjector(cfg.faults, cfg.seed)
        self.watchdog = cfg.watchdog or (
            10 if not cfg.lockstep else max(10, round(2.0 / self.period))
        )
        self.safe = _safe_values(system)
        self.events: list[dict[str, Any]] = []
        self.frames = {
            "sensor_sent": 0,
            "send_errors": 0,
            "calibration_sent": 0,
            "calibration_status_received": 0,
            "command_received": 0,
            "other_received": 0,
            "malformed_received": 0,
            **({"xcp_received": 0} if self.measurer is not None else {}),
        }
        # (measured, last frame sent) wall-clock times of the newest complete sensor sets
        self.recent_sets: deque[tuple[float, float]] = deque(maxlen=4096)
        self.latency = TimingHistogram()
        self._sets: dict[int, list] = {}  # sensor sets with frames still to send
        keep = None if cfg.keep_trace else 20000
        self.command_log: deque[tuple[float, np.ndarray]] = deque(maxlen=keep)
        self.y = plant.yd.copy()
        self.t_start = time.monotonic()
        self.last_command = self.t_start
        self.deadline = math.inf  # when the wall-clock cap is reached (monotonic)
        self.pending: list[tuple[int, int, Any]] = []
        self._seq = 0
        self.recorded_rows = 0
        self.tuning_log: list[dict[str, Any]] = []

    def _xcp_connection(self):
        """The XCP master's connection to the target, through its A2L (opened at first use)."""
        from mbd.calibration.xcp_master import read_a2l
        from mbd.hil.xcp_measure import XcpConnection

        if self.target.a2l is None:
            raise LiveTuningError(
                f"target of '{self.system.name}' has no A2L (not an ELF executable); XCP "
                "needs its addresses; use --calibration frames and no --measure"
            )
        xcp = XcpConnection(read_a2l(self.target.a2l), self.cfg.bus)
        self._resources.callback(xcp.close)
        return xcp

    def _open_recording(self) -> None:
        rec_dir = self.record_dir
        self.rec = Recorder(
            rec_dir,
            self.plant.signal_names,
            _metadata(self.system, self.cfg, self.period, self.cap),
            formats=self.cfg.formats,
            database=self.target.layout.database,
            units=dict(self.plant.units),
            daq=self._daq_channels(),
        )
        self._resources.callback(self._close_recording)
        (rec_dir / "summary.json").unlink(missing_ok=True)  # an earlier session's
        announce_record_dir(rec_dir)

    def _daq_channels(self) -> dict[str, dict[str, str]]:
        """Per XCP event measured, the names and their A2L units."""
        if self.measurer is None:
            return {}
        units = self.measurer.units
        return {e: {n: units[n] for n in names} for e, names in self.measurer.daq.items()}

    def _start_xcp(self) -> None:
        """Connect the XCP master and start its DAQ before the first sensor frames (a
        connect mid-session would hold a lock-step plant for as long as it takes, up to
        the target's watchdog); stop the DAQ before the target."""
        if self.xcp is None:
            return
        self.xcp.session()
        if self.measurer is not None:
            self._resources.callback(self._stop_measuring)
            self.measurer.start()
            names = ", ".join(f"{n}@{e}" for e, ns in self.measurer.daq.items() for n in ns)
            self.event("plant", f"measuring over XCP: {names}")

    def _stop_measuring(self) -> None:
        """Stop the DAQ before the target; a stop that failed is an event (the samples
        it kept from coming are counted lost after the target stopped)."""
        failed = self.measurer.stop(self.rec)
        if failed:
            self.event("plant", failed)

    def _catch_signals(self) -> None:
        """SIGINT/SIGTERM/SIGHUP set a flag that the loops check between steps: an
        exception raised inside a CasADi or socket call would not unwind cleanly."""
        if threading.current_thread() is not threading.main_thread():
            return  # only the main thread may install handlers (run() catches Ctrl-C)

        def on_signal(signum, frame) -> None:
            self.stop_signal = self.stop_signal or signal.Signals(signum).name
            self.parent_exited = self.parent_exited or parent_exited()

        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
            self._resources.callback(signal.signal, sig, signal.signal(sig, on_signal))

    def _target_command(self) -> list[Any]:
        cfg = self.cfg
        backstop = _target_backstop(self.cap)
        priority = cfg.priority if cfg.priority is not None else 0 if cfg.lockstep else 80
        return [
            self.target.executable,
            *cfg.bus.target_args(),
            *(["--lockstep"] if cfg.lockstep else []),
            "--period",
            repr(self.period),
            "--duration",
            repr(backstop),
            "--watchdog",
            str(self.watchdog),
            "--priority",
            str(priority),
            "--log",
            self.rec.target_log,
            "--stats",
            self.rec.target_stats,
            *(["--cpu", str(cfg.cpu)] if cfg.cpu is not None else []),
        ]

    def _start_target(self) -> None:
        """Start the target, compare its parameter defaults with the model's, wait until
        it is ready."""
        system, cfg = self.system, self.cfg
        if cfg.bus.kind == "virtual":
            from mbd.hil.virtual_target import InProcessTarget

            self.proc = InProcessTarget(
                system,
                self.target,
                cfg.bus,
                self.workdir / "virtual",
                lockstep=cfg.lockstep,
                period=self.period,
                watchdog=self.watchdog,
                stats_path=self.rec.target_stats,
            )
            held, source = self.proc.defaults, f"{system.name}_init() (in process)"
        else:
            held = target_defaults(self.target.executable)
            source = f"{self.target.executable.name} --info"
            niceness = 10 if cfg.lockstep else 0
            self.proc = TargetProcess(
                self._target_command(), self.rec.target_stderr, niceness=niceness
            )
        self._resources.callback(self._stop_target)
        self.parameters = compare_parameters(system, held, source)
        for p in self.parameters:
            if not p.passed:
                self.event("plant", f"parameter check failed: {p.message}")
        self.proc.wait_ready(READY_TIMEOUT)
        self.t_start = self.last_command = time.monotonic()
        self.deadline = self.t_start + self.cap
        self.event("target", "ready: " + self.proc.lines[-1].split(": ready", 1)[-1].strip())

    # -- run -------------------------------------------------------------------------
    def run(self) -> str:
        """Run the session until it ends; why it ended (also ``self.reason``)."""
        cfg = self.cfg
        self.scheduling = PlantScheduling(
            _plant_priority(cfg), period=self.period, avoid_cpu=cfg.cpu
        )
        try:
            with self.scheduling as rt:
                if rt.requested and not rt.active:
                    self.event("plant", f"normal scheduling: {rt.refused}")
                self.reason = self.run_lockstep() if cfg.lockstep else self.run_realtime()
        except _BusDown as exc:
            self.reason = "bus off"
            self.event("plant", f"send failed: {exc}; the plant stops")
        except KeyboardInterrupt:  # run from another thread: no handler of ours
            self.stop_signal = "SIGINT"
        except (MbdError, OSError) as exc:  # the plant or the bus failed mid-session
            self.reason, self.error = "error", str(exc)
            self.event("plant", f"error: {exc}; the plant stops")
        if self.stop_signal:
            self.reason = "interrupted"
            why = " (the command that started the session exited)" if self.parent_exited else ""
            self.event("plant", f"{self.stop_signal}{why}: stopping")
        if self.reason == "plant stopped" or self.reason.startswith("duration"):
            self.event("plant", f"session ends: {self.reason}")
        return self.reason

    def event(self, source: str, text: str) -> None:
        self.events.append(
            {
                "t": round(time.monotonic() - self.t_start, 6),
                "sim_t": round(self.plant.t, 9),
                "source": source,
                "text": text,
            }
        )

    # -- bus -------------------------------------------------------------------------
    def send(self, msg, kind: str = "sensor_sent", set_id: int | None = None) -> None:
        msg.timestamp = time.time()
        try:
            self.bus.send(msg, timeout=0.1)
        except Exception as exc:  # python-can raises CanOperationError, OSError on bus-off
            self.frames["send_errors"] += 1
            raise _BusDown(str(exc)) from None
        self.frames[kind] += 1
        self.rec.frame(msg, sent=True)
        if set_id is not None:
            entry = self._sets[set_id]
            entry[0] -= 1
            if entry[0] == 0:  # the last frame of this sensor set is on the bus
                del self._sets[set_id]
                self.recent_sets.append((entry[1], msg.timestamp))

    def send_sensors(self, u: np.ndarray) -> None:
        """Send one sensor set (through the frame faults; delayed frames go later)."""
        now, sampled = time.monotonic_ns(), time.time()
        out = [
            o
            for m in self.codec.sensor_messages(u)
            for o in self.injector.outgoing(m, self.plant.t, now)
        ]
        set_id, self._seq = self._seq, self._seq + 1
        if out:  # a set whose frames were all dropped never completes
            self._sets[set_id] = [len(out), sampled]
        for due, m in out:
            if due <= now:
                self.send(m, set_id=set_id)
            else:
                heapq.heappush(self.pending, (due, set_id, m))

    def send_due(self) -> None:
        """Send the delayed frames whose time has come."""
        now = time.monotonic_ns()
        while self.pending and self.pending[0][0] <= now:
            _, set_id, m = heapq.heappop(self.pending)
            self.send(m, set_id=set_id)

    def receive(self, timeout: float) -> bool | None:
        """Take one frame (waiting up to ``timeout``): True for a command frame, False for
        another, None when nothing came."""
        import can

        try:
            m = self.bus.recv(timeout)
        except can.CanOperationError:
            self.frames["malformed_received"] += 1
            return False
        if m is None:
            return None
        if m.arbitration_id in self.codec.sensor_ids or m.arbitration_id == CAL_ID:
            return False  # our own frame coming back (udp_multicast loops back)
        self.rec.frame(m, sent=False)
        if self.measurer is not None and self.measurer.on_frame(m):
            if m.arbitration_id == self.measurer.ids[1]:
                self.frames["xcp_received"] += 1  # the slave's DAQ packets and responses
            return False
        if self.tuner.on_frame(m, self):
            self.frames["calibration_status_received"] += 1
            return False
        if not self.codec.decode_command(m, self.y):
            self.frames["other_received"] += 1
            return False
        self.frames["command_received"] += 1
        self.last_command = time.monotonic()
        self.command_log.append((self.last_command - self.t_start, self.y.copy()))
        for sampled, sent in reversed(self.recent_sets):
            if sent <= m.timestamp:  # the newest measurement the controller can have used
                self.latency.add(round((m.timestamp - sampled) * 1e9))
                break
        return True

    def record_rows(self) -> None:
        rows, first = self.plant._rows, self.plant.first_row
        for k in range(self.recorded_rows, first + len(rows)):
            self.rec.row(k * self.plant.row_dt, rows[k - first])
        self.recorded_rows = first + len(rows)
        if not self.cfg.keep_trace:
            self.plant.forget_rows()
        if self.measurer is not None:
            self.measurer.record(self.rec)

    # -- loops -----------------------------------------------------------------------
    def session_faults(self, t: float) -> str | None:
        """Apply the session faults due at ``t``; a reason to stop, or None."""
        for f in self.injector.due(t):
            if f.kind == "stop-plant":
                self.plant_running = False
                self.event("plant", f"fault: plant stopped at t = {t:.6g} s")
            elif f.kind == "kill-target":
                self.proc.kill()
                self.event("plant", f"fault: target killed (SIGKILL) at t = {t:.6g} s")
            elif f.kind == "bus-off":
                if self.cfg.bus.kind != "socketcan":
                    self.event("plant", "fault: bus-off needs SocketCAN; ignored")
                    continue
                _link(self.cfg.bus.channel, "down")
                self.link_down = True
                self.event(
                    "plant", f"fault: {self.cfg.bus.channel} set down (bus-off) at t = {t:.6g} s"
                )
        return None

    def run_lockstep(self) -> str:
        n = int(round(self.cfg.duration / self.period))
        for k in range(n):
            tx = self.codec.commands_due(k)  # the frames of the rate groups due at step k
            if self.stop_signal:
                return "interrupted"
            if time.monotonic() >= self.deadline:
                return self.capped(k, n)
            self.session_faults(self.plant.t)
            self.tuner.poll(self)
            if not self.plant_running:
                return self.after_plant_stop()
            self.send_sensors(self.plant.measure())
            got, end = 0, time.monotonic() + self.cfg.reply_timeout
            while got < tx:
                if self.stop_signal:
                    return "interrupted"
                self.send_due()
                now = time.monotonic()
                if now >= end:
                    return self.lost_target("no command frames within the reply timeout")
                if now >= self.deadline:
                    return self.capped(k, n)
                left = min(end, self.deadline) - now
                wait = (
                    min(left, 0.05, max(0.0, (self.pending[0][0] - time.monotonic_ns()) * 1e-9))
                    if self.pending
                    else min(left, 0.05)
                )
                got += bool(self.receive(wait))
                if got < tx and not self.proc.alive:
                    return self.lost_target("the target process exited")
            if self.measurer is not None:  # lossless: step k's DAQ is in before step k+1
                late = self.measurer.await_step(k, self.cfg.reply_timeout)
                if late:
                    self.event("plant", late)
            self.plant.actuate(self.y)
            self.plant.advance()
            self.record_rows()
        return "duration"

    def run_realtime(self) -> str:
        pacer = self.pacer = Pacer(self.period, self.cfg.pacing)
        n = int(round(self.cfg.duration / self.period))
        while pacer.k < n and not self.stop_signal:
            t = pacer.k * self.period
            self.session_faults(t)
            pacer.wait()
            if time.monotonic() >= self.deadline:
                return self.capped(pacer.k, n)
            self.send_due()
            while self.receive(0.0) is not None:
                pass
            self.tuner.poll(self)
            if self.plant_running:
                # the newest commands, the measurement with them, the sample period's steps
                # (one C call on the compiled plant); then the measurement goes out
                self.send_sensors(self.plant.run_period(self.y))
                self.record_rows()
                silent = time.monotonic() - self.last_command
                if silent > self.cfg.silence_timeout:
                    return self.lost_target(f"no command frames for {silent:.3f} s")
            if not self.proc.alive:
                return self.lost_target("the target process exited")
            pacer.done()
            demoted = self.scheduling.guard(pacer.last_sleep_ns)
            if demoted:
                self.event("plant", f"SCHED_FIFO given up: {demoted}")
        if self.stop_signal:
            return "interrupted"
        return "duration" if self.plant_running else "duration (plant stopped)"

    def after_plant_stop(self) -> str:
        """Lock-step, plant stopped: listen until the target's watchdog drives it safe."""
        end = time.monotonic() + self.cfg.reply_timeout + self.watchdog * self.period * 2
        while time.monotonic() < end and self.proc.alive and not self.stop_signal:
            self.receive(0.05)
            if self.command_log and np.array_equal(self.command_log[-1][1], self.safe):
                break
        return "plant stopped"

    def capped(self, k: int, n: int) -> str:
        """The wall-clock cap is reached before step ``k`` of ``n``: the plant stops."""
        self.event(
            "plant",
            f"wall-clock cap of {self.cap:g} s reached after {k} of {n} steps "
            f"({k * self.period:g} of {self.cfg.duration:g} s simulated); the plant stops "
            "(max_wall sets the cap)",
        )
        return "wall-clock cap"

    def lost_target(self, why: str) -> str:
        code = self.proc.returncode
        state = f"exited with status {code}" if code is not None else "still running"
        self.event("plant", f"target lost: {why} (process {state}); plant stops")
        return "target lost"

    # -- teardown: the callbacks on the ExitStack, run in reverse order -------------------
    def close(self) -> None:
        """Release everything the constructor acquired (once; later calls do nothing)."""
        self._resources.close()

    def __enter__(self) -> Session:
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()

    def _stop_target(self) -> None:
        if self.reason.startswith("duration") and not self.cfg.lockstep:
            time.sleep(min(0.05, 5 * self.period))  # the target reads the last sensor frames
        self.returncode = self.proc.stop()
        self.target_stats = _read_target_stats(self.rec.target_stats)
        self._count_receive_losses()
        for e in self.target_stats.get("events", []):
            self.events.append(
                {
                    "t": None,
                    "target_t": e["t"],
                    "cycle": e["cycle"],
                    "source": "target",
                    "text": e["text"],
                }
            )

    def _count_receive_losses(self) -> None:
        """After the target stopped: the DAQ samples it took that the master did not get
        (an event says how many), and what the kernel dropped on the session's sockets
        (a reader starved longer than its receive buffer holds frames)."""
        drops = {"receive_drops": receive_drops(self.bus)}
        if self.xcp is not None and self.xcp.bus is not None:
            drops["xcp_receive_drops"] = receive_drops(self.xcp.bus)
        self.frames.update({k: n for k, n in drops.items() if n is not None})
        if self.measurer is None:
            return
        self.measured_lost = self.measurer.lost(self.target_stats)
        for event, lost in self.measured_lost.items():
            got = self.measurer.samples[event]
            if lost is None:
                self.event(
                    "plant",
                    f"XCP DAQ on event {event}: {got} samples measured; how many the target "
                    "took is unknown (it wrote no statistics), so losses are unknown",
                )
            elif lost:
                self.event(
                    "plant",
                    f"XCP DAQ on event {event}: measured {got} of {got + lost} samples "
                    f"({lost} lost)",
                )

    def _check_receive_buffers(self) -> None:
        """An event for each session socket whose receive buffer the kernel granted
        smaller than :data:`~mbd.hil.bus.RECEIVE_BUFFER`."""
        buses = [("plant", self.bus)]
        if self.xcp is not None and self.xcp.bus is not None:
            buses.append(("XCP master", self.xcp.bus))
        for who, bus in buses:
            granted = receive_buffer(bus)
            if granted is not None and granted < RECEIVE_BUFFER:
                self.event(
                    "plant",
                    f"the {who}'s bus socket has a receive buffer of {granted} bytes, less "
                    f"than the {RECEIVE_BUFFER} asked (net.core.rmem_max; SO_RCVBUFFORCE needs "
                    "CAP_NET_ADMIN): a reader starved for longer than it holds loses frames",
                )

    def _restore_link(self) -> None:
        if self.link_down:
            _link(self.cfg.bus.channel, "up")

    def _drain_bus(self) -> None:
        """Take what the target sent while it shut down (its safe outputs)."""
        with contextlib.suppress(Exception):
            while self.receive(0.05) is not None:
                pass

    def _close_recording(self) -> None:
        self.frames["delayed_unsent_at_end"] = len(self.pending)
        self.record_rows()
        self.rec.close(
            {
                "exit_reason": self.reason,
                "stop_signal": self.stop_signal,
                "parent_exited": self.parent_exited,
                "error": self.error,
                "target_returncode": self.returncode,
                "events": self.events,
            }
        )

    def result(self) -> HilResult:
        """What the session produced (after :meth:`close`)."""
        plant, pacer = self.plant, self.pacer
        return HilResult(
            system=self.system,
            config=self.cfg,
            period=self.period,
            trace=plant.trace(),
            exit_reason=self.reason,
            events=self.events,
            target_stats=self.target_stats,
            target_returncode=self.returncode,
            plant_wake=pacer.wake_latency if pacer else TimingHistogram(),
            plant_exec=pacer.exec_time if pacer else TimingHistogram(),
            plant_misses=pacer.misses if pacer else 0,
            plant_skipped=pacer.skipped if pacer else 0,
            e2e_latency=self.latency,
            frames=dict(self.frames),
            fault_counts=dict(self.injector.counts),
            command_log=list(self.command_log),
            record_dir=self.record_dir,
            wall_seconds=time.monotonic() - self.t_wall,
            frame_lengths={
                "sensor": [f.length for f in self.target.layout.rx],
                "command": [f.length for f in self.target.layout.tx],
            },
            actuator_saturations=plant.actuator_saturations,
            tuning=self.tuning_log,
            samples=plant.step_index // plant.sub,
            parameters=self.parameters,
            stop_signal=self.stop_signal,
            parent_exited=self.parent_exited,
            error=self.error,
            wall_cap=self.cap,
            measured=dict(self.measurer.samples) if self.measurer is not None else {},
            measured_lost=dict(self.measured_lost),
            plant_scheduling=self.scheduling.report(),
        )


def run_session(system: System, cfg: HilConfig) -> HilResult:
    """Run one HIL session of the closed loop ``system`` (plant + controller).

    The target is built (or reused when up to date) in ``<workdir>/target``, the recording
    goes to ``cfg.record_dir``.  The session ends at ``cfg.duration`` simulated seconds, when
    a fault ends it, or on SIGINT (Ctrl-C)/SIGTERM; in every case both sides are stopped,
    the logs are closed and a result is returned (``exit_reason`` says why it ended).

    Raises
    ------
    SessionError, BusError, MbdError
        When the target cannot be built or started or the bus cannot be opened.
    """
    with Session(system, cfg) as session:
        session.run()
    return session.result()
