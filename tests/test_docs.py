"""docs/design.md is the project's own design reference: every citation of it resolves, and nothing
cites a document outside the repository or an issue number.

The files are scanned when the test runs, so code written after this test is checked too.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
DESIGN = ROOT / "docs" / "design.md"

#: Where code and prose cite docs/design.md.
CITING = ("planner", "app", "tests", "bench", "README.md")
#: Never scanned: version control, environments, generated and cached files.
SKIP_DIRS = {".git", ".venv", "venv", "__pycache__", ".pytest_cache", ".hypothesis", "node_modules", "build", "dist"}
TEXT_SUFFIXES = {".py", ".md", ".txt", ".json", ".toml", ".cfg", ".ini", ".yml", ".yaml", ".html", ".js",
                 ".css", ".csv", ".svg", ".fold", ".sh", ""}

#: A citation: "docs/design.md §3.2" optionally with paragraphs "(a), (d)", followed by more
#: sections: ", §4", "; §3.6", "–3.7", " and §5".
_SEC = r"\d+(?:\.\d+)?"
_PARAS = r"(?:\s*\([a-z]\)(?:\s*(?:,|–|-|and)\s*\([a-z]\))*)?"
CITATION = re.compile(
    r"docs/design\.md\s+§\s*(" + _SEC + ")" + _PARAS
    + r"((?:(?:\s*(?:,|;|\band\b|\bor\b)\s*§\s*|\s*[–-]\s*§?\s*)" + _SEC + _PARAS + ")*)"
)
MORE = re.compile(r"§?\s*(" + _SEC + ")")
HEADING = re.compile(r"^#{2,3}\s+(\d+(?:\.\d+)?)\.?\s", re.M)

# Built from pieces so that this file does not match its own checks.
OUTSIDE = ("../" + "shared", "DESIGN" + ".md", "DESIGN" + " §")
ISSUE = re.compile(r"\b" + "issue" + r"s?\s*#?\s*\d+", re.I)


def _files(*roots: str):
    for name in roots:
        p = ROOT / name
        if p.is_file():
            yield p
        elif p.is_dir():
            for f in sorted(p.rglob("*")):
                rel = f.relative_to(ROOT).parts
                if any(part in SKIP_DIRS or part.endswith(".egg-info") for part in rel):
                    continue
                if f.is_file() and f.suffix.lower() in TEXT_SUFFIXES:
                    yield f


def _text(path: Path) -> str | None:
    try:
        data = path.read_bytes()
    except OSError:  # removed or renamed by someone meanwhile
        return None
    if b"\0" in data[:4096]:
        return None
    return data.decode("utf-8", errors="replace")


def _all_repo_files():
    return _files(*sorted(p.name for p in ROOT.iterdir() if p.name not in SKIP_DIRS))


def headings() -> set[str]:
    return set(HEADING.findall(DESIGN.read_text(encoding="utf-8")))


def citations(text: str) -> list[str]:
    return [n for _, n in _citations(text)]


def _citations(text: str) -> list[tuple[int, str]]:
    """(offset, section) of every section cited, also where a citation runs over a line break."""
    out = []
    for m in CITATION.finditer(text):
        out.append((m.start(), m.group(1)))
        out.extend((m.start(), n) for n in MORE.findall(m.group(2)))
    return out


def test_design_document_has_the_cited_numbering():
    h = headings()
    for n in ("1", "2", "3", "4", "5", "6") + tuple(f"3.{k}" for k in range(1, 11)):
        assert n in h, f"docs/design.md lacks the heading numbered {n}"
    text = DESIGN.read_text(encoding="utf-8")
    for label in ("(a)", "(b)", "(c)", "(d)"):
        assert re.search(r"^" + re.escape(label) + r" ", text, re.M), f"§3.2 lacks paragraph {label}"


def test_citation_parser():
    assert citations("see docs/design.md §2, §3.2 (a); §3.6–3.7 and §5.") == ["2", "3.2", "3.6", "3.7", "5"]
    assert citations("paper §4 and docs/design.md §1") == ["1"]
    assert citations("docs/design.md §3.2 (c), (d)") == ["3.2"]
    assert citations("docs/design.md §2, 4 × 4 tray") == ["2"]
    assert citations("as docs/design.md\n    §3.10 says") == ["3.10"]


def test_every_citation_resolves_to_a_heading():
    h = headings()
    bad, count = [], 0
    for f in _files(*CITING):
        text = _text(f)
        if text is None:
            continue
        for offset, n in _citations(text):
            count += 1
            if n not in h:
                lineno = text.count("\n", 0, offset) + 1
                bad.append(f"{f.relative_to(ROOT)}:{lineno}: docs/design.md §{n}")
    assert count > 20, "expected the code to cite docs/design.md"
    assert not bad, "citations without a heading in docs/design.md:\n" + "\n".join(bad)


@pytest.mark.parametrize("what", ["outside document", "issue number"])
def test_no_citation_outside_the_repository(what):
    me = Path(__file__).resolve()
    bad = []
    for f in _all_repo_files():
        if f.resolve() == me:
            continue
        text = _text(f)
        if text is None:
            continue
        for lineno, line in enumerate(text.splitlines(), 1):
            if what == "outside document":
                hit = next((s for s in OUTSIDE if s in line), None)
            else:
                m = ISSUE.search(line)
                hit = m.group(0) if m else None
            if hit:
                bad.append(f"{f.relative_to(ROOT)}:{lineno}: {hit!r}")
    assert not bad, f"the project must stand on its own ({what}):\n" + "\n".join(bad)
