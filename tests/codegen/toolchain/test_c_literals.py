"""C literals from Python values, read back from compiled code: every string byte for byte
and every double bit for bit, as gcc and clang (with trigraphs on: -std=c99) parse them."""

from __future__ import annotations

import ctypes
import math
import random
import shutil
import struct
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mbd.codegen import toolchain
from mbd.codegen.errors import CLiteralError
from mbd.codegen.toolchain.c_literals import c_member_comment

COMPILERS = [cc for cc in ("gcc", "clang") if shutil.which(cc)]

TRICKY_STRINGS = [
    "",
    "plain",
    *(f"??{c}" for c in "=/'()!<>-"),  # the nine trigraphs of C99 5.2.1.1
    "???=",
    "a??",
    "??",
    "?",
    '"quoted"',
    "back\\slash",
    "\\",
    "trailing\\",
    "?\\?",
    "*/ /* // ",
    "%s %d %%",
    "µ°€ü ñ 中文",
    "\U0001f600 beyond the BMP",
    "tab\tnew\nline\rcr",
    "\x01\x7f\x1b control",
    "\x017 an octal escape followed by a digit",
    "\u00e9 then 0",
]

TRICKY_DOUBLES = [
    0.0,
    -0.0,
    0.1,
    1 / 3,
    math.pi,
    5e-324,  # the smallest subnormal
    -5e-324,
    2.2250738585072014e-308,  # the smallest normal
    2.225073858507201e-308,  # the largest subnormal
    1.7976931348623157e308,  # the largest finite
    -1.7976931348623157e308,
    1e22,
    1e23,  # not exact in binary: rounds to the nearer of its neighbours
    9007199254740993,  # 2**53 + 1: an integer that a double cannot hold
    0.30000000000000004,
    123456789.0,
    2.0**-1074 * 3,
]


def _random_doubles(n: int, seed: int) -> list[float]:
    rng = random.Random(seed)
    out = []
    while len(out) < n:
        (x,) = struct.unpack("<d", rng.getrandbits(64).to_bytes(8, "little"))
        if math.isfinite(x):
            out.append(x)
    return out


def _compile_tables(tmp_path: Path, strings: list[str], doubles: list[float], cc: str):
    """Compile the tables through the toolchain's filters and load them."""
    template = toolchain.templates.environment().from_string(
        "const char *const mbd_strings[] = {\n"
        "{% for s in strings %}    {{ s | c_string }},\n{% endfor %}    0\n};\n"
        "const double mbd_doubles[] = {\n"
        "{% for x in doubles %}    {{ x | c_double }},\n{% endfor %}    0.0\n};\n"
    )
    src = tmp_path / "tables.c"
    src.write_text(template.render(strings=strings, doubles=doubles), encoding="utf-8")
    lib = toolchain.compile([src], tmp_path / f"libtables_{cc}.so", kind="shared", cc=cc)
    dll = ctypes.CDLL(str(lib))
    got_s = (ctypes.c_char_p * (len(strings) + 1)).in_dll(dll, "mbd_strings")
    got_d = (ctypes.c_double * (len(doubles) + 1)).in_dll(dll, "mbd_doubles")
    return [got_s[i] for i in range(len(strings))], list(got_d)[: len(doubles)]


@pytest.mark.parametrize("cc", COMPILERS)
def test_strings_and_doubles_read_back_exactly(tmp_path, cc):
    doubles = [float(x) for x in TRICKY_DOUBLES] + _random_doubles(2000, seed=16)
    strings, values = _compile_tables(tmp_path, TRICKY_STRINGS, doubles, cc)
    assert strings == [s.encode("utf-8") for s in TRICKY_STRINGS]
    assert [struct.pack("<d", v) for v in values] == [struct.pack("<d", x) for x in doubles]


@settings(max_examples=5, deadline=None)
@given(
    st.lists(
        st.text(st.characters(blacklist_categories=("Cs",), blacklist_characters="\0")),
        min_size=20,
        max_size=60,
    )
)
def test_any_text_reads_back_exactly(tmp_path_factory, texts):
    tmp = tmp_path_factory.mktemp("text")
    strings, _ = _compile_tables(tmp, texts, [], "cc")
    assert strings == [t.encode("utf-8") for t in texts]


def test_the_compiler_applies_trigraphs_so_the_escaping_matters(tmp_path):
    # Without c_string's escaping, "??=" is the one character '#' to a C99 compiler (and
    # the strict flags refuse it outright, -Wtrigraphs being an error).
    src = tmp_path / "raw.c"
    src.write_text('const char *const raw = "??=";\n')
    with pytest.raises(toolchain.CompileError, match="trigraph"):
        toolchain.compile([src], tmp_path / "raw.o", kind="object")
    lib = toolchain.compile(
        [src], tmp_path / "libraw.so", kind="shared", flags=("-O2", "-Wno-trigraphs")
    )
    assert ctypes.c_char_p.in_dll(ctypes.CDLL(str(lib)), "raw").value == b"#"
    assert "??" not in toolchain.c_string("??=")


@pytest.mark.parametrize("value", [math.inf, -math.inf, math.nan, "1.0", True, None, 10**400, 1j])
def test_values_without_a_double_literal_are_refused(value):
    with pytest.raises(CLiteralError):
        toolchain.c_double(value)


@pytest.mark.parametrize("text", ["a\0b", "\ud800 lone surrogate", 3, None, b"bytes"])
def test_text_without_a_string_literal_is_refused(text):
    with pytest.raises(CLiteralError):
        toolchain.c_string(text)


def test_comments_cannot_end_early_or_continue_a_line():
    text = toolchain.c_comment("a */ b /* c ??/\nd \x01")
    assert "*/" not in text and "/*" not in text and "??" not in text
    assert "\n" not in text and "\x01" not in text
    assert c_member_comment({"unit": "m */", "description": "x", "min": 0.0}) == (
        " /* [m * /] x; range [0, inf] */"
    )


def test_prototypes_break_one_parameter_per_line_when_long():
    short = toolchain.c_prototype("int f", ["int a", "int b"], "")
    assert short == "int f(int a, int b)"
    args = [f"const double *argument_{i}" for i in range(5)]
    long = toolchain.c_prototype("void a_rather_long_function_name", args)
    assert long.splitlines() == [
        "void a_rather_long_function_name(",
        *(f"    {a}," for a in args[:-1]),
        f"    {args[-1]});",
    ]
