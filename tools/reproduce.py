"""Same seed, same numbers (``make reproduce``): execute every notebook twice, diff the text outputs.

    python tools/reproduce.py notebooks/*.ipynb          # exit 0: every notebook printed the same

Each notebook runs twice in fresh kernels (nbclient, in the notebook's own folder, as JupyterLab
and nbval run it); the two runs go in parallel, one per core. Compared, cell by cell: what the
cell printed (stdout), its ``text/plain`` results and its errors. Not compared: stderr (progress
bars, warnings) and images (a PNG's bytes can differ with no visible difference; the numbers drawn
in it are what the cell prints). Two kinds of text are masked because they are not results:
measured durations printed as ``12 s`` or ``8.0 CPU s`` (a notebook prints a time with its unit, so
that it can be told apart from a result) and object addresses ``0x7f...``. Every differing cell is
printed as a diff. Not run in CI (it costs two executions of the course).
"""

from __future__ import annotations

import argparse
import difflib
import re
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

ERROR_MARK = "raised: "  # marks an error output in a cell's text
MASKS = [
    # measured durations, wall clock or CPU: "12 s", "0.4s", "8.0 CPU s"
    (re.compile(r"\b\d+(\.\d+)? ?(CPU )?s\b(?=[;,)\s]|$)"), "<seconds> s"),
    (re.compile(r"0x[0-9a-fA-F]{6,}"), "0x<address>"),  # object addresses
]


def _texts(nb) -> list[tuple[int, str]]:
    """(cell index, the cell's comparable text) for every code cell."""
    out = []
    for i, cell in enumerate(nb.cells):
        if cell.cell_type != "code":
            continue
        stdout, results = "", []
        for o in cell.get("outputs", []):
            if o.output_type == "stream" and o.name == "stdout":
                stdout += o.text  # one text: how the kernel splits a stream into messages varies
            elif o.output_type in ("execute_result", "display_data") and "text/plain" in o.data:
                if "image/png" not in o.data:  # "<Figure size ...>" is not a result
                    results.append(o.data["text/plain"])
            elif o.output_type == "error":
                results.append(f"{ERROR_MARK}{o.ename}: {o.evalue}")
        text = "\n".join([stdout.rstrip(), *results]).strip()
        for pattern, replacement in MASKS:
            text = pattern.sub(replacement, text)
        out.append((i, text))
    return out


def _first_error(texts) -> str | None:
    for i, text in texts:
        for line in text.splitlines():
            if line.startswith(ERROR_MARK):
                return f"cell {i}: {line[len(ERROR_MARK):]}"
    return None


def execute(path: str, timeout: int = 900) -> list[tuple[int, str]]:
    import nbformat
    from nbclient import NotebookClient

    nb = nbformat.read(path, as_version=4)
    client = NotebookClient(nb, timeout=timeout, kernel_name="python3", allow_errors=True,
                            resources={"metadata": {"path": str(Path(path).parent)}})
    client.execute()
    return _texts(nb)


def compare(path: str, first, second) -> list[str]:
    diffs = []
    for (i, a), (_, b) in zip(first, second):
        if a != b:
            diff = difflib.unified_diff(a.splitlines(), b.splitlines(), "run 1", "run 2", lineterm="")
            diffs.append(f"--- {path}, cell {i}:\n" + "\n".join(diff))
    return diffs


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("notebooks", nargs="+", help="notebooks to execute twice")
    parser.add_argument("--workers", type=int, default=2, help="parallel executions (default 2)")
    args = parser.parse_args(argv)
    failed = 0
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        runs = {path: (pool.submit(execute, path), pool.submit(execute, path)) for path in args.notebooks}
        for path, (one, two) in runs.items():
            first, second = one.result(), two.result()
            error = _first_error(first) or _first_error(second)
            if error:  # a notebook that fails reproduces nothing: say so, whatever the diff
                print(f"{path}: raised an error in {error}", flush=True)
                failed += 1
                continue
            diffs = compare(path, first, second)
            verdict = f"{len(diffs)} cells differ" if diffs else "same text outputs in both runs"
            print(f"{path}: {verdict}", flush=True)
            for d in diffs:
                print(d)
            failed += bool(diffs)
    print(f"make reproduce: {len(args.notebooks) - failed} of {len(args.notebooks)} notebooks reproduce")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
