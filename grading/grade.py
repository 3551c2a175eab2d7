"""Grade a folder of submitted notebooks with otter, a time limit per submission, into a CSV.

    python grading/grade.py SUBMISSIONS [--autograders artifacts/autograder]
                            [--out artifacts/grades] [--timeout 600] [--workers 2]

Each ``*.ipynb`` under SUBMISSIONS (sub-folders included) is graded by ``otter run`` (no Docker,
this environment, offline) against ``<autograders>/<assignment>.zip``, where the assignment is read
from the notebook's otter metadata. A submission that runs longer than --timeout seconds is killed
with its kernel and scored 0. Writes ``<out>/scores.csv`` and, per submission,
``<out>/feedback/<submission>.txt`` and ``.json``.
"""

import argparse
import ast
import csv
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
import zipfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import nbformat
import psutil


def assignment_of(path: Path) -> str:
    """The otter assignment a notebook belongs to (its metadata), else its file stem."""
    try:
        nb = nbformat.read(path, as_version=4)
        return nb.metadata.get("otter", {}).get("assignment_name") or path.stem
    except Exception:  # an unreadable file is reported by otter run itself
        return path.stem


def exercises_of(autograder: Path) -> dict[str, float]:
    """{question name: points} from the test files in an autograder zip (otter's OK format)."""
    points = {}
    with zipfile.ZipFile(autograder) as archive:
        for name in archive.namelist():
            if name.startswith("tests/") and name.endswith(".py"):
                module = ast.parse(archive.read(name))
                (test,) = [node.value for node in module.body if isinstance(node, ast.Assign)
                           and getattr(node.targets[0], "id", None) == "test"]
                test = ast.literal_eval(test)
                total = test.get("points", 1)  # a question total, or one value per test case
                points[test["name"]] = sum(total) if isinstance(total, list) else total
    return points


def _kill_tree(pid: int) -> list[int]:
    """Kill a process and all its descendants (the Jupyter kernel runs in a session of its own,
    so killing the process group would leave it looping); return their pids."""
    try:
        parent = psutil.Process(pid)
        procs = parent.children(recursive=True) + [parent]
    except psutil.NoSuchProcess:
        return []
    for proc in procs:
        try:
            proc.kill()
        except psutil.NoSuchProcess:
            pass
    psutil.wait_procs(procs, timeout=10)
    return [proc.pid for proc in procs]


def grade_submission(path: Path, autograder: Path, timeout: float) -> dict:
    """Grade one notebook; return {status, score, max_score, questions: {name: score}, results}."""
    if not autograder.is_file():
        return {"status": f"error: no autograder {autograder.name} (run make student)",
                "score": 0.0, "max_score": None, "questions": {}, "results": None}
    # Every exercise scores 0 until otter reports: a timeout or a grader crash earns nothing.
    points = exercises_of(autograder)
    result = {"status": "ok", "score": 0.0, "max_score": sum(points.values()),
              "questions": dict.fromkeys(points, 0.0), "results": None}
    with tempfile.TemporaryDirectory(prefix="grade-") as job:
        # otter run works in a temporary folder it deletes itself, unless it is killed: keep
        # that folder inside ours so a timed-out submission leaves nothing behind.
        env = os.environ | {"TMPDIR": job, "MPLBACKEND": "Agg", "PYTHONHASHSEED": "0"}
        cmd = [sys.executable, "-m", "otter", "run", "--no-logo", "-a", str(autograder.resolve()),
               "-o", job, str(path.resolve())]
        proc = subprocess.Popen(cmd, cwd=job, env=env, stdout=subprocess.PIPE,
                                stderr=subprocess.STDOUT, text=True)
        try:
            log, _ = proc.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            killed = _kill_tree(proc.pid)
            proc.communicate()
            return result | {"status": "timeout", "log": f"stopped after {timeout:g} s",
                             "killed": killed}
        results_json = Path(job) / "results.json"
        if proc.returncode != 0 or not results_json.is_file():
            last = log.strip().splitlines()[-1] if log.strip() else f"exit code {proc.returncode}"
            return result | {"status": f"error: {last}", "log": log}
        results = json.loads(results_json.read_text())
    # Gradescope-style results: one entry per question with score and max_score.
    questions = [t for t in results["tests"] if "max_score" in t]
    return result | {
        "score": sum(t["score"] for t in questions),
        "max_score": sum(t["max_score"] for t in questions),
        "questions": {t["name"]: t["score"] for t in questions},
        "results": results,
        "log": log,
    }


def feedback_text(submission: str, graded: dict) -> str:
    """What a student gets back: the score per exercise and the failing tests' messages."""
    lines = [f"{submission}: {graded['status']}, score {graded['score']:g} / {graded['max_score']}"]
    for test in (graded["results"] or {}).get("tests", []):
        if "max_score" in test:
            lines.append(f"{test['name']}: {test['score']:g} / {test['max_score']:g}")
        # Hidden tests' output would show their code: students see only the visible tests'.
        if test.get("visibility") != "hidden":
            lines.append("\n" + test.get("output", "").strip() + "\n")
    if graded["status"] != "ok":
        lines.append(graded.get("log", "")[-3000:])
    return "\n".join(lines) + "\n"


def grade_folder(submissions: Path, autograders: Path, out: Path, timeout: float = 600,
                 workers: int = 2) -> list[dict]:
    """Grade every notebook under ``submissions``; write scores.csv and feedback/ under ``out``."""
    submissions, autograders, out = Path(submissions), Path(autograders), Path(out)
    if not submissions.is_dir():
        raise ValueError(f"SUBMISSIONS must be a folder of .ipynb files, got {str(submissions)!r}")
    paths = sorted(p for p in submissions.rglob("*.ipynb") if ".ipynb_checkpoints" not in p.parts)

    def grade(path):
        assignment = assignment_of(path)
        graded = grade_submission(path, autograders / f"{assignment}.zip", timeout)
        return {"submission": path.relative_to(submissions).as_posix(), "assignment": assignment,
                **graded}

    with ThreadPoolExecutor(max_workers=workers) as pool:
        rows = list(pool.map(grade, paths))

    out.mkdir(parents=True, exist_ok=True)
    shutil.rmtree(out / "feedback", ignore_errors=True)
    for row in rows:
        stem = out / "feedback" / Path(row["submission"]).with_suffix("")
        stem.parent.mkdir(parents=True, exist_ok=True)
        stem.with_suffix(".txt").write_text(feedback_text(row["submission"], row))
        stem.with_suffix(".json").write_text(json.dumps(row["results"], indent=2))
    columns = sorted({f"{r['assignment']}:{q}" for r in rows for q in r["questions"]})
    with open(out / "scores.csv", "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["submission", "assignment", "status", "score", "max_score", *columns])
        for r in rows:
            per_question = [r["questions"].get(c.split(":", 1)[1], "") if c.startswith(
                r["assignment"] + ":") else "" for c in columns]
            writer.writerow([r["submission"], r["assignment"], r["status"], r["score"],
                             r["max_score"] if r["max_score"] is not None else "", *per_question])
    return rows


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("submissions", type=Path)
    parser.add_argument("--autograders", type=Path, default=Path("artifacts/autograder"))
    parser.add_argument("--out", type=Path, default=Path("artifacts/grades"))
    parser.add_argument("--timeout", type=float, default=600, help="seconds per submission")
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args(argv)
    if not args.autograders.is_dir():
        sys.exit(f"make grade: no autograders in {args.autograders}; run `make student` first")
    start = time.time()
    try:
        rows = grade_folder(args.submissions, args.autograders, args.out, args.timeout,
                            args.workers)
    except ValueError as err:
        sys.exit(f"make grade: {err}")
    for r in rows:
        print(f"{r['submission']}: {r['status']}, {r['score']:g} / {r['max_score']}")
    print(f"make grade: {len(rows)} submission(s) in {time.time() - start:.0f} s -> "
          f"{args.out / 'scores.csv'}")


if __name__ == "__main__":
    main()
