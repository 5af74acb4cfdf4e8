"""The documentation stands alone and its examples run.

- nothing in the repository points at material outside it (the course notes the project
  grew from, or a folder of such material beside the clone);
- every ``docs/THEORY.md §N`` cited anywhere names a section that exists, and every
  source cited in THEORY.md is in its reference list (and every listed one is cited);
- the docstring examples of ``mbd/`` are part of the test run (``--doctest-modules``).
"""

import re
import sys
from pathlib import Path

import pytest

if sys.version_info >= (3, 11):
    import tomllib
else:
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[1]
THEORY = ROOT / "docs" / "THEORY.md"
# "" for scripts without a suffix (.ci/run, tools/vcan-vm/setup)
TEXT_SUFFIXES = {".py", ".md", ".toml", ".arps", ".j2", ".c", ".h", ".txt", ".sh", ".json", ""}


def repository_text_files() -> list[Path]:
    files = [ROOT / "README.md", ROOT / "pyproject.toml"]
    for folder in ("mbd", "tests", "docs", "bench", "tools", ".ci"):
        files += [
            p
            for p in sorted((ROOT / folder).rglob("*"))
            if p.is_file() and p.suffix in TEXT_SUFFIXES and "__pycache__" not in p.parts
        ]
    return files


def _ci_msl_archives(path: Path, line: str) -> bool:
    """The one line of .ci/run that names where CI finds the MSL archives: no package
    registry serves the MSL, so CI unpacks the copy beside the clone (issue 18)."""
    return path == ROOT / ".ci" / "run" and line.startswith("msl_archives=${MBD_MSL_ARCHIVES:-")


def test_nothing_points_outside_the_repository():
    needles = ["SEED" + "-NOTES", "shared" + "/"]  # split, so this file does not match
    found = [
        f"{path.relative_to(ROOT)}:{number}: {line.strip()}"
        for path in repository_text_files()
        for number, line in enumerate(path.read_text(errors="replace").splitlines(), 1)
        if any(n in line for n in needles) and not _ci_msl_archives(path, line)
    ]
    assert not found, "references to material outside the repository:\n" + "\n".join(found)


def theory_sections() -> set[str]:
    return set(re.findall(r"^#{2,3} (\d+(?:\.\d+)?)\.? ", THEORY.read_text(), flags=re.M))


def prose(markdown: str) -> str:
    """The text without code blocks (indented four spaces or more) and code spans."""
    text = "\n".join(line for line in markdown.splitlines() if not line.startswith("    "))
    return re.sub(r"`[^`]*`", "", text)


SECTIONS = r"§\d+(?:\.\d+)?(?:[-–]\d+(?:\.\d+)?)?"


def section_numbers(citation: str) -> list[str]:
    """``§7.3``, ``§11.1-11.2``, ``§14-17`` and ``§1.1, §1.6`` give every number named."""
    return re.findall(r"\d+(?:\.\d+)?", citation)


def test_every_theory_citation_names_an_existing_section():
    sections = theory_sections()
    assert {"1", "5.1", "13.8", "19"} <= sections  # the parse itself works
    theory = THEORY.read_text()
    cited: list[tuple[str, str]] = []
    for path in repository_text_files():
        text = path.read_text(errors="replace")
        if path == THEORY:  # its own cross-references, outside the sources' brackets
            text = re.sub(r"\[[^\]]*\]", "", prose(text))
            cited += [(path.name, c) for c in re.findall(SECTIONS, text)]
        else:  # "THEORY.md §1.1, §1.6"; a "§" after another source's name is that source's
            for group in re.findall(rf"THEORY\.md ((?:{SECTIONS}(?:, )?)+)", text):
                cited += [(str(path.relative_to(ROOT)), c) for c in re.findall(SECTIONS, group)]
            for equation in re.findall(r"THEORY\.md eq\. (\d+\.\d+[a-z]?)", text):
                if f"({equation})" not in theory:
                    cited.append((str(path.relative_to(ROOT)), f"eq. {equation}"))
    assert len(cited) > 50  # the repository does cite it
    broken = [
        f"{where}: {c}"
        for where, c in cited
        if c.startswith("eq.") or not set(section_numbers(c)) <= sections
    ]
    assert not broken, "citations of missing THEORY.md sections:\n" + "\n".join(broken)


def test_every_cited_source_is_listed_and_every_listed_source_cited():
    body, references = THEORY.read_text().split("\n## 19. References\n")
    keys = re.findall(r"^- \*\*\[([^\]]+)\]\*\*", references, flags=re.M)
    assert len(keys) > 50 and len(set(keys)) == len(keys)
    body = re.sub(r"\[[^\]]*\]\(#[^)]*\)", "", prose(body))  # and the contents' links
    cited = [
        " ".join(c.split()) for group in re.findall(r"\[([^\]]+)\]", body) for c in group.split(";")
    ]
    unknown = [c for c in cited if not any(c == k or c.startswith(k + ",") for k in keys)]
    assert not unknown, f"cited but not in the reference list: {unknown}"
    uncited = [k for k in keys if not any(c == k or c.startswith(k + ",") for c in cited)]
    assert not uncited, f"listed but never cited: {uncited}"


def test_the_docstring_examples_run_with_the_tests():
    options = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["pytest"]
    assert "--doctest-modules" in options["ini_options"]["addopts"].split()
    assert "mbd" in options["ini_options"]["testpaths"]


@pytest.mark.parametrize("section", ["2.3", "8.1", "13.6", "17"])
def test_theory_sections_cite_published_sources(section):
    """Spot checks that sections carry their sources, not only formulas."""
    text = THEORY.read_text()
    start = re.search(rf"^#{{2,3}} {re.escape(section)}\.? .*$", text, flags=re.M).end()
    end = start + re.search(r"^#{2,3} \d", text[start:], flags=re.M).start()
    assert re.search(r"\[[A-Z][^\]]* (19|20)\d\d", text[start:end])
