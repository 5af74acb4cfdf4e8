"""The toolchain every stage builds generated code with: render, compile, C literals.

- :func:`render` (:mod:`~mbd.codegen.toolchain.templates`): one strict Jinja
  environment, templates named ``<name>.in.<suffix>``, the context dumped as JSON beside
  every output, HTML escaped in HTML templates only.
- :func:`compile` (:mod:`~mbd.codegen.toolchain.compiler`, the only module of mbd that
  starts a C compiler): one flag set per :class:`Kind`, ``$CC``/``$CFLAGS``/``$LDFLAGS``
  honoured the same way everywhere, a content-hash cache
  (:mod:`~mbd.codegen.toolchain.cache`), failures as
  :class:`~mbd.codegen.errors.CompileError` with the command and the first lines.
- :func:`c_string`, :func:`c_double` (:mod:`~mbd.codegen.toolchain.c_literals`): the
  literals every generator writes, as Jinja filters of the same names.

>>> from mbd.codegen import toolchain
>>> toolchain.command(["pid.c"], "libpid.so", kind="shared", cc="cc")[:8]  # then $CFLAGS
['cc', '-std=c99', '-Wall', '-Wextra', '-Werror', '-pedantic', '-fPIC', '-O2']
>>> print(toolchain.c_string("??="), toolchain.c_double(0.1))
"?\\?=" 0.1
"""

from mbd.codegen.errors import CLiteralError, CompileError
from mbd.codegen.toolchain.c_literals import c_comment, c_double, c_prototype, c_string
from mbd.codegen.toolchain.compiler import (
    FUZZER_CC,
    FUZZER_CFLAGS,
    SANITIZE_CFLAGS,
    STRICT_CFLAGS,
    Kind,
    command,
    compile,
    compiler,
)
from mbd.codegen.toolchain.templates import dump_context, render, render_text, write_atomic

__all__ = [
    "FUZZER_CC",
    "FUZZER_CFLAGS",
    "SANITIZE_CFLAGS",
    "STRICT_CFLAGS",
    "CLiteralError",
    "CompileError",
    "Kind",
    "c_comment",
    "c_double",
    "c_prototype",
    "c_string",
    "command",
    "compile",
    "dump_context",
    "compiler",
    "render",
    "render_text",
    "write_atomic",
]
