"""Quality gates on generated controller code: strict compilers, cppcheck, sanitizers,
no allocation or printing reachable from the step function, and the build files."""

from __future__ import annotations

import re
import shutil
import subprocess

import numpy as np
import pytest
from codegen_systems import pid_controller

from mbd.codegen import STRICT_CFLAGS, GeneratedCode, compile_objects, generate, toolchain
from mbd.simulation import ModelController

COMPILERS = [cc for cc in ("gcc", "clang") if shutil.which(cc)]

# Everything generated code may need from the C library: libm and two memory primitives.
_LIBM = (  # noqa: SIM905 (a word list reads best as text)
    "sin cos tan asin acos atan atan2 sinh cosh tanh asinh acosh atanh exp expm1 log log1p "
    "log10 log2 pow sqrt cbrt fabs floor ceil fmod fmin fmax erf erfc tgamma lgamma round "
    "trunc hypot copysign remainder"
).split()
# (gcc merges sin and cos of one argument into GNU libm's sincos)
ALLOWED_LIBC = {*_LIBM, "sincos", *(f + "f" for f in [*_LIBM, "sincos"]), "memset", "memcpy"}
FORBIDDEN = {"malloc", "calloc", "realloc", "free", "printf", "fprintf", "puts", "putchar"}
FORBIDDEN |= {"fputs", "fwrite", "sprintf", "snprintf", "vprintf", "write", "abort", "exit"}


@pytest.fixture
def generated(controller_system, tmp_path) -> GeneratedCode:
    return generate(controller_system, tmp_path / "src")


@pytest.mark.parametrize("cc", COMPILERS)
@pytest.mark.parametrize("real", ["double", "float"])
def test_builds_with_strict_c99_flags(controller_system, cc, real, tmp_path):
    gen = generate(controller_system, tmp_path / "src", real=real)
    objs = compile_objects(gen, tmp_path / "obj", cc=cc, cflags=("-O2",))
    assert all(o.stat().st_size > 0 for o in objs)
    # the override of a double tree from the command line builds as well
    if real == "double":
        compile_objects(gen, tmp_path / "objf", cc=cc, cflags=("-O2", "-Dcasadi_real=float"))


@pytest.mark.skipif(shutil.which("cppcheck") is None, reason="needs cppcheck (Debian package)")
def test_cppcheck_reports_nothing(generated):
    # unusedFunction is suppressed because this is a library: its entry points (and
    # CasADi's introspection functions in the kernels) are called by the user's program,
    # which cppcheck does not see.  Nothing else is suppressed.
    cmd = [
        "cppcheck",
        "--enable=all",
        "--inconclusive",
        "--std=c99",
        "--quiet",
        "--error-exitcode=1",
        "--suppress=missingIncludeSystem",
        "--suppress=unusedFunction",
        f"-I{generated.outdir}",
        *map(str, generated.sources),
    ]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    assert proc.returncode == 0 and proc.stderr.strip() == "", proc.stderr


def _undefined(obj) -> set[str]:
    out = subprocess.run(["nm", "-u", str(obj)], capture_output=True, text=True, check=True)
    return {line.split()[-1] for line in out.stdout.splitlines() if line.strip()}


def _defined(obj) -> set[str]:
    out = subprocess.run(["nm", "--defined-only", str(obj)], capture_output=True, text=True)
    return {line.split()[-1] for line in out.stdout.splitlines() if line.strip()}


def _relocations(obj, section: str) -> set[str]:
    out = subprocess.run(
        ["objdump", "-r", "-j", section, str(obj)], capture_output=True, text=True, check=True
    )
    syms = set()
    for line in out.stdout.splitlines():
        m = re.match(r"^[0-9a-f]+\s+\S+\s+([A-Za-z_][\w.]*)", line)
        if m:
            syms.add(m.group(1))
    return syms


@pytest.mark.skipif(shutil.which("objdump") is None, reason="needs binutils")
def test_nothing_reachable_from_step_allocates_or_prints(generated, tmp_path):
    name = generated.name
    api, kern = compile_objects(generated, tmp_path, cflags=("-O2", "-ffunction-sections"))
    kern_defined = _defined(kern)
    # The kernels need only libm; the API file needs its kernels and memset (in init).
    assert _undefined(kern) <= ALLOWED_LIBC, _undefined(kern) - ALLOWED_LIBC
    assert _undefined(api) <= kern_defined | ALLOWED_LIBC
    assert not (_undefined(api) | _undefined(kern)) & FORBIDDEN
    # The step function itself calls only its kernel.
    calls = _relocations(api, f".text.{name}_step")
    assert calls == {f"{name}_GF"}, calls


def _driver(gen: GeneratedCode, steps: int) -> str:
    """A C test driver: heap instance of exactly instance_size() bytes, a deterministic
    input sequence, outputs printed with full precision, API edge cases checked."""
    ctx, m = gen.context, gen.name
    set_u = "\n".join(
        f"        u.{s['name']} = 2.5 * sin(0.37 * k + {i}.0);" for i, s in enumerate(ctx["inputs"])
    )
    put_y = "\n".join(f'        printf(" %.17g", y.{s["name"]});' for s in ctx["outputs"])
    n_params = ctx["n"]["params"]
    return f"""\
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include "{m}.h"

static int count(const char *const *names)
{{
    int n = 0;
    while (names[n]) ++n;
    return n;
}}

int main(void)
{{
    {m}_t *m = malloc({m}_instance_size());
    {m}_t copy;
    {m}_inputs_t u;
    {m}_outputs_t y;
    int k, bad = 0;
    double value;
    if (!m) return 2;
    {m}_init(m);
    bad |= {m}_set_param(m, -1, 1.0) != -1;
    bad |= {m}_set_param(m, {n_params}, 1.0) != -1;
    bad |= {n_params} > 0 && {m}_set_param(m, 0, NAN) != -2;
    value = -7.0;
    bad |= {m}_get_param(m, -1, &value) != -1 || value != -7.0;
    bad |= {m}_get_param(m, {n_params}, &value) != -1 || value != -7.0;
    for (k = 0; k < {n_params}; ++k) {{
        bad |= {m}_set_param(m, k, 0.25 * k) != 0;
        bad |= {m}_get_param(m, k, &value) != 0 || value != 0.25 * k;
    }}
    {m}_init(m);
    bad |= count({m}_input_names) != {ctx["n"]["inputs"]};
    bad |= count({m}_output_names) != {ctx["n"]["outputs"]};
    bad |= count({m}_state_names) != {ctx["n"]["states"]};
    bad |= count({m}_param_names) != {n_params};
    for (k = 0; k < {steps}; ++k) {{
{set_u or "        (void)k;"}
        {m}_step(m, &u, &y);
{put_y}
        printf("\\n");
    }}
    copy = *m; /* an instance is plain data: a copy steps like the original */
    {m}_step(&copy, &u, &y);
    {m}_safe_outputs(&y);
    {m}_terminate(&copy);
    {m}_terminate(m);
    free(m);
    return bad;
}}
"""


@pytest.mark.parametrize("cc", COMPILERS)
def test_sanitized_driver_runs_clean_and_matches_the_model(controller_system, cc, tmp_path):
    gen = generate(controller_system, tmp_path / "src")
    steps = 300
    driver = tmp_path / "driver.c"
    driver.write_text(_driver(gen, steps))
    exe = toolchain.compile(
        [driver, *gen.sources],
        tmp_path / "driver",
        kind="executable",
        flags=[*toolchain.SANITIZE_CFLAGS, "-O1"],
        include_dirs=[gen.outdir],
        cc=cc,
    )
    proc = subprocess.run([str(exe)], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == ""
    got = np.array([[float(v) for v in line.split()] for line in proc.stdout.splitlines()])
    # the same input sequence through the model's own F and G
    disc = controller_system.discrete
    ref = ModelController(disc)
    ref.reset(disc.x0, controller_system.p0)
    want = []
    for k in range(steps):
        u = 2.5 * np.sin(0.37 * k + np.arange(len(disc.inputs)))
        want.append(ref.step(u)[1])
    np.testing.assert_allclose(got.reshape(steps, -1), np.array(want), rtol=1e-12, atol=1e-12)


def _run(cmd, cwd):
    proc = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return proc


@pytest.mark.skipif(shutil.which("make") is None, reason="needs make")
def test_generated_makefile_builds_both_libraries(tmp_path):
    gen = generate(pid_controller(), tmp_path)
    _run(["make", "-s", f"CFLAGS={' '.join(STRICT_CFLAGS)} -O2"], tmp_path)
    assert (tmp_path / "libpid_aw.a").is_file() and (tmp_path / "libpid_aw.so").is_file()
    assert "pid_aw_step" in _defined(tmp_path / "libpid_aw.a")
    _run(["make", "-s", "clean"], tmp_path)
    assert not (tmp_path / "libpid_aw.a").exists()
    assert gen.files["makefile"].is_file()


@pytest.mark.skipif(shutil.which("cmake") is None, reason="needs cmake")
def test_generated_cmake_project_builds(tmp_path):
    generate(pid_controller(), tmp_path / "src")
    flags = f"-DCMAKE_C_FLAGS={' '.join(STRICT_CFLAGS[1:])}"
    _run(["cmake", "-S", "src", "-B", "build", flags, "-DMBD_CASADI_REAL=float"], tmp_path)
    _run(["cmake", "--build", "build"], tmp_path)
    assert (tmp_path / "build" / "libpid_aw.a").is_file()


CXX = next((c for c in ("g++", "clang++") if shutil.which(c)), None)


@pytest.mark.skipif(CXX is None, reason="needs a C++ compiler")
def test_header_serves_cpp_callers(generated, tmp_path):
    name = generated.name
    objs = compile_objects(generated, tmp_path / "obj")
    src = tmp_path / "caller.cpp"
    src.write_text(
        f'#include "{name}.h"\n'
        "int main()\n{\n"
        f"    {name}_t m;\n    {name}_inputs_t u = {name}_inputs_t();\n"
        f"    {name}_outputs_t y;\n    {name}_init(&m);\n    {name}_step(&m, &u, &y);\n"
        f"    return {name}_set_param(&m, -1, 0.0) == -1 ? 0 : 1;\n}}\n"
    )
    exe = tmp_path / "caller"
    strict = ["-std=c++11", "-Wall", "-Wextra", "-Werror", "-pedantic"]
    cmd = [CXX, *strict, f"-I{generated.outdir}", str(src), *map(str, objs), "-o", str(exe)]
    subprocess.run([*cmd, "-lm"], check=True, capture_output=True)
    assert subprocess.run([str(exe)]).returncode == 0
