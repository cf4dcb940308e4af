"""docs/design.md holds together: its test citations name tests that exist, its links and the
project's citations of it ("design §5.5", "design E8", ``docs/design.md#s5-5``) name sections,
subsections and errata it has, and the source files it names exist."""

from __future__ import annotations

import ast
import re
from functools import cache
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
DESIGN = ROOT / "docs" / "design.md"
CITING = ("src", "tests", "benchmarks", "examples")
"""Folders whose files cite the design document (besides README.md)."""


def design_text() -> str:
    return DESIGN.read_text(encoding="utf-8")


def anchors(text: str) -> set[str]:
    """The ``<a id="...">`` anchors of the document."""
    return set(re.findall(r'<a id="([\w-]+)"></a>', text))


def anchor_of(citation: str) -> str:
    """The anchor a citation such as "§5", "§5.5" or "E8" points at: s5, s5-5, e8."""
    if citation.startswith("E"):
        return "e" + citation[1:]
    return "s" + citation.lstrip("§").replace(".", "-")


def test_citation_to_anchor():
    assert [anchor_of(c) for c in ("§5", "§5.5", "§11.3", "E8", "E13")] == [
        "s5",
        "s5-5",
        "s11-3",
        "e8",
        "e13",
    ]


def cited_tests(text: str) -> list[tuple[str, str, int]]:
    """(path, test name, line) of every ``path::name`` citation; a bare ``::name`` belongs to the
    last path cited before it."""
    found, current = [], None
    for m in re.finditer(r"`(tests/[\w/]+\.py)?(?:::(\w+))?`", text):
        path, name = m.group(1), m.group(2)
        if path:
            current = path
        if name and current:
            found.append((current, name, text.count("\n", 0, m.start()) + 1))
    return found


@cache
def defined_names(path: str) -> frozenset[str]:
    tree = ast.parse((ROOT / path).read_text(encoding="utf-8"))
    return frozenset(
        n.name for n in ast.walk(tree) if isinstance(n, ast.FunctionDef | ast.ClassDef)
    )


def test_cited_tests_exist():
    citations = cited_tests(design_text())
    assert len(citations) > 100, "the citation pattern no longer matches the document"
    missing = [
        f"line {line}: {path}::{name}"
        for path, name, line in citations
        if not (ROOT / path).is_file() or name not in defined_names(path)
    ]
    assert not missing, "cited tests that do not exist:\n" + "\n".join(missing)


def test_internal_links_resolve():
    text = design_text()
    known = anchors(text)
    assert {"s1", "s14", "s5-5", "e1", "e13", "errata"} <= known
    broken = sorted(set(re.findall(r"\]\(#([\w-]+)\)", text)) - known)
    assert not broken, f"links to missing anchors: {broken}"


def test_named_source_files_exist():
    paths = set(re.findall(r"`((?:src|tests|benchmarks|examples|docs)/[\w./-]+)`", design_text()))
    missing = sorted(p for p in paths if not (ROOT / p.rstrip("/")).exists())
    assert not missing, f"paths named by the document that do not exist: {missing}"


def citing_files() -> list[Path]:
    files = [ROOT / "README.md"]
    for folder in CITING:
        files += sorted(p for p in (ROOT / folder).rglob("*") if p.suffix in (".py", ".md"))
    return [p for p in files if p.is_file()]


_CITATION = re.compile(
    r"\bdesign ((?:§\d+(?:\.\d+)?|E\d+)(?:(?:, | and |–|-)(?:§\d+(?:\.\d+)?|E\d+))*)"
)
_LINK = re.compile(r"docs/design\.md#([\w-]+)")


def citations_in(text: str) -> list[str]:
    """Every section, subsection and erratum that ``text`` cites as "design ..." or links."""
    found = []
    for m in _CITATION.finditer(text):
        found += re.findall(r"§\d+(?:\.\d+)?|E\d+", m.group(1))
    return [anchor_of(c) for c in found] + _LINK.findall(text)


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("see design §5.5 and design E8", ["s5-5", "e8"]),
        ("(design §1-§2)", ["s1", "s2"]),
        ("[design §5.5](docs/design.md#s5-5)", ["s5-5", "s5-5"]),
        ("the design of the loop", []),
    ],
)
def test_citations_are_found(text, expected):
    assert citations_in(text) == expected


def test_project_citations_resolve():
    known = anchors(design_text())
    broken = []
    for path in citing_files():
        if path == DESIGN:
            continue
        text = path.read_text(encoding="utf-8", errors="replace")
        broken += [f"{path.relative_to(ROOT)}: {a}" for a in citations_in(text) if a not in known]
    assert not broken, "citations of sections the design document lacks:\n" + "\n".join(broken)


def test_report_md_links_the_design_document_from_where_it_is_written(tmp_path):
    from quadfield.paper import DESIGN_DOC, design_link

    for out in (ROOT / "out" / "paper", tmp_path / "deep" / "folder"):
        link = design_link(out)
        assert (out / link).resolve() == DESIGN.resolve()
    assert design_link(None) == DESIGN_DOC
