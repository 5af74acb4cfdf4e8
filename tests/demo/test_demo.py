"""`mbd demo --quick` end to end: every artefact exists, and the report renders in Chromium."""

import json
import re
import shutil
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

import pytest
from fmpy.validation import validate_fmu

pytestmark = [pytest.mark.slow, pytest.mark.serial]  # its HIL step runs in real time


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    out = tmp_path_factory.mktemp("demo") / "out"
    proc = subprocess.run(
        [sys.executable, "-m", "mbd.cli", "demo", "--quick", "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=1200,
    )
    return out, proc


def step(out: Path, key: str) -> dict:
    steps = json.loads((out / "steps.json").read_text())["steps"]
    return next(s for s in steps if s["key"] == key)


def test_demo_completes_and_prints_its_total_time(demo):
    out, proc = demo
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert re.search(r"mbd demo completed in \d+\.\d s", proc.stdout)
    steps = json.loads((out / "steps.json").read_text())
    assert steps["complete"] is True
    assert [s["status"] for s in steps["steps"]] == ["ok"] * 7


def test_generated_c_builds_into_a_target_that_answers(demo):
    out, _ = demo
    exe = out / step(out, "target")["artefacts"]["executable"]
    info = subprocess.run([str(exe), "--info"], capture_output=True, text=True, timeout=30)
    assert info.returncode == 0 and json.loads(info.stdout)["model_bytes"] > 0


def test_fmus_validate_and_hold_their_sources(demo):
    out, _ = demo
    fmus = [out / p for k, p in step(out, "fmu")["artefacts"].items() if p.endswith(".fmu")]
    assert len(fmus) == 2
    for fmu in fmus:
        assert validate_fmu(str(fmu)) == []
        names = zipfile.ZipFile(fmu).namelist()
        assert "modelDescription.xml" in names and any(n.startswith("sources/") for n in names)


def test_sil_passed_with_its_report(demo):
    out, _ = demo
    summary = json.loads((out / "sil" / "summary.json").read_text())
    assert summary["passed"] is True and summary["max_rel_error"] <= 1e-12


def test_hil_reports_its_statistics(demo):
    out, _ = demo
    rec = step(out, "hil")
    lock = json.loads((out / rec["artefacts"]["lockstep summary (JSON)"]).read_text())
    rt = json.loads((out / rec["artefacts"]["realtime summary (JSON)"]).read_text())
    assert lock["sil"]["passed"] and lock["completed"]
    assert rt["completed"] and rt["samples"] > 0
    wake = rt["timing"]["target"]["wake_latency_us"]
    assert wake["count"] > 0 and wake["p50"] is not None and wake["max"] >= wake["p99"]
    assert rt["frames"]["end_to_end_latency_us"]["count"] > 0


def test_gamma_plot_exists(demo):
    out, _ = demo
    rec = step(out, "gamma")
    png = out / rec["artefacts"]["Gamma region plot"]
    assert png.stat().st_size > 10_000
    assert rec["summary"]["verdict"].startswith("Gamma-stable")


def test_report_references_only_files_that_exist(demo):
    out, _ = demo
    html = (out / "index.html").read_text()
    refs = re.findall(r'(?:src|href)="([^"#]+)"', html)
    assert len(refs) >= 10
    for ref in refs:
        assert (out / ref).is_file(), ref


def test_report_renders_in_headless_chromium_with_every_image_loaded(demo):
    out, _ = demo
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if chromium is None:
        pytest.fail("chromium is not installed (.ci/setup installs Debian's chromium)")
    probe = out / "_render_check.html"
    probe.write_text(
        (out / "index.html")
        .read_text()
        .replace(
            "</body>",
            "<script>window.addEventListener('load', () => { const im = [...document.images];"
            " document.body.dataset.images = im.length;"
            " document.body.dataset.broken = im.filter(i => !i.complete || i.naturalWidth === 0)"
            ".map(i => i.getAttribute('src')).join('|'); });</script></body>",
        )
    )
    with tempfile.TemporaryDirectory() as profile:
        proc = subprocess.run(
            [
                chromium,
                "--headless",
                "--no-sandbox",
                "--disable-gpu",
                "--disable-quic",
                "--no-first-run",
                "--disable-background-networking",
                "--disable-component-update",
                "--disable-sync",
                f"--user-data-dir={profile}",
                "--virtual-time-budget=10000",
                "--dump-dom",
                probe.as_uri(),
            ],
            capture_output=True,
            text=True,
            timeout=120,
        )
    probe.unlink()
    m = re.search(r'<body data-images="(\d+)" data-broken="([^"]*)"', proc.stdout)
    assert m, proc.stdout[:500] + proc.stderr[-500:]
    assert int(m.group(1)) >= 6
    assert m.group(2) == "", f"images that did not load: {m.group(2)}"
