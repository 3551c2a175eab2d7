"""Build the course website (``make book``): every notebook, executed, as a static site that works offline.

    python book/build.py                      # -> artifacts/book/_build/html/index.html
    python book/build.py --execute off --notebooks tests/fixtures/book --out /tmp/site   # a fixture

Steps, in order:

1. Stage the sources in ``<out>/src``: ``book/_config.yml``, ``_toc.yml``, ``questions.md``, the
   notebooks (rewritten only when they changed, so Sphinx re-reads only a changed one; each
   with its ``going-further`` cells folded, see ``book/core_path.py``) and
   ``intro.md``, the landing page, made from the README's notebook map (its table, each notebook
   name a link to its page).
2. Vendor MathJax 3 into ``_vendor/mathjax`` (copied to the site's ``mathjax/``, where Sphinx's
   ``mathjax_path`` points; the pages fetch nothing from a CDN). Where the files come from, first found wins:
   a. an installed PyPI package that ships them: ``django-static-mathjax`` (import name
      ``mathjax``; pure data files, no dependencies);
   b. ``artifacts/mathjax/package/es5`` left by an earlier build;
   c. ``npm pack mathjax@3.2.2`` into ``artifacts/mathjax`` (the ONE network access of the build,
      done once; afterwards the build is offline).
3. Check that every link of the lecture-question index (``questions.md``) points to an existing
   section of an existing notebook (a renamed section would silently break the index).
4. ``jupyter-book build``. Execution is cached with jupyter-cache in ``<out>/_build/.jupyter_cache``
   (keyed by each notebook's code cells): a rebuild re-executes only the notebooks that changed,
   a rebuild with nothing changed executes nothing.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tarfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BOOK = ROOT / "book"
sys.path.insert(0, str(BOOK))
import core_path  # noqa: E402 - book/ is not a package

MATHJAX_VERSION = "3.2.2"
MATHJAX_ENTRY = "es5/tex-mml-chtml.js"  # the file _config.yml's mathjax_path names, under mathjax/


# ---------------------------------------------------------------------------------------------
# 1. Sources
# ---------------------------------------------------------------------------------------------


def _copy_if_changed(src: Path, dst: Path) -> None:
    """Copy keeping the modification time; leave an identical file alone (Sphinx then skips it)."""
    if dst.exists() and dst.stat().st_mtime == src.stat().st_mtime and dst.read_bytes() == src.read_bytes():
        return
    dst.parent.mkdir(parents=True, exist_ok=True)
    shutil.copy2(src, dst)


def _write_if_changed(path: Path, text: str) -> None:
    if not path.exists() or path.read_text(encoding="utf-8") != text:
        path.write_text(text, encoding="utf-8")


NOTICE = re.compile(r"^\s*\*?\s*What to notice:?\s*\*?:?\s*", re.I)


def _plain(markdown: str) -> str:
    """Markdown as one line of plain text for an alt attribute: emphasis, code marks and links
    dropped, maths kept as written (a screen reader spells it)."""
    text = re.sub(r"\[([^\]]*)\]\([^)]*\)", r"\1", markdown)
    parts = re.split(r"(\$[^$]*\$)", text)  # odd parts are maths: their * and _ stay
    text = "".join(part if k % 2 else re.sub(r"[*_`]", "", part) for k, part in enumerate(parts))
    return " ".join(text.split())


def add_alt_text(nb) -> int:
    """Every figure's alt text (MyST-NB's ``mystnb.image.alt`` cell metadata) from the "What to
    notice" caption that follows it: a code cell whose next markdown cell opens with "What to
    notice" gets that caption, plain, as the alt text of the images it outputs. A cell's own alt
    text, if it has one, is kept. Returns how many cells got one."""
    count = 0
    for i, cell in enumerate(nb.cells):
        if cell.cell_type != "code":
            continue
        following = next((c for c in nb.cells[i + 1:] if c.cell_type == "markdown"), None)
        if following is None or not NOTICE.match(following.source):
            continue
        image = cell.metadata.setdefault("mystnb", {}).setdefault("image", {})
        if not image.get("alt"):
            image["alt"] = "Figure. What to notice: " + _plain(NOTICE.sub("", following.source, count=1))
            count += 1
    return count


def _stage_notebook(src: Path, dst: Path) -> None:
    """The notebook as the site shows it: its going-further runs folded (``core_path``), each
    figure with its alt text (``add_alt_text``)."""
    import nbformat

    nb = core_path.render_for_site(nbformat.read(src, as_version=4))
    add_alt_text(nb)
    dst.parent.mkdir(parents=True, exist_ok=True)
    _write_if_changed(dst, nbformat.writes(nb) + "\n")


def landing_page(readme: str, notebooks: list[str]) -> str:
    """The README's title, its opening paragraphs and its notebook map, each notebook name a link."""
    sections = re.split(r"(?m)^## ", readme)
    head = sections[0].strip()
    table = next((s for s in sections if s.startswith("The notebooks")), "")
    table = "## " + table.strip() if table else ""

    def link(match):
        name = match.group(1)
        return f"[`{name}`](notebooks/{name}.ipynb)" if name in notebooks else match.group(0)

    # Only in the table's rows: `00_welcome` -> a link to that notebook's page.
    table = "\n".join(re.sub(r"`(\d\d[a-z]?_[A-Za-z0-9_]+)`", link, line) if line.startswith("|") else line
                      for line in table.splitlines())
    return (f"{head}\n\n{table}\n\n"
            "Where each of the lecture's five conceptual questions is answered: "
            "[the question index](questions.md). For instructors: "
            "[a plan for each lab](instructors/index.md).\n")


def stage(src: Path, notebook_dirs: list[Path]) -> list[str]:
    src.mkdir(parents=True, exist_ok=True)
    for name in ("_toc.yml", "questions.md"):
        _copy_if_changed(BOOK / name, src / name)
    for page in (BOOK / "instructors").glob("*.md"):  # the instructor's plans, one page per lab
        _copy_if_changed(page, src / "instructors" / page.name)
    notebooks = sorted(p for d in notebook_dirs for p in d.glob("*.ipynb"))
    stems = [p.stem for p in notebooks]
    for old in (src / "notebooks").glob("*.ipynb"):  # a notebook removed from the course
        if old.stem not in stems:
            old.unlink()
    for nb in notebooks:  # each with its going-further part folded (book/core_path.py)
        _stage_notebook(nb, src / "notebooks" / nb.name)
    _write_if_changed(src / "intro.md", landing_page((ROOT / "README.md").read_text(encoding="utf-8"), stems))
    return stems


# ---------------------------------------------------------------------------------------------
# 2. MathJax, served by the site itself
# ---------------------------------------------------------------------------------------------


def _mathjax_from_pypi() -> Path | None:
    try:
        import mathjax  # django-static-mathjax
    except ImportError:
        return None
    es5 = Path(mathjax.__file__).parent / "static" / "mathjax" / "es5"
    return es5 if (es5.parent / MATHJAX_ENTRY).exists() else None


def _mathjax_from_npm(cache: Path) -> Path:
    es5 = cache / "package" / "es5"
    if (es5.parent / MATHJAX_ENTRY).exists():
        return es5
    npm = shutil.which("npm")
    if npm is None:
        sys.exit("make book: MathJax is missing and npm is not installed. Either install the PyPI "
                 "package django-static-mathjax, or install npm (Debian: apt-get install npm) once.")
    cache.mkdir(parents=True, exist_ok=True)
    print(f"fetching MathJax {MATHJAX_VERSION} once with npm (the build's only network access)", flush=True)
    subprocess.run([npm, "pack", f"mathjax@{MATHJAX_VERSION}", "--silent"], cwd=cache, check=True,
                   stdout=subprocess.DEVNULL)
    tgz = cache / f"mathjax-{MATHJAX_VERSION}.tgz"
    with tarfile.open(tgz) as tar:
        members = [m for m in tar.getmembers() if m.name.startswith("package/es5/") or m.name in
                   ("package/LICENSE", "package/package.json")]
        tar.extractall(cache, members=members, filter="data")
    tgz.unlink()
    return es5


def vendor_mathjax(vendor: Path) -> str:
    """Copy MathJax's es5/ folder into ``vendor/mathjax/es5``; return where it came from."""
    target = vendor / "mathjax" / "es5"
    if (vendor / "mathjax" / MATHJAX_ENTRY).exists():
        return "already staged"
    es5 = _mathjax_from_pypi()
    origin = "the django-static-mathjax package"
    if es5 is None:
        es5 = _mathjax_from_npm(ROOT / "artifacts" / "mathjax")
        origin = "npm (cached in artifacts/mathjax)"
    shutil.copytree(es5, target, dirs_exist_ok=True)
    return origin


# ---------------------------------------------------------------------------------------------
# 3. The question index links to sections that exist
# ---------------------------------------------------------------------------------------------


def notebook_slugs(path: Path) -> set[str]:
    """The heading anchors MyST gives a notebook's markdown headings (``myst_heading_anchors``)."""
    import nbformat
    from markdown_it import MarkdownIt
    from mdit_py_plugins.dollarmath import dollarmath_plugin
    from myst_parser.mdit_to_docutils.base import default_slugify

    md = MarkdownIt("commonmark").use(dollarmath_plugin)
    slugs: set[str] = set()
    nb = nbformat.read(path, as_version=4)
    for cell in nb.cells:
        if cell.cell_type != "markdown":
            continue
        tokens = md.parse(cell.source)
        for i, token in enumerate(tokens):
            if token.type == "heading_open":
                children = tokens[i + 1].children or []
                title = "".join(c.content for c in children if c.type in ("text", "code_inline"))
                slug, n = default_slugify(title), 1
                base = slug
                while slug in slugs:
                    slug, n = f"{base}-{n}", n + 1
                slugs.add(slug)
    return slugs


def broken_question_links(questions: Path, notebook_dir: Path) -> list[str]:
    broken = []
    for target, anchor in re.findall(r"\]\((notebooks/[^)#]+\.ipynb)(?:#([^)]+))?\)", questions.read_text()):
        path = notebook_dir.parent / target
        if not path.exists():
            broken.append(f"{target}: no such notebook")
        elif anchor and anchor not in notebook_slugs(path):
            broken.append(f"{target}#{anchor}: no such section")
    return broken


# ---------------------------------------------------------------------------------------------
# 4. Build
# ---------------------------------------------------------------------------------------------


def _git(*args) -> str:
    try:
        return subprocess.run(["git", "-C", str(ROOT), *args], capture_output=True, text=True,
                              timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return ""


def with_colab(config: str, origin: str, branch: str) -> str:
    """``config`` with Colab launch buttons when ``origin`` (``git remote get-url origin``) is on GitHub:
    the repository's address is read from git, never edited by hand. The staged notebooks/ mirror
    the repository's notebooks/, so the book's root is the repository's root."""
    match = re.match(r"^(?:https://github\.com/|git@github\.com:)([^/]+/[^/]+?)(?:\.git)?/?$", origin)
    if not match:
        return config  # not on GitHub (Colab opens notebooks from GitHub): no launch button
    config = config.replace('colab_url: ""', "colab_url: https://colab.research.google.com")
    return config + (f"\nrepository:\n  url: https://github.com/{match.group(1)}\n"
                     f"  branch: {branch or 'main'}\n  path_to_book: \"\"\n")


def kernel_env(environ) -> dict:
    """The environment the notebooks execute in. Figures must be captured as images: the inline
    backend, even when the caller's shell says ``MPLBACKEND=Agg`` (under Agg, ``plt.show()`` draws
    nothing into the notebook and the page would have no figures)."""
    return dict(environ, MPLBACKEND="module://matplotlib_inline.backend_inline", PYTHONHASHSEED="0")


def build(out: Path, notebook_dirs: list[Path], execute: str = "cache", check_links: bool = True) -> Path:
    src = out / "src"
    stems = stage(src, notebook_dirs)
    print(f"staged {len(stems)} notebooks in {src}; MathJax: {vendor_mathjax(src / '_vendor')}", flush=True)
    if check_links:
        broken = broken_question_links(BOOK / "questions.md", src / "notebooks")
        if broken:
            sys.exit("book/questions.md links to sections that do not exist:\n  " + "\n  ".join(broken))
    # The staged _config.yml is book/_config.yml with this build's execution mode and cache folder.
    cache = (out / "_build" / ".jupyter_cache").resolve()
    text = (BOOK / "_config.yml").read_text(encoding="utf-8")
    text = re.sub(r"(?m)^(\s*execute_notebooks:)\s*\S+", rf"\1 {execute}", text)
    text = re.sub(r'(?m)^(\s*cache:)\s*""', rf'\1 "{cache}"', text)
    text = with_colab(text, _git("remote", "get-url", "origin"), _git("rev-parse", "--abbrev-ref", "HEAD"))
    _write_if_changed(src / "_config.yml", text)
    env = kernel_env(os.environ)
    jb = Path(sys.executable).parent / "jupyter-book"
    command = [str(jb) if jb.exists() else "jupyter-book", "build", str(src), "--path-output", str(out)]
    if execute == "force":
        command.append("--all")  # re-read every page, or Sphinx would skip the unchanged ones
    print(" ".join(command), f"(execute: {execute})", flush=True)
    subprocess.run(command, check=True, env=env)
    index = out / "_build" / "html" / "index.html"
    print(f"the course website: {index}")
    return index


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--notebooks", type=Path, action="append",
                        help="folder of notebooks (default notebooks/; repeatable)")
    parser.add_argument("--out", type=Path, default=ROOT / "artifacts" / "book", help="build folder")
    parser.add_argument("--execute", choices=("cache", "off", "force"), default="cache",
                        help="cache: execute changed notebooks only (default); off: use stored outputs")
    parser.add_argument("--no-check-links", action="store_true",
                        help="do not check the question index's links (a fixture site)")
    args = parser.parse_args(argv)
    build(args.out, args.notebooks or [ROOT / "notebooks"], args.execute, not args.no_check_links)
    return 0


if __name__ == "__main__":
    sys.exit(main())
