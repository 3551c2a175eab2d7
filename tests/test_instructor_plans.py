"""The instructor's plans (book/instructors/): one page per notebook, reachable from the site.

Fast checks on the sources only (no site build, no notebook executed): every notebook has its page
with the four sections, the index links every page, _toc.yml lists them, and the landing page
that book/build.py generates links the index (and build.py stages the pages it links).
"""

import importlib.util
import re
from pathlib import Path

import pytest
import yaml
from markdown_it import MarkdownIt

ROOT = Path(__file__).resolve().parents[1]
BOOK = ROOT / "book"
PLANS = BOOK / "instructors"
HEADINGS = ("Timing", "Discussion questions", "What to expect", "Common mistakes")

# Notebooks whose plan is not written yet, each with the reason. Remove a name once its page exists.
PENDING = {
    "04d_you_are_the_expert",  # the notebook itself is still being written
}

STEMS = sorted(p.stem for p in (ROOT / "notebooks").glob("*.ipynb"))
PLANNED = [s for s in STEMS if s not in PENDING]


def _headings(text: str, level: int) -> list[str]:
    tokens = MarkdownIt("commonmark").parse(text)
    return [tokens[i + 1].content.strip() for i, t in enumerate(tokens)
            if t.type == "heading_open" and t.tag == f"h{level}"]


def _links(text: str) -> set[str]:
    """Targets of the Markdown links in ``text`` (inline links, as the pages write them)."""
    return set(re.findall(r"\]\(([^)\s]+)\)", text))


def _toc_files(node) -> list[str]:
    if isinstance(node, dict):
        return ([node["file"]] if "file" in node else []) + [f for v in node.values() for f in _toc_files(v)]
    if isinstance(node, list):
        return [f for item in node for f in _toc_files(item)]
    return []


def test_pending_names_real_notebooks_without_a_page():
    """PENDING must not hide a typo or outlive the page it waits for."""
    assert PENDING <= set(STEMS), sorted(PENDING - set(STEMS))
    written = [s for s in PENDING if (PLANS / f"{s}.md").exists()]
    assert not written, f"these plans now exist, take them out of PENDING: {written}"


@pytest.mark.parametrize("stem", PLANNED)
def test_every_notebook_has_a_plan_with_the_four_sections(stem):
    page = PLANS / f"{stem}.md"
    assert page.exists(), f"book/instructors/{stem}.md is missing (or add {stem} to PENDING, with a reason)"
    text = page.read_text(encoding="utf-8")
    titles = _headings(text, 1)
    assert len(titles) == 1, f"{page.name}: one '# ' title expected, got {titles}"
    sections = _headings(text, 2)
    assert sections[:4] == list(HEADINGS), f"{page.name}: sections {sections}, expected {HEADINGS} first"
    assert f"../notebooks/{stem}.ipynb" in _links(text), f"{page.name} should link its notebook"


@pytest.mark.parametrize("stem", PLANNED)
def test_each_section_has_content(stem):
    text = (PLANS / f"{stem}.md").read_text(encoding="utf-8")
    parts = re.split(r"(?m)^## ", text)[1:]
    body = {p.split("\n", 1)[0].strip(): p.split("\n", 1)[1] if "\n" in p else "" for p in parts}
    for heading in HEADINGS:
        assert len(body[heading].split()) >= 40, f"{stem}: '{heading}' is nearly empty"
    questions = re.findall(r"(?m)^\d\. ", body["Discussion questions"])
    assert len(questions) == 3, f"{stem}: three discussion questions expected, got {len(questions)}"
    assert "runtime" in body["What to expect"].lower(), f"{stem}: 'What to expect' should give the runtime"


def test_the_index_links_every_plan_and_only_existing_pages():
    links = _links((PLANS / "index.md").read_text(encoding="utf-8"))
    pages = {f"{s}.md" for s in PLANNED}
    assert pages <= links, f"index.md does not link {sorted(pages - links)}"
    local = {link for link in links if not link.startswith(("http:", "https:", "#"))}
    missing = [link for link in local if not (PLANS / link.split("#")[0]).exists()]
    assert not missing, f"index.md links pages that do not exist: {missing}"


def test_the_toc_lists_the_index_and_every_plan():
    toc = yaml.safe_load((BOOK / "_toc.yml").read_text(encoding="utf-8"))
    files = _toc_files(toc["parts"])
    assert "instructors/index" in files
    wanted = [f"instructors/{s}" for s in PLANNED]
    listed = [f for f in files if f in wanted]
    assert listed == wanted, f"_toc.yml should list every plan once, in notebook order: {listed}"
    unknown = [f for f in files if f.startswith("instructors/") and not (BOOK / f"{f}.md").exists()]
    assert not unknown, f"_toc.yml lists pages that do not exist: {unknown}"


def _build_module():
    """book/build.py, loaded by path (a PyPI package is also called ``build``)."""
    spec = importlib.util.spec_from_file_location("book_build", BOOK / "build.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_landing_page_links_the_index_and_the_build_stages_the_plans(tmp_path):
    build = _build_module()

    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    landing = build.landing_page(readme, STEMS)
    assert "instructors/index.md" in _links(landing), "the landing page should link book/instructors/index.md"

    notebooks = tmp_path / "notebooks"  # one empty notebook is enough: stage() only copies files
    notebooks.mkdir()
    empty = '{"cells": [], "metadata": {}, "nbformat": 4, "nbformat_minor": 5}'
    (notebooks / "00_welcome.ipynb").write_text(empty)
    build.stage(tmp_path / "src", [notebooks])
    staged = {p.relative_to(tmp_path / "src" / "instructors").as_posix()
              for p in (tmp_path / "src" / "instructors").glob("*.md")}
    wanted = {"index.md", *(f"{s}.md" for s in PLANNED)}
    assert wanted <= staged, f"build.py should stage book/instructors/: missing {sorted(wanted - staged)}"
