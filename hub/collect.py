"""Collect the students' notebooks from their homes, grade them as an unprivileged user, give back.

    python hub/collect.py --roster hub/roster.csv --homes /home --out artifacts/submissions \
        [--assignments 00_welcome ...] [--grade --autograders artifacts/autograder \
        --grades artifacts/grades --grader ilgrader]

1. **Collect** (as root, who can read every home): every notebook of the course tree in each
   student's home that belongs to an assignment (otter metadata) is copied to
   ``<out>/<student>/<notebook>``: one folder per student, the layout ``make grade`` reads.
2. **Grade** (``--grade``): grading/grade.py runs as the account ``--grader`` (created without a
   login if missing), never as root, on copies it owns: the students' code can read only those
   copies, not the hub's files nor the instructor checkout.
3. **Give back**: each student's feedback (per exercise, the visible tests' messages, what
   ``grader.check`` shows) is written to ``<home>/feedback/<assignment>.txt``, owned by the student.
4. **Table**: per exercise, the score distribution and how many students lost points on it,
   printed and written to ``<grades>/exercises.csv``; ``<grades>/students.csv`` is scores.csv with
   a ``student`` column first.
"""

import argparse
import csv
import json
import os
import pwd
import shutil
import subprocess
import sys
import tempfile
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "hub"))
from hub import read_roster  # noqa: E402 - hub/ is not a package

TREE = "course"  # the folder nbgitpuller clones the student tree into, in each home


def assignment_of(path: Path) -> str | None:
    try:
        return json.loads(path.read_text())["metadata"].get("otter", {}).get("assignment_name")
    except (OSError, ValueError, KeyError):
        return None


def collect(students, homes: dict[str, Path], out: Path,
            assignments=None) -> dict[str, list[Path]]:
    """Copy each student's assignment notebooks to ``out/<student>/``; {student: copies}.

    ``assignments``: the assignment names (notebook stems) to collect, e.g. this week's; None
    collects every notebook that belongs to an assignment.
    """
    shutil.rmtree(out, ignore_errors=True)
    wanted = None if assignments is None else set(assignments)
    copied = {}
    for student in students:
        notebooks = sorted((homes[student] / TREE / "notebooks").glob("*.ipynb"))
        copied[student] = []
        for nb in notebooks:
            if nb.is_symlink() or assignment_of(nb) is None:  # a symlink could point anywhere
                continue
            if wanted is not None and assignment_of(nb) not in wanted:
                continue
            (out / student).mkdir(parents=True, exist_ok=True)
            shutil.copyfile(nb, out / student / nb.name)
            copied[student].append(out / student / nb.name)
    return copied


def ensure_account(name: str) -> pwd.struct_passwd:
    try:
        return pwd.getpwnam(name)
    except KeyError:
        subprocess.run(["useradd", "--system", "--no-create-home", "--shell", "/usr/sbin/nologin",
                        "--user-group", name], check=True)
        return pwd.getpwnam(name)


def grade_as(grader: str, submissions: Path, autograders: Path, grades: Path, python: str,
             timeout: float = 600, workers: int = 2, memory_mb: int = 4096,
             extra_env: dict | None = None) -> Path:
    """Run grading/grade.py as ``grader`` on copies it owns; the results land in ``grades``."""
    account = ensure_account(grader)
    with tempfile.TemporaryDirectory(prefix="ilcourse-grade-") as work:
        work = Path(work)
        os.chmod(work, 0o711)
        for name in ("grade.py", "sandbox.py"):
            shutil.copy(ROOT / "grading" / name, work / name)
        shutil.copytree(submissions, work / "submissions")
        shutil.copytree(autograders, work / "autograder")
        (work / "home").mkdir()
        subprocess.run(["chown", "-R", f"{account.pw_uid}:{account.pw_gid}", str(work)], check=True)
        env = {"PATH": "/usr/bin:/bin", "HOME": str(work / "home"), "LANG": "C.UTF-8",
               "OMP_NUM_THREADS": "1", **(extra_env or {})}
        run = subprocess.run(["setpriv", f"--reuid={account.pw_uid}", f"--regid={account.pw_gid}",
                              "--clear-groups", "--", python, str(work / "grade.py"),
                              str(work / "submissions"), "--autograders", str(work / "autograder"),
                              "--out", str(work / "grades"), "--timeout", str(timeout),
                              "--workers", str(workers), "--memory-mb", str(memory_mb)],
                             cwd=work, env=env, capture_output=True, text=True)
        if run.returncode:
            raise RuntimeError(f"grading failed:\n{run.stdout}\n{run.stderr}")
        shutil.rmtree(grades, ignore_errors=True)
        shutil.copytree(work / "grades", grades)
    return grades


def student_rows(grades: Path) -> list[dict]:
    """scores.csv with a ``student`` column (the first folder of each submission's path)."""
    with open(grades / "scores.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    return [{"student": r["submission"].split("/")[0], **r} for r in rows]


def give_back(rows: list[dict], grades: Path, homes: dict[str, Path]) -> list[Path]:
    """Write each student's feedback into their home, owned by them (mode 600)."""
    written = []
    for r in rows:
        home = homes.get(r["student"])
        if home is None:
            continue
        account = pwd.getpwnam(r["student"])
        text = (grades / "feedback" / r["submission"]).with_suffix(".txt").read_text()
        folder = home / "feedback"
        folder.mkdir(exist_ok=True)
        target = folder / f"{r['assignment']}.txt"
        target.write_text(text)
        for path in (folder, target):
            os.chown(path, account.pw_uid, account.pw_gid)
        os.chmod(target, 0o600)
        written.append(target)
    return written


def exercise_table(rows: list[dict]) -> list[dict]:
    """Per exercise: students graded, mean score, score distribution, how many lost points."""
    columns = [c for c in (rows[0] if rows else {}) if ":" in c]
    table = []
    for column in columns:
        scores = [float(r[column]) for r in rows if r.get(column) not in ("", None)]
        best = max(scores, default=0.0)
        table.append({"exercise": column, "graded": len(scores),
                      "mean": round(sum(scores) / len(scores), 3) if scores else "",
                      "distribution": " ".join(f"{s:g}:{n}" for s, n in sorted(Counter(scores).items())),
                      "lost_points": sum(s < best for s in scores) if best else len(scores)})
    return sorted(table, key=lambda t: -t["lost_points"])


def write_tables(rows: list[dict], grades: Path) -> list[dict]:
    table = exercise_table(rows)
    for name, data in (("students.csv", rows), ("exercises.csv", table)):
        with open(grades / name, "w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=list(data[0]) if data else ["student"])
            writer.writeheader()
            writer.writerows(data)
    return table


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--roster", type=Path, default=ROOT / "hub" / "roster.csv")
    parser.add_argument("--homes", type=Path, default=None,
                        help="folder of the homes (default: each account's home)")
    parser.add_argument("--out", type=Path, default=ROOT / "artifacts" / "submissions")
    parser.add_argument("--assignments", nargs="*", default=None,
                        help="the assignments (notebook stems) to collect; default: every one")
    parser.add_argument("--grade", action="store_true")
    parser.add_argument("--autograders", type=Path, default=ROOT / "artifacts" / "autograder")
    parser.add_argument("--grades", type=Path, default=ROOT / "artifacts" / "grades")
    parser.add_argument("--grader", default="ilgrader")
    parser.add_argument("--python", default="/srv/ilcourse-hub/env/bin/python",
                        help="a Python every account can run, with otter (the hub's env)")
    parser.add_argument("--timeout", type=float, default=600)
    parser.add_argument("--memory-mb", type=int, default=4096)
    args = parser.parse_args(argv)
    students = [n for n, role in read_roster(args.roster).items() if role == "student"]
    homes = {s: (args.homes / s if args.homes else Path(pwd.getpwnam(s).pw_dir)) for s in students}
    copied = collect(students, homes, args.out, args.assignments or None)
    print(f"collected {sum(map(len, copied.values()))} notebook(s) of {len(students)} student(s) "
          f"-> {args.out}")
    if args.grade:
        grade_as(args.grader, args.out, args.autograders, args.grades, args.python,
                 timeout=args.timeout, memory_mb=args.memory_mb)
        rows = student_rows(args.grades)
        give_back(rows, args.grades, homes)
        for t in write_tables(rows, args.grades):
            print(f"{t['exercise']}: mean {t['mean']}, scores {t['distribution']}, "
                  f"{t['lost_points']} lost points")
    return 0


if __name__ == "__main__":
    sys.exit(main())
