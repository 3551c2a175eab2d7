"""`make hub` end to end: a JupyterHub on loopback, five students as five OS users, each working in
their own server on the real student course tree, collected, graded as an unprivileged user,
isolated, capped and cleaned up.

One hub for the module (hub/hub.py, hub/jupyterhub_config.py), on ports the test picks, in a
temporary folder: the hub's state (database, secrets, and the instructor's side of the release:
solutions and autograders, mode 700), the published student tree (a git repository) and the homes.
The student tree is what `make student-repo DEST=dir` writes (grading/release.py --student-repo,
the command the Makefile runs, every notebook of notebooks/), built while the hub starts. Every
request goes to 127.0.0.1. The five students answer the exercises of two real notebooks (00's
and 01's, one exercise each, the course's two cheapest to run and grade) with the course's own
right and wrong answers (grading/right_answers/, grading/wrong_answers/): both right; the first
only; the second only; nothing; a wrong answer plus a cell that raises. They save them through
their own server's contents API with their own token and run them in their own kernel; the
real grader (otter's autograders of that release) scores them.
"""

import json
import os
import runpy
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
import urllib.error
import urllib.parse
import urllib.request
import uuid
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import nbformat
import psutil
import pytest
from conftest import load_grading_module, skip_or_fail

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "hub"))

pytestmark = pytest.mark.integration

if os.geteuid() != 0:
    skip_or_fail("the hub test creates OS accounts: it must run as root")
if not (ROOT / "hub" / "node_modules" / ".bin" / "configurable-http-proxy").exists():
    skip_or_fail("configurable-http-proxy is not installed (cd hub && npm ci)")
for tool in ("useradd", "userdel", "prlimit", "setpriv", "git"):
    if shutil.which(tool) is None:
        skip_or_fail(f"{tool} is not installed")
try:
    import jupyterhub  # noqa: F401
    import nbgitpuller  # noqa: F401
    import otter  # noqa: F401 - the release and the grader
    import tornado.websocket  # noqa: F401 - hub/kernel_client.py drives kernels with it
except ImportError:
    skip_or_fail("jupyterhub / nbgitpuller / otter are not installed "
                 "(pip install -r requirements/hub.txt, pip install -e '.[grading]')")

import cgroup  # noqa: E402 - hub/cgroup.py
import collect as collect_py  # noqa: E402 - hub/collect.py
from kernel_client import Kernel, request  # noqa: E402 - hub/kernel_client.py

import hub as hub_py  # noqa: E402 - hub/hub.py

grade_py = load_grading_module("grade")

# Time limits are generous (a loaded machine is slow); they bound a hang, they time nothing.
MEM_MB = 4096  # a student's cap in the test (make hub's default): torch's kernel fits in it
GRADE_MB = 4096  # make grade's default limit per submission (otter's kernel needs more than 1.5 GB)
# The two exercises, in the order of a score vector: (notebook stem, question name).
EXERCISES = [("00_welcome", "train_linear_bc"), ("01_tasks_and_experts", "forward_recursion")]
STEMS = [stem for stem, _ in EXERCISES]


def course_answers(kind: str, stem: str, question: str) -> dict[str, str]:
    """{label: the complete answer cell} of grading/<kind>_answers/<stem>.py for one question."""
    module = runpy.run_path(str(ROOT / "grading" / f"{kind}_answers" / f"{stem}.py"))
    return module[f"{kind.upper()}_ANSWERS"][question]


RIGHT = {stem: next(iter(course_answers("right", stem, q).values())) for stem, q in EXERCISES}
# A wrong answer of the first exercise that does not call the package (its own class of mistake).
WRONG_LABEL, WRONG_FIRST = next((label, source) for label, source in course_answers(
    "wrong", *EXERCISES[0]).items() if label.startswith("[missing-term]"))
# student index -> ({stem: answer cell}, an extra cell after the set-up cell)
PLANS = [({STEMS[0]: RIGHT[STEMS[0]], STEMS[1]: RIGHT[STEMS[1]]}, None),
         ({STEMS[0]: RIGHT[STEMS[0]]}, None),
         ({STEMS[1]: RIGHT[STEMS[1]]}, None),
         ({}, None),
         ({STEMS[0]: WRONG_FIRST}, "raise RuntimeError('a cell that raises')")]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def answer_cell(nb) -> int:
    """The index of the exercise's answer cell in a student notebook: the cell that defines the
    function the course's right answer defines."""
    function = next(line.split("(")[0][4:] for line in RIGHT[nb.metadata["otter"]["assignment_name"]]
                    .splitlines() if line.startswith("def "))
    (index,) = [i for i, c in enumerate(nb.cells)
                if c.cell_type == "code" and c.source.lstrip().startswith(f"def {function}(")]
    return index


def answered(student: dict, answer: str | None, extra_cell=None) -> nbformat.NotebookNode:
    """The student's notebook with its answer cell replaced by ``answer`` (None: left as
    released) and ``extra_cell`` inserted right after the set-up cell."""
    nb = nbformat.from_dict(student)
    if answer is not None:
        nb.cells[answer_cell(nb)].source = answer
    if extra_cell:
        setup = next(i for i, c in enumerate(nb.cells) if c.cell_type == "code")
        nb.cells.insert(setup + 1, nbformat.v4.new_code_cell(extra_cell))
    return nb


def cells_to_run(nb) -> list[str]:
    """The code cells a student runs for the exercise: from the top to its last check."""
    code = [c.source for c in nb.cells if c.cell_type == "code"]
    last = max(i for i, source in enumerate(code) if "grader.check(" in source)
    return code[:last + 1]


@pytest.fixture(scope="module")
def hub():
    """The running hub, its users with their tokens and running servers; everything removed after."""
    started = time.time()
    cpu0 = psutil.Process().cpu_times()
    base = Path(tempfile.mkdtemp(prefix="ilcourse-hub-test-"))
    os.chmod(base, 0o711)
    state, public, homes = base / "state", base / "public", base / "homes"
    state.mkdir(mode=0o700)
    public.mkdir()
    prefix = "t" + uuid.uuid4().hex[:6]
    students = [f"{prefix}s{i}" for i in range(5)]
    instructor = f"{prefix}i"
    tag = uuid.uuid4().hex
    procs, hub_proc = [], None
    try:
        # The instructor's side: `make student-repo`'s release (solutions, autograders) stays in
        # state/; the student tree it writes is published once it is done. It runs while the hub
        # starts and the servers spawn (otter assign on every exercise notebook takes a while).
        release, tree = state / "release", state / "tree"
        releasing = subprocess.Popen(
            [sys.executable, str(ROOT / "grading" / "release.py"), "--notebooks",
             str(ROOT / "notebooks"), "--out", str(release), "--workers", "2", "--student-repo",
             str(tree)], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
            env=os.environ | {"MPLBACKEND": "Agg", "OMP_NUM_THREADS": "1"})
        procs.append(releasing)
        roster = {**dict.fromkeys(students, "student"), instructor: "instructor"}
        with open(state / "roster.csv", "w") as f:
            f.write("username,role\n" + "".join(f"{n},{r}\n" for n, r in roster.items()))
        roster = hub_py.read_roster(state / "roster.csv")
        hub_py.create_accounts(roster, homes, state)
        repo = public / "course"  # published below, once the release has written the tree
        hub_py.trust_repo(roster, repo)
        env = hub_py.build_env(public / "env", "overlay")
        url = f"http://127.0.0.1:{free_port()}"
        settings = hub_py.hub_settings(
            {"url": url, "hub_port": free_port(), "proxy_api_port": free_port(), "mem_mb": MEM_MB,
             # The servers get only what Spawner.environment lists: the test's tag, and the
             # session's (tests/leftovers.py) so that its check sees them too.
             "environment": {"ILCOURSE_HUB_TEST": tag, **{k: v for k, v in os.environ.items()
                                                          if k == "ILCOURSE_TEST_SESSION"}},
             "start_timeout": 300},
            roster, state, repo, env)
        cmd, environ = hub_py.hub_command(state, settings)
        log = open(base / "hub.log", "w")
        hub_proc = subprocess.Popen(cmd, env=environ | {"ILCOURSE_HUB_TEST": tag}, cwd=state,
                                    stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
        token = settings["service_token"]
        deadline = time.time() + 180
        while True:
            try:
                request(f"{url}/hub/api/", token, timeout=5)
                break
            except (urllib.error.URLError, ConnectionError, OSError):
                assert hub_proc.poll() is None and time.time() < deadline, (
                    (base / "hub.log").read_text()[-4000:])
                time.sleep(0.5)
        print(f"hub up after {time.time() - started:.0f} s")
        # The roster's names are the hub's users from its start: nobody else can be added.
        assert set(students) <= {u["name"] for u in request(f"{url}/hub/api/users", token)}

        def spawn(name):
            try:
                request(f"{url}/hub/api/users/{name}/server", token, "POST", {}, timeout=300)
            except urllib.error.HTTPError as err:
                assert err.code in (201, 202), err.read().decode()
            deadline = time.time() + 300
            while time.time() < deadline:
                user = request(f"{url}/hub/api/users/{name}", token)
                if user["servers"].get("", {}).get("ready"):
                    return request(f"{url}/hub/api/users/{name}/tokens", token, "POST",
                                   {"expires_in": 3600, "note": "test"})["token"]
                time.sleep(1)
            raise AssertionError(f"{name}'s server did not start:\n"
                                 + (base / "hub.log").read_text()[-4000:])

        with ThreadPoolExecutor(max_workers=5) as pool:  # every server starts at the same time
            tokens = dict(zip(students, pool.map(spawn, students)))
        print(f"5 servers up after {time.time() - started:.0f} s")
        output, _ = releasing.communicate(timeout=1800)
        assert releasing.returncode == 0, output[-4000:]
        assert (tree / ".ilcourse-student-tree").is_file(), "not make student-repo's tree"
        hub_py.publish_tree(tree, repo, "the release")
        print(f"released after {time.time() - started:.0f} s")
        yield {"url": url, "token": token, "students": students, "instructor": instructor,
               "tokens": tokens, "state": state, "homes": homes, "repo": repo, "env": env,
               "release": release, "tag": tag, "base": base, "proc": hub_proc,
               "started": started, "cpu0": cpu0, "settings": settings}
    finally:
        if hub_proc is not None and hub_proc.poll() is None:
            os.killpg(hub_proc.pid, signal.SIGTERM)
            try:
                hub_proc.wait(timeout=60)
            except subprocess.TimeoutExpired:
                os.killpg(hub_proc.pid, signal.SIGKILL)
        for p in procs:
            if p.poll() is None:
                p.kill()
                p.wait()
        left = hub_py.remove_accounts([*students, instructor, f"{prefix}g"])
        shutil.rmtree(base, ignore_errors=True)
        leftover = [n for n in left if subprocess.run(["id", n], capture_output=True).returncode == 0]
        assert not leftover, f"test accounts left behind: {leftover}"


def server(hub, name):
    return f"{hub['url']}/user/{name}"


def pull(hub, name):
    """nbgitpuller's own API (what the printed link's page calls): clone, or merge the upstream."""
    query = urllib.parse.urlencode({"repo": str(hub["repo"]), "branch": "main",
                                    "targetpath": collect_py.TREE})
    req = urllib.request.Request(f"{server(hub, name)}/git-pull/api?{query}",
                                 headers={"Authorization": f"token {hub['tokens'][name]}"})
    with urllib.request.urlopen(req, timeout=300) as r:
        events = [json.loads(line[5:]) for line in r.read().decode().splitlines()
                  if line.startswith("data:")]
    assert events and events[-1]["phase"] == "finished", events[-3:]
    return events


def nb_path(stem: str) -> str:
    """A notebook's path in a student's home (where nbgitpuller puts the tree)."""
    return f"{collect_py.TREE}/notebooks/{stem}.ipynb"


@pytest.fixture(scope="module")
def worked(hub):
    """Each student pulls, answers through their own contents API and runs it in their own kernel
    (one kernel per notebook, as JupyterLab opens one per notebook)."""
    def work(i, name):
        pull(hub, name)
        token = hub["tokens"][name]
        answers, extra = PLANS[i]
        kernels, statuses = {}, {}
        for stem in STEMS:
            api = f"{server(hub, name)}/api/contents/{nb_path(stem)}"
            nb = answered(request(api, token)["content"], answers.get(stem),
                          extra if stem in answers else None)
            request(api, token, "PUT", {"type": "notebook", "format": "json", "content": nb})
            kernels[stem] = Kernel(server(hub, name), token, nb_path(stem))
            statuses[stem] = [kernels[stem].run(source, timeout=900)["status"]
                              for source in cells_to_run(nb)]
        return kernels, statuses

    with ThreadPoolExecutor(max_workers=5) as pool:
        done = list(pool.map(work, range(5), hub["students"]))
    print(f"5 students worked after {time.time() - hub['started']:.0f} s")
    return {name: {"kernels": k, "statuses": s} for name, (k, s) in zip(hub["students"], done)}


def test_hub_listens_on_loopback_and_the_roster_is_the_only_way_in(hub):
    assert hub["settings"]["url"].startswith("http://127.0.0.1:")
    procs = [psutil.Process(hub["proc"].pid), *psutil.Process(hub["proc"].pid).children(True)]
    listening = [c for p in procs for c in p.net_connections("inet")
                 if c.status == psutil.CONN_LISTEN]
    assert listening and all(c.laddr.ip in ("127.0.0.1", "::1") for c in listening), listening
    with pytest.raises(urllib.error.HTTPError) as err:  # a name outside the roster
        request(f"{hub['url']}/hub/api/users", hub["token"], "POST",
                {"usernames": [f"{hub['students'][0]}x"]})
    assert err.value.code == 400
    # A student's token opens their own server only.
    a, b = hub["students"][:2]
    with pytest.raises(urllib.error.HTTPError) as err:
        request(f"{server(hub, b)}/api/contents", hub["tokens"][a])
    assert err.value.code in (403, 404)
    # The instructor (the roster's staff) opens a student's server.
    staff = request(f"{hub['url']}/hub/api/users/{hub['instructor']}/tokens", hub["token"], "POST",
                    {"expires_in": 600})["token"]
    assert request(f"{server(hub, b)}/api/contents", staff)["type"] == "directory"


def test_each_student_runs_as_their_own_os_user_with_limits(hub):
    for name in hub["students"]:
        user = request(f"{hub['url']}/hub/api/users/{name}", hub["token"])
        pid = user["servers"][""]["state"]["pid"] if "state" in user["servers"][""] else None
        found = [p for p in psutil.process_iter(["username", "environ"])
                 if p.info["username"] == name
                 and (p.info["environ"] or {}).get("ILCOURSE_HUB_TEST") == hub["tag"]]
        assert found, f"no process of {name} carries the test's tag (pid {pid})"
        for p in found:
            if hub["settings"]["cgroup"]:  # a writable cgroup v2: memory.max of their own cgroup
                group = Path(hub["settings"]["cgroup"]) / name
                assert f"/{name}\n" in Path(f"/proc/{p.pid}/cgroup").read_text()
                assert int((group / "memory.max").read_text()) == MEM_MB * 2**20
            else:  # the fallback, and why (hub/cgroup.py: this machine has no writable v2 memory)
                assert hub["settings"]["cgroup_why"] == cgroup.find()[1]
                limits = Path(f"/proc/{p.pid}/limits").read_text().splitlines()
                (address_space,) = [line.split()[4] for line in limits if "address space" in line]
                assert int(address_space) == MEM_MB * 2**20, limits
            assert p.environ()["OMP_NUM_THREADS"] == "1"
        assert oct(os.stat(hub["homes"] / name).st_mode & 0o777) == "0o700"


def test_the_students_pulled_make_student_repos_tree(hub, worked):
    """What nbgitpuller brought into each home is the student tree, notebook for notebook."""
    published = sorted(p.name for p in (hub["repo"] / "notebooks").glob("*.ipynb"))
    assert published == sorted(p.name for p in (ROOT / "notebooks").glob("*.ipynb"))
    for name in hub["students"]:
        home = hub["homes"] / name / collect_py.TREE
        assert sorted(p.name for p in (home / "notebooks").glob("*.ipynb")) == published
        assert (home / ".ilcourse-student-tree").is_file()
        assert not (home / "grading").exists(), "an instructor folder reached a student"


def test_answers_saved_by_each_student_and_run_in_their_kernel(hub, worked):
    for i, name in enumerate(hub["students"]):
        answers, extra = PLANS[i]
        for stem in STEMS:
            path = hub["homes"] / name / nb_path(stem)
            assert path.owner() == name, "the student's server, not root, wrote the notebook"
            statuses = worked[name]["statuses"][stem]
            if extra and stem in answers:  # the cell that raises
                assert "error" in statuses
            elif stem in answers:
                assert set(statuses) == {"ok"}, (name, stem, statuses)
            else:  # unanswered: the exercise's function body is `...`; its checks fail, not crash
                assert statuses[0] == "ok", (name, stem, statuses)


def test_isolation_from_a_students_kernel(hub, worked):
    a, b = hub["students"][:2]
    stem = STEMS[0]
    kernel = worked[a]["kernels"][stem]
    targets = {"b_notebook": hub["homes"] / b / nb_path(stem),
               "hub_db": hub["state"] / "jupyterhub.sqlite",
               "solutions": hub["release"] / "otter" / stem / "autograder" / f"{stem}.ipynb",
               "autograder": hub["release"] / "autograder" / f"{stem}.zip"}
    for what, path in targets.items():
        assert path.exists(), what
        reply = kernel.run(f"open({str(path)!r}, 'rb').read(1)")
        assert reply["ename"] == "PermissionError", (what, reply)
    own = kernel.run(f"print(len(open({str(hub['homes'] / a / nb_path(stem))!r}).read()) > 0)")
    assert own["status"] == "ok" and own["stdout"].strip() == "True", own


def test_memory_cap_fails_one_kernel_and_the_others_keep_running(hub, worked):
    a = hub["students"][0]
    kernel = worked[a]["kernels"][STEMS[0]]
    if hub["settings"]["cgroup"]:  # past memory.max the kernel's allocation is OOM-killed
        events = Path(hub["settings"]["cgroup"]) / a / "memory.events"
        before = int(dict(line.split() for line in events.read_text().splitlines())["oom_kill"])
        try:
            kernel.run(f"x = bytearray({2 * MEM_MB} * 2**20); x[::4096] = b'1' * len(x[::4096])",
                       timeout=60)
        except Exception:  # noqa: BLE001 - the killed kernel's websocket may just close
            pass
        after = int(dict(line.split() for line in events.read_text().splitlines())["oom_kill"])
        assert after > before, "memory.max did not stop the allocation"
        kernel = worked[a]["kernels"][STEMS[1]]  # A's other kernel; the killed one restarts
    else:  # past the address-space cap the allocation fails inside the kernel
        big = kernel.run(f"x = bytearray({2 * MEM_MB} * 2**20)")
        assert big["ename"] == "MemoryError", big
    assert kernel.run("print(6 * 7)")["stdout"].strip() == "42"  # A's kernel lives on
    for name in hub["students"][1:]:
        assert worked[name]["kernels"][STEMS[0]].run("print(6 * 7)")["stdout"].strip() == "42"


def grade(hub, students, out: Path, grader: str, assignments=STEMS) -> dict[str, dict]:
    """make collect's steps for these students and assignments: the rows, and {student: scores}
    (the notebooks' rows of a student merged into one)."""
    homes = {s: hub["homes"] / s for s in students}
    collect_py.collect(students, homes, out / "submissions", assignments=assignments)
    collect_py.grade_as(grader, out / "submissions", hub["release"] / "autograder",
                        out / "grades", str(hub["env"] / "bin" / "python"), timeout=900,
                        memory_mb=GRADE_MB, extra_env={"ILCOURSE_HUB_TEST": hub["tag"]})
    rows = collect_py.student_rows(out / "grades")
    merged = {}
    for row in rows:
        merged.setdefault(row["student"], {}).update(
            {k: v for k, v in row.items() if ":" in k and v not in ("", None)})
    return {"rows": rows, "merged": merged}


@pytest.fixture(scope="module")
def graded(hub, worked):
    out = Path(tempfile.mkdtemp(prefix="ilcourse-hub-grades-", dir=hub["base"]))
    grader = hub["students"][0][:7] + "g"
    result = grade(hub, hub["students"], out, grader)
    homes = {s: hub["homes"] / s for s in hub["students"]}
    feedback = collect_py.give_back(result["rows"], out / "grades", homes)
    table = collect_py.write_tables(result["rows"], out / "grades")
    print(f"graded after {time.time() - hub['started']:.0f} s")
    return {"rows": result["merged"], "feedback": feedback, "table": table, "out": out,
            "grader": grader, "homes": homes}


def scores(row) -> tuple[float, float]:
    return tuple(float(row.get(f"{stem}:{question}", 0.0)) for stem, question in EXERCISES)


def test_collect_and_grade_each_row_is_what_that_student_did(hub, graded):
    """The real grader's scores, per student, follow what that student did."""
    full = [grade_py.exercises_of(hub["release"] / "autograder" / f"{stem}.zip")[question]
            for stem, question in EXERCISES]
    assert all(points > 0 for points in full), full
    expected = [(full[0], full[1]), (full[0], 0.0), (0.0, full[1]), (0.0, 0.0)]
    assert set(graded["rows"]) == set(hub["students"])
    got = {name: scores(graded["rows"][name]) for name in hub["students"]}
    for name, vector in zip(hub["students"], expected):
        assert got[name] == vector, (name, graded["rows"][name])
    # The wrong answer (a class of mistake the exercise's hidden tests are written to catch)
    # loses points on the first exercise; the second was left unanswered.
    wrong = got[hub["students"][4]]
    assert wrong[0] < full[0] and wrong[1] == 0.0, (WRONG_LABEL, wrong)
    assert len(set(got.values()) - {(0.0, 0.0)}) == 3  # right/right, right/none, none/right
    for path in graded["feedback"]:
        assert path.owner() == path.parents[1].name
        assert any(question in path.read_text() for _, question in EXERCISES)
    table = {t["exercise"]: t for t in graded["table"]}
    for stem, question in EXERCISES:  # each exercise: three students of five lost points on it
        assert table[f"{stem}:{question}"]["lost_points"] == 3, table


def test_an_upstream_edit_is_merged_and_the_answer_survives(hub, graded):
    """The instructor edits the answered notebook itself (its prompt and a distant cell) and
    commits; the student's next pull keeps the answer, brings the edit, and the grade is the same."""
    name, stem = hub["students"][0], STEMS[0]
    upstream = hub["repo"] / "notebooks" / f"{stem}.ipynb"
    nb = nbformat.read(upstream, as_version=4)
    answer = answer_cell(nb)
    prompt = max(i for i, c in enumerate(nb.cells[:answer]) if c.cell_type == "markdown")
    nb.cells[prompt].source += "\n\nA clarified prompt."
    nb.cells[-1].source += "\n\nA distant edit, far from every answer."
    distant = nb.cells[-1].source
    nbformat.write(nb, upstream)
    git = ["git", "-C", str(hub["repo"]), "-c", "user.name=t", "-c", "user.email=t@localhost"]
    subprocess.run([*git, "commit", "-qam", "an edit"], check=True)
    subprocess.run(["chmod", "-R", "a+rX", str(hub["repo"])], check=True)
    pull(hub, name)
    merged = nbformat.read(hub["homes"] / name / nb_path(stem), as_version=4)
    nbformat.validate(merged)
    sources = [c.source for c in merged.cells]
    assert RIGHT[stem] in sources, "the answer was lost"
    assert distant in sources, "the distant upstream edit did not arrive"
    regraded = grade(hub, [name], graded["out"] / "regrade", graded["grader"], [stem])
    key = f"{stem}:{EXERCISES[0][1]}"
    assert float(regraded["merged"][name][key]) == float(graded["rows"][name][key])


def test_stopping_the_hub_leaves_no_process_of_the_test_users(hub, graded):
    """Runs last in this file: it stops the hub."""
    users = set(hub["students"]) | {hub["instructor"], graded["grader"]}
    os.killpg(hub["proc"].pid, signal.SIGTERM)
    hub["proc"].wait(timeout=60)
    deadline, left = time.time() + 20, None
    while time.time() < deadline:
        left = [p for p in psutil.process_iter(["username", "environ", "cmdline"])
                if p.info["username"] in users
                or (p.info["environ"] or {}).get("ILCOURSE_HUB_TEST") == hub["tag"]]
        if not left:
            break
        time.sleep(0.5)
    assert not left, [(p.pid, p.info["username"], p.info["cmdline"]) for p in left]
    cpu = psutil.Process().cpu_times()
    children = sum(cpu[2:4]) - sum(hub["cpu0"][2:4])
    print(f"hub test: {time.time() - hub['started']:.0f} s wall, "
          f"{cpu.user + cpu.system - hub['cpu0'].user - hub['cpu0'].system + children:.0f} s CPU")
