"""Grade a folder of submitted notebooks with otter, each in its own sandbox, into a CSV.

    python grading/grade.py SUBMISSIONS [--autograders artifacts/autograder]
                            [--out artifacts/grades] [--timeout 600] [--workers 2]
                            [--memory-mb 4096] [--max-output-mb 64]

Each ``*.ipynb`` under SUBMISSIONS (sub-folders included) is graded by ``otter run`` (no Docker,
this environment, offline) against ``<autograders>/<assignment>.zip``, where the assignment is read
from the notebook's otter metadata. Each runs in its own temporary copy under grading/sandbox.py:
past --timeout seconds, --memory-mb or --max-output-mb it is stopped and scored 0, and every
process it started is killed (grading/README.md, "Grade"). Writes ``<out>/scores.csv`` and, per
submission, ``<out>/feedback/<submission>.txt`` and ``.json``.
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


SANDBOX = Path(__file__).resolve().parent / "sandbox.py"
LOG_TAIL = 64 * 1024  # bytes of otter's log kept per submission (a submission may print megabytes)

# What a student reads in the feedback when the sandbox stopped the submission.
REASONS = {
    "timeout": "stopped after {timeout:g} s (the time limit): every exercise scores 0",
    "memory": "stopped: it used more than {memory_mb:g} MB of memory (the limit): every exercise "
              "scores 0",
    "output": "stopped: it printed or wrote more than {max_output_mb:g} MB (the limit): every "
              "exercise scores 0",
}


def _tail(path: Path, size: int = LOG_TAIL) -> str:
    with open(path, "rb") as f:
        f.seek(max(0, path.stat().st_size - size))
        return f.read().decode("utf-8", errors="replace")


def grade_submission(path: Path, autograder: Path, timeout: float, memory_mb: float = 4096,
                     max_output_mb: float = 64) -> dict:
    """Grade one notebook; return {status, score, max_score, questions: {name: score}, results,
    log, notes, killed}.

    The submission runs in its own temporary folder (a copy of it and of the autograder), in
    grading/sandbox.py: at most ``timeout`` seconds of wall clock, ``memory_mb`` of memory (address
    space per process and resident memory of its whole process tree) and ``max_output_mb`` of
    output; every process it leaves behind is killed. Status ``ok`` (otter graded it; an
    exercise whose tests fail, for example with a MemoryError, scores 0), ``timeout``, ``memory``,
    ``output`` (stopped: every exercise 0) or ``error: ...`` (otter produced no results).
    """
    if not autograder.is_file():
        return {"status": f"error: no autograder {autograder.name} (run make student)",
                "score": 0.0, "max_score": None, "questions": {}, "results": None, "log": "",
                "notes": [], "killed": []}
    # Every exercise scores 0 until otter reports: a timeout or a grader crash earns nothing.
    points = exercises_of(autograder)
    result = {"status": "ok", "score": 0.0, "max_score": sum(points.values()),
              "questions": dict.fromkeys(points, 0.0), "results": None, "log": "", "notes": [],
              "killed": []}
    with tempfile.TemporaryDirectory(prefix="grade-", ignore_cleanup_errors=True) as job:
        job = Path(job)
        for sub in ("submission", "work", "out", "tmp", "ipython", "runtime", "mpl"):
            (job / sub).mkdir()
        # Its own copies: whatever the submission deletes or rewrites around it, it is only these.
        submission = job / "submission" / path.name
        shutil.copyfile(path, submission)
        shutil.copyfile(autograder, job / "autograder.zip")
        # otter run works in a temporary folder it deletes itself, unless it is killed: keep that
        # folder, the kernel's connection file and any caches inside the job folder.
        env = os.environ | {"TMPDIR": str(job / "tmp"), "MPLBACKEND": "Agg", "PYTHONHASHSEED": "0",
                            "IPYTHONDIR": str(job / "ipython"),
                            "JUPYTER_RUNTIME_DIR": str(job / "runtime"),
                            "MPLCONFIGDIR": str(job / "mpl")}
        cmd = [sys.executable, str(SANDBOX), "--timeout", str(timeout), "--memory-mb",
               str(memory_mb), "--max-output-mb", str(max_output_mb), "--log", str(job / "log"),
               "--", sys.executable, "-m", "otter", "run", "--no-logo", "-a",
               str(job / "autograder.zip"), "-o", str(job / "out"), str(submission)]
        watchdog = subprocess.Popen(cmd, cwd=job / "work", env=env, stdout=subprocess.PIPE,
                                    stderr=subprocess.PIPE, text=True, start_new_session=True)
        try:  # the watchdog stops itself at the timeout; this is the back-stop if it hangs
            report, errors = watchdog.communicate(timeout=timeout + 120)
            report = json.loads(report.strip().splitlines()[-1])
        except (subprocess.TimeoutExpired, ValueError, IndexError):
            watchdog.kill()
            _, errors = watchdog.communicate()
            return result | {"status": "error: the grading watchdog failed", "log": errors[-3000:]}
        log = _tail(job / "log") if (job / "log").is_file() else ""
        result |= {"log": log, "killed": report["killed"]}
        if report["status"] != "ok":
            reason = REASONS[report["status"]].format(timeout=timeout, memory_mb=memory_mb,
                                                      max_output_mb=max_output_mb)
            return result | {"status": report["status"], "notes": [reason]}
        if report["leftover"]:
            result["notes"].append(f"the submission left {len(report['leftover'])} process(es) "
                                   "running after grading; they were killed")
        results_json = job / "out" / "results.json"
        try:
            results = json.loads(results_json.read_text())
        except (OSError, ValueError):
            results = None
        if "[Errno 27] File too large" in log:  # RLIMIT_FSIZE: otter could not save the outputs
            reason = REASONS["output"].format(max_output_mb=max_output_mb)
            return result | {"status": "output", "notes": result["notes"] + [reason]}
        # Gradescope-style results: one entry per question with score and max_score.
        questions = [t for t in (results or {}).get("tests", []) if "max_score" in t]
        if report["returncode"] != 0 or not questions:
            last = log.strip().splitlines()[-1] if log.strip() else (
                f"exit code {report['returncode']}")
            if not questions and results is not None:  # otter ran, but no test could be run
                last = ("no exercise could be graded (did the notebook delete or change the "
                        "grader's files in its folder?)")
            return result | {"status": f"error: {last[:300]}", "results": results,
                             "notes": result["notes"] + ["otter could not grade the notebook "
                                                          "(the end of its log is below)"]}
    return result | {
        "score": sum(t["score"] for t in questions),
        "max_score": sum(t["max_score"] for t in questions),
        "questions": {t["name"]: t["score"] for t in questions},
        "results": results,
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
    lines += [f"note: {note}" for note in graded.get("notes", [])]
    if graded["status"] != "ok":
        lines.append(graded.get("log", "")[-3000:])
    return "\n".join(lines) + "\n"


def grade_folder(submissions: Path, autograders: Path, out: Path, timeout: float = 600,
                 workers: int = 2, memory_mb: float = 4096, max_output_mb: float = 64) -> list[dict]:
    """Grade every notebook under ``submissions``; write scores.csv and feedback/ under ``out``."""
    submissions, autograders, out = Path(submissions), Path(autograders), Path(out)
    if not submissions.is_dir():
        raise ValueError(f"SUBMISSIONS must be a folder of .ipynb files, got {str(submissions)!r}")
    paths = sorted(p for p in submissions.rglob("*.ipynb") if ".ipynb_checkpoints" not in p.parts)

    def grade(path):
        assignment = assignment_of(path)
        graded = grade_submission(path, autograders / f"{assignment}.zip", timeout, memory_mb,
                                  max_output_mb)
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
        writer.writerow(["student", "submission", "assignment", "status", "score", "max_score",
                         *columns])
        for r in rows:
            per_question = [r["questions"].get(c.split(":", 1)[1], "") if c.startswith(
                r["assignment"] + ":") else "" for c in columns]
            # One folder per student (make collect's layout): the student is the first folder.
            student = r["submission"].split("/")[0] if "/" in r["submission"] else ""
            writer.writerow([student, r["submission"], r["assignment"], r["status"], r["score"],
                             r["max_score"] if r["max_score"] is not None else "", *per_question])
    return rows


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("submissions", type=Path)
    parser.add_argument("--autograders", type=Path, default=Path("artifacts/autograder"))
    parser.add_argument("--out", type=Path, default=Path("artifacts/grades"))
    parser.add_argument("--timeout", type=float, default=600, help="seconds per submission")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--memory-mb", type=float, default=4096,
                        help="memory per submission (per process and its whole process tree)")
    parser.add_argument("--max-output-mb", type=float, default=64,
                        help="output per submission (its log, and any one file it writes)")
    args = parser.parse_args(argv)
    if not args.autograders.is_dir():
        sys.exit(f"make grade: no autograders in {args.autograders}; run `make student` first")
    start = time.time()
    try:
        rows = grade_folder(args.submissions, args.autograders, args.out, args.timeout,
                            args.workers, args.memory_mb, args.max_output_mb)
    except ValueError as err:
        sys.exit(f"make grade: {err}")
    for r in rows:
        print(f"{r['submission']}: {r['status']}, {r['score']:g} / {r['max_score']}")
    print(f"make grade: {len(rows)} submission(s) in {time.time() - start:.0f} s -> "
          f"{args.out / 'scores.csv'}")


if __name__ == "__main__":
    main()
