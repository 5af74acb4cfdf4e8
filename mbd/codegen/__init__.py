"""Code generation: System to C99 (CasADi kernels plus Jinja2 templates) and FMUs.

Public API (each name is imported on first use):

- the controller tree (:mod:`mbd.codegen.controller`): :func:`generate` writes
  ``<model>.h/.c``, the kernels, a Makefile, CMake files and the context JSON into one
  directory and returns a :class:`GeneratedCode`; :func:`input_hash` is the hash that
  lets an up-to-date tree be skipped;
- the numeric kernels (:mod:`mbd.codegen.kernels`): :func:`generate_kernels`, the one
  driver of CasADi's code generator, returning :class:`KernelSource`;
- building (:mod:`mbd.codegen.build`): :func:`build_shared` (``lib<model>.so``) and
  :func:`compile_objects`, through :mod:`mbd.codegen.toolchain` with its flags
  :data:`STRICT_CFLAGS` (``$CC``, ``$CFLAGS``, ``$LDFLAGS`` honoured);
- running it from Python (:mod:`mbd.codegen.binding`): :class:`CompiledController`, one
  instance of the generated C API through ctypes; :func:`load_library` loads a built
  library through a copy named by its content (a rebuilt one is never the stale one);
- the compiled engine (:mod:`mbd.codegen.compiled_loop`): :func:`simulate_compiled`, MIL
  with the model's own functions generated to C and looped in C; :class:`LoopEngine`, the
  C loop that the compiled SIL loop and the HIL plant run on; :func:`mil_engine`, one per
  model and step in a process; :func:`compiled_engine_refusal`, why a model cannot run on it;
  :func:`recorded_units`, the units of the signals a run records; a model with events runs
  on :mod:`mbd.codegen.event_loop` (events located inside the RK4 step);
- errors (:mod:`mbd.codegen.errors`): :class:`CodegenError` and its children
  :class:`BuildError` (and its :class:`CompileError`), :class:`NoSuchPartition`,
  :class:`NotACIdentifier`.

FMU export is :mod:`mbd.codegen.fmu`.  See :mod:`mbd.codegen.controller` for the
generated tree and its C API.

Example
-------
Generate, compile (with ``$CC``, ``cc`` by default; about a second) and step a
controller:

>>> import tempfile
>>> from mbd.catalog import load
>>> from mbd.codegen import CompiledController, build_shared, generate
>>> loop = load("dc_motor_speed_pi")
>>> with tempfile.TemporaryDirectory() as out:
...     gen = generate(loop, out)
...     ctrl = CompiledController(gen, build_shared(gen))
>>> ctrl.names("input"), ctrl.names("output")
(['w_ref', 'plant_w'], ['pi_u'])
>>> ctrl.output([10.0, 0.0])      # u = k e + x_i with k = 0.8 and x_i = 0 at start
array([8.])
"""

from mbd._lazy import lazy_exports

__all__, __getattr__, __dir__ = lazy_exports(
    __name__,
    {
        "mbd.codegen.controller": ["GeneratedCode", "generate", "input_hash"],
        "mbd.codegen.kernels": ["KernelSource", "generate_kernels"],
        "mbd.codegen.build": ["build_shared", "compile_objects"],
        "mbd.codegen.toolchain": ["STRICT_CFLAGS"],
        "mbd.codegen.binding": ["CompiledController", "load_library"],
        "mbd.codegen.compiled_loop": [
            "LoopEngine",
            "compiled_engine_refusal",
            "mil_engine",
            "recorded_units",
            "simulate_compiled",
        ],
        "mbd.codegen.errors": [
            "BuildError",
            "CodegenError",
            "CompileError",
            "NoSuchPartition",
            "NotACIdentifier",
        ],
    },
)
