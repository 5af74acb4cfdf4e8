"""The A2L of a built target, checked against references no one here wrote.

- pya2ldb (an independent A2L parser) reads it, IF_DATA included, without a warning;
- every address equals the symbol's address printed by binutils' ``nm`` plus the member's
  ``offsetof`` as the C compiler computes it (a probe program), not pyelftools' DWARF;
- the running target holds, at those addresses, the model's parameter values and the
  inputs, outputs and states of its last step (read from ``/proc/PID/mem``);
- the DBC reparsed with cantools carries the A2L's ranges and units.
"""

from __future__ import annotations

import logging
import shutil
import signal
import struct
import subprocess

import cantools
import pytest
from rt_support import pi_controller, reference_outputs, start_target

from mbd.calibration.a2l import A2lError, a2l_entries, a2l_text, xcp_can_ids
from mbd.calibration.elf import ElfImage
from mbd.targets.posix.dbc import (
    FLOAT64_LIMIT,
    XCP_CMD_ID,
    XCP_RES_ID,
    DbcError,
    bus_layout,
    generate_dbc,
)

pya2l = pytest.importorskip("pya2l")


def _parse(path, capfd, caplog):
    """pya2ldb's database of the A2L at ``path`` and what the parser reported: its C++
    logger writes to the process's stdout/stderr, its Python one through logging."""
    import pya2l.model as model

    capfd.readouterr()
    caplog.clear()
    with caplog.at_level(logging.DEBUG):
        session = pya2l.import_a2l(str(path), in_memory=True, progress_bar=False, loglevel="INFO")
        module = session.query(model.Module).one()
        ifdata = session.parse_ifdata(module.if_data)
    out, err = capfd.readouterr()
    records = "\n".join(f"[{r.levelname}] {r.name}: {r.getMessage()}" for r in caplog.records)
    return session, model, ifdata, "\n".join((out, err, records))


def _complaints(log: str) -> list[str]:
    return [ln for ln in log.splitlines() if "warn" in ln.lower() or "error" in ln.lower()]


def _nm_symbols(exe) -> dict[str, list[int]]:
    out = subprocess.run(["nm", str(exe)], capture_output=True, text=True, check=True).stdout
    symbols: dict[str, list[int]] = {}
    for line in out.splitlines():
        parts = line.split()
        if len(parts) == 3:
            symbols.setdefault(parts[2], []).append(int(parts[0], 16))
    return symbols


def _offsets(pi_target, tmp_path, members: dict[str, tuple[str, str]]) -> dict[str, int]:
    """offsetof() of each member, as the C compiler lays the structs out."""
    lines = [
        "#include <stddef.h>",
        "#include <stdio.h>",
        f'#include "{pi_target.name}.h"',
        "int main(void)",
        "{",
    ]
    for key, (struct_type, member) in members.items():
        lines.append(f'    printf("%s %zu\\n", "{key}", offsetof({struct_type}, {member}));')
    lines += ["    return 0;", "}", ""]
    src = tmp_path / "offsets.c"
    src.write_text("\n".join(lines))
    exe = tmp_path / "offsets"
    includes = [f"-I{d}" for d in pi_target.include_dirs]
    subprocess.run(["cc", "-std=c99", *includes, str(src), "-o", str(exe)], check=True)
    out = subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout
    return {k: int(v) for k, v in (line.split() for line in out.splitlines())}


@pytest.mark.slow
def test_a2l_parses_in_pya2ldb_without_a_warning(pi_target, capfd, caplog, tmp_path):
    assert pi_target.a2l == pi_target.outdir / "pi.a2l"
    session, model, ifdata, log = _parse(pi_target.a2l, capfd, caplog)
    assert "Number of keywords" in log  # the parser's log was captured
    assert _complaints(log) == []
    chars = {c.name: c for c in session.query(model.Characteristic)}
    meas = {m.name: m for m in session.query(model.Measurement)}
    assert sorted(chars) == ["Ki", "Kp"]
    assert sorted(meas) == ["integral", "r", "u", "y"]
    xcp = ifdata[0]["XCP"][0]
    assert xcp["XCP_ON_CAN"][1]["CAN_ID_MASTER"] == XCP_CMD_ID
    assert xcp["XCP_ON_CAN"][1]["CAN_ID_SLAVE"] == XCP_RES_ID
    assert xcp["DAQ"][-1]["EVENT"] == [["step", "step", 0, "DAQ", 255, 1, 7, 0]]  # 1 x 10 ms
    # the detector sees warnings: without its A2ML the IF_DATA cannot be read
    text = pi_target.a2l.read_text(encoding="latin-1")
    bare = tmp_path / "bare.a2l"
    bare.write_text(text[: text.index("/begin A2ML")] + text[text.index("/end A2ML") + 9 :])
    assert _complaints(_parse(bare, capfd, caplog)[3])


@pytest.mark.slow
def test_limits_units_and_conversions(pi_target, pi_system, capfd, caplog):
    session, model, _, log = _parse(pi_target.a2l, capfd, caplog)
    db = cantools.database.load_file(str(pi_target.dbc))
    signals = {s.name: s for m in db.messages for s in m.signals}
    for m in session.query(model.Measurement):
        cm = session.query(model.CompuMethod).filter_by(name=m.conversion).one()
        assert cm.conversionType == "RAT_FUNC"
        assert (cm.coeffs.a, cm.coeffs.b, cm.coeffs.c) == (0, 1, 0)  # identity
        assert (cm.coeffs.d, cm.coeffs.e, cm.coeffs.f) == (0, 0, 1)
        if m.name in signals:  # inputs and outputs: what the DBC carries
            s = signals[m.name]
            assert (m.lowerLimit, m.upperLimit) == (s.minimum, s.maximum), m.name
            assert cm.unit == s.unit, m.name
    assert (signals["y"].minimum, signals["y"].maximum) == (-10, 10)
    assert (signals["u"].minimum, signals["u"].maximum, signals["u"].unit) == (-5, 5, "N m")
    assert (signals["r"].minimum, signals["r"].maximum) == (-FLOAT64_LIMIT, FLOAT64_LIMIT)
    kp = session.query(model.Characteristic).filter_by(name="Kp").one()
    assert (kp.lowerLimit, kp.upperLimit) == (-FLOAT64_LIMIT, FLOAT64_LIMIT)
    cm = session.query(model.CompuMethod).filter_by(name=kp.conversion).one()
    assert cm.unit == "N m/rad" and kp.deposit == "RL_FLOAT64"


@pytest.mark.slow
def test_every_address_is_the_symbol_plus_the_member_offset(pi_target, capfd, caplog, tmp_path):
    session, model, _, _ = _parse(pi_target.a2l, capfd, caplog)
    header = subprocess.run(
        ["readelf", "-h", str(pi_target.executable)], capture_output=True, text=True, check=True
    ).stdout
    assert "EXEC (Executable file)" in header  # not PIE: linked addresses are run-time ones
    nm = _nm_symbols(pi_target.executable)
    base = {}
    for name in ("instance", "step_inputs", "step_outputs"):
        assert len(nm[name]) == 1, f"{name}: {nm[name]}"
        base[name] = nm[name][0]
    off = _offsets(
        pi_target,
        tmp_path,
        {
            "Kp": ("pi_t", "params.Kp"),
            "Ki": ("pi_t", "params.Ki"),
            "integral": ("pi_t", "z[0]"),
            "r": ("pi_inputs_t", "r"),
            "y": ("pi_inputs_t", "y"),
            "u": ("pi_outputs_t", "u"),
        },
    )
    want = {
        "Kp": base["instance"] + off["Kp"],
        "Ki": base["instance"] + off["Ki"],
        "integral": base["instance"] + off["integral"],
        "r": base["step_inputs"] + off["r"],
        "y": base["step_inputs"] + off["y"],
        "u": base["step_outputs"] + off["u"],
    }
    got = {c.name: c.address for c in session.query(model.Characteristic)}
    got |= {m.name: m.ecu_address.address for m in session.query(model.Measurement)}
    assert got == want


@pytest.mark.netns
def test_running_target_holds_the_values_at_the_a2l_addresses(
    pi_target, pi_system, udp_peer, tmp_path
):
    with ElfImage(pi_target.executable) as image:
        entries = {e.name: e.address for e in a2l_entries(pi_system, pi_target.layout, image)}
    proc = start_target(pi_target.executable, "--lockstep", "--stats", str(tmp_path / "s.json"))

    def peek(name: str) -> float:
        with open(f"/proc/{proc.pid}/mem", "rb") as mem:
            mem.seek(entries[name])
            return struct.unpack("<d", mem.read(8))[0]

    try:
        assert (peek("Kp"), peek("Ki"), peek("integral")) == (2.0, 0.5, 0.0)  # init()
        inputs = [[0.75, -0.25], [1.5, 0.5]]
        for r, y in inputs:
            udp_peer.send("pi_in0", r=r, y=y)
            reply = udp_peer.recv("pi_out0")
            assert reply is not None
        assert (peek("r"), peek("y")) == (1.5, 0.5)
        assert peek("u") == reply["u"] == reference_outputs(pi_system, inputs)[-1]
        assert peek("integral") == 0.01 * (0.75 + 0.25) + 0.01 * (1.5 - 0.5)
    finally:
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(30) == 0


def test_xcp_identifiers_come_from_the_dbc(pi_system):
    text = generate_dbc(pi_system)
    assert xcp_can_ids(pi_system, bus_layout(pi_system, text)) == (XCP_CMD_ID, XCP_RES_ID)
    own = text.replace(
        "\nCM_ ", "\nBO_ 1536 pi_xcp_cmd: 8 plant\n\nBO_ 1537 pi_xcp_res: 8 pi\n\nCM_ ", 1
    )
    assert xcp_can_ids(pi_system, bus_layout(pi_system, own)) == (0x600, 0x601)
    clash = text.replace("\nCM_ ", f"\nBO_ {XCP_RES_ID} status: 8 plant\n\nCM_ ", 1)
    with pytest.raises(DbcError, match=r"frame 'status' uses 0x7f1, reserved for XCP"):
        xcp_can_ids(pi_system, bus_layout(pi_system, clash))


def test_a_pie_executable_is_refused(pi_target, tmp_path):
    if shutil.which("cc") is None:
        pytest.skip("no C compiler")
    src = tmp_path / "pie.c"
    src.write_text("static double instance;\nint main(void) { return (int)instance; }\n")
    exe = tmp_path / "pie"
    subprocess.run(["cc", "-g", "-fPIE", "-pie", str(src), "-o", str(exe)], check=True)
    with ElfImage(exe) as image, pytest.raises(A2lError, match="position independent"):
        a2l_text(pi_controller(), pi_target.layout, image)


@pytest.mark.slow
def test_mbd_build_reports_the_a2l(tmp_path, capsys):
    from mbd.catalog import load_model
    from mbd.cli import main

    assert main(["build", "dc_motor_speed_pi", "-o", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert f"a2l: {tmp_path / 'dc_motor_speed_pi.a2l'}" in out
    text = (tmp_path / "dc_motor_speed_pi.a2l").read_text(encoding="latin-1")
    tunable = [p for p in load_model("dc_motor_speed_pi").parameters if p.tunable]
    assert text.count("/begin CHARACTERISTIC") == len(tunable) > 0
