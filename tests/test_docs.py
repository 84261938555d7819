"""The documents a reader trusts: links and anchors resolve, every image is shown somewhere,
no process words or machine paths, and design.md's type table names the dataclasses' fields."""

from __future__ import annotations

import dataclasses
import importlib
import re
import unicodedata
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = sorted([ROOT / "README.md", *(ROOT / "docs").glob("*.md")])

LINK = re.compile(r"(?<!`)\[[^\]]*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")
HEADING = re.compile(r"^(#{1,6})\s+(.*?)\s*#*\s*$")
FENCE = re.compile(r"^\s*(```|~~~)")

#: Words about how the work was organised, which a user of the toolkit cannot act on.
PROCESS_WORDS = re.compile(
    r"\b(the issue'?s?|this issue|the lead|lent to this task|working copy|helper session|"
    r"this session|the wave)\b", re.IGNORECASE)
#: Paths of a particular machine.
MACHINE_PATHS = re.compile(r"(/work/|/root/|/home/\w+|/tmp/[\w.-]+/|C:\\\\Users)")


def _prose(path):
    """Lines of a markdown file outside fenced code blocks, with their numbers."""
    inside = False
    for i, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
        if FENCE.match(line):
            inside = not inside
            continue
        if not inside:
            yield i, line


def _slug(text):
    """GitHub's anchor for a heading: lower case, punctuation dropped, spaces to hyphens."""
    text = re.sub(r"`([^`]*)`", r"\1", text)
    text = re.sub(r"\[([^\]]*)\]\([^)]*\)", r"\1", text)
    text = unicodedata.normalize("NFC", text).strip().lower()
    text = "".join(c for c in text if c.isalnum() or c in " -_")
    return text.replace(" ", "-")


def anchors(path):
    """Every anchor a markdown file defines (headings, with GitHub's -1, -2 suffixes)."""
    seen: dict[str, int] = {}
    out = set()
    for _, line in _prose(path):
        m = HEADING.match(line)
        if m:
            s = _slug(m.group(2))
            n = seen.get(s, 0)
            out.add(s if n == 0 else f"{s}-{n}")
            seen[s] = n + 1
        out.update(re.findall(r'<a\s+(?:name|id)="([^"]+)"', line))
    return out


def links(path):
    for i, line in _prose(path):
        for target in LINK.findall(re.sub(r"`[^`]*`", "", line)):
            yield i, target


@pytest.mark.parametrize("doc", DOCS, ids=lambda p: p.name)
def test_relative_links_and_anchors_resolve(doc):
    bad = []
    for i, target in links(doc):
        if re.match(r"^[a-z][a-z+.-]*:", target):          # http:, https:, mailto:
            continue
        file, _, anchor = target.partition("#")
        dest = (doc.parent / file).resolve() if file else doc
        if not dest.exists():
            bad.append(f"{doc.name}:{i}: {target} (no such file)")
        elif anchor and dest.suffix == ".md" and anchor not in anchors(dest):
            bad.append(f"{doc.name}:{i}: {target} (no such anchor)")
    assert not bad, "\n".join(bad)


def test_every_image_is_referenced():
    text = "\n".join(p.read_text(encoding="utf-8") for p in DOCS)
    images = [p for p in (ROOT / "docs" / "img").rglob("*")
              if p.suffix.lower() in (".png", ".gif", ".jpg", ".svg", ".mp4")]
    orphans = [str(p.relative_to(ROOT / "docs")) for p in images if p.name not in text]
    assert not orphans, f"images no document shows: {orphans}"


@pytest.mark.parametrize("doc", DOCS, ids=lambda p: p.name)
def test_no_process_words_or_machine_paths(doc):
    bad = []
    for i, line in enumerate(doc.read_text(encoding="utf-8").splitlines(), 1):
        for rx in (PROCESS_WORDS, MACHINE_PATHS):
            m = rx.search(line)
            if m:
                bad.append(f"{doc.name}:{i}: {m.group(0)!r}: {line.strip()[:100]}")
    assert not bad, "\n".join(bad)


def _type_rows():
    rows, inside = [], False
    for _, line in _prose(ROOT / "docs" / "design.md"):
        if re.match(r"^\|\s*type\s*\|\s*module\s*\|\s*holds\s*\|", line):
            inside = True      # the data-type table (not the renderers' one)
        elif not line.startswith("|"):
            inside = False
        m = inside and re.match(r"^\|\s*`(\w+)`\s*\|\s*`([\w.]+)`\s*\|(.*)\|\s*$", line)
        if m:
            rows.append(m.groups())
    return rows


def test_design_type_table_matches_the_dataclasses():
    rows = _type_rows()
    assert len(rows) >= 8, "design.md's data-type table was not found"
    bad = []
    for name, module, holds in rows:
        cls = getattr(importlib.import_module(module), name, None)
        if cls is None or not dataclasses.is_dataclass(cls):
            bad.append(f"{name}: not a dataclass in {module}")
            continue
        named = set(re.findall(r"`(\w+)`", holds))
        fields = {f.name for f in dataclasses.fields(cls)}
        missing = sorted(fields - named)
        unknown = sorted(n for n in named if not hasattr(cls, n) and n not in fields)
        if missing:
            bad.append(f"{name}: fields not in the table: {missing}")
        if unknown:
            bad.append(f"{name}: the table names what the class lacks: {unknown}")
    assert not bad, "\n".join(bad)


@pytest.mark.parametrize("doc", DOCS, ids=lambda p: p.name)
def test_named_files_and_experiments_exist(doc):
    """Every ``tests/...``, ``slicer/...``, ``lod/...`` or ``experiments/...`` path and every
    ``python -m experiments.NAME`` a document names is there."""
    text = doc.read_text(encoding="utf-8")
    bad = []
    for path in set(re.findall(r"\b((?:tests|slicer|lod|experiments)/[\w/.-]*\w\.(?:py|json|md|toml))\b", text)):
        if not (ROOT / path).exists() and "results/" not in path:
            bad.append(path)
    for name in set(re.findall(r"python -m experiments\.(\w+)", text)):
        if not (ROOT / "experiments" / f"{name}.py").exists():
            bad.append(f"experiments.{name}")
    assert not bad, f"{doc.name} names what is not there: {sorted(bad)}"
