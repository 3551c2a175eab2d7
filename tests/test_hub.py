"""`make hub` end to end: a JupyterHub on loopback, five students as five OS users, each working in
their own server, collected, graded as an unprivileged user, isolated, capped and cleaned up.

One hub for the module (hub/hub.py, hub/jupyterhub_config.py), on ports the test picks, in a
temporary folder: the hub's state (database, secrets, the instructor's solutions and autograder,
mode 700), the published student tree (a git repository) and the homes. The student tree is the
release of the grading fixture (tests/fixtures/grading), two numpy exercises, so kernels start in
seconds. Every request goes to 127.0.0.1. The five students answer differently (both exercises
right; the first only; the second only; nothing; a wrong answer plus a cell that raises), through
their own server's contents API with their own token, and run the notebook in their own kernel.
"""

import json
import os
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
from conftest import skip_or_fail

ROOT = Path(__file__).resolve().parents[1]
FIXTURES = ROOT / "tests" / "fixtures" / "grading"
FIXTURE = FIXTURES / "grading_fixture.ipynb"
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
    import tornado.websocket  # noqa: F401 - hub/kernel_client.py drives kernels with it
except ImportError:
    skip_or_fail("jupyterhub / nbgitpuller are not installed (pip install -r requirements/hub.txt)")

import collect as collect_py  # noqa: E402 - hub/collect.py
from kernel_client import Kernel, request  # noqa: E402 - hub/kernel_client.py

import hub as hub_py  # noqa: E402 - hub/hub.py

MEM_MB = 3000  # a student's cap in the test: the fixture's kernel (numpy, otter) fits in it
GRADE_MB = 4096  # make grade's default limit per submission (otter's kernel needs more than 1.5 GB)
RIGHT = {
    "discounted_return": "return float(np.sum(gamma ** np.arange(len(rewards)) * np.asarray(rewards, "
                         "float)))",
    "squared_error": "return float(((np.asarray(target) - np.asarray(pred)) ** 2).sum(axis=1).mean())",
}
WRONG = {"discounted_return": "return float(np.sum(rewards))"}
# student index -> (answers, an extra cell after the set-up cell)
PLANS = [(RIGHT, None), ({"discounted_return": RIGHT["discounted_return"]}, None),
         ({"squared_error": RIGHT["squared_error"]}, None), ({}, None),
         (WRONG, "raise RuntimeError('a cell that raises')")]
EXPECTED = [(2, 2), (2, 0), (0, 2), (0, 0), (0, 0)]  # (discounted_return, squared_error) points


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def answered(student: dict, answers: dict, extra_cell=None) -> nbformat.NotebookNode:
    nb = nbformat.from_dict(student)
    for cell in nb.cells:
        for function, body in answers.items():
            if cell.cell_type == "code" and cell.source.startswith(f"def {function}("):
                cell.source = cell.source.replace("\n    ...", "\n    " + body)
    if extra_cell:
        nb.cells.insert(3, nbformat.v4.new_code_cell(extra_cell))
    return nb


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
        # The instructor's side: the release of the fixture (solutions, autograder) stays in state/.
        # It runs while the hub starts (otter assign takes a while); the tree is published after.
        release = state / "release"
        releasing = subprocess.Popen(
            [sys.executable, str(ROOT / "grading" / "release.py"), "--notebooks", str(FIXTURES),
             "--out", str(release), "--right-answers", str(FIXTURES / "right_answers")],
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        procs.append(releasing)
        shutil.copy(FIXTURE, state / "solutions.ipynb")
        tree = state / "tree"
        (tree / "notebooks").mkdir(parents=True)
        (tree / "README.md").write_text("The course, as students get it.\n")
        roster = {**dict.fromkeys(students, "student"), instructor: "instructor"}
        with open(state / "roster.csv", "w") as f:
            f.write("username,role\n" + "".join(f"{n},{r}\n" for n, r in roster.items()))
        roster = hub_py.read_roster(state / "roster.csv")
        hub_py.create_accounts(roster, homes, state)
        repo = hub_py.publish_tree(tree, public / "course")
        hub_py.trust_repo(roster, repo)
        env = hub_py.build_env(public / "env", "overlay")
        url = f"http://127.0.0.1:{free_port()}"
        settings = hub_py.hub_settings(
            {"url": url, "hub_port": free_port(), "proxy_api_port": free_port(), "mem_mb": MEM_MB,
             # The servers get only what Spawner.environment lists: the test's tag, and the
             # session's (tests/leftovers.py) so that its check sees them too.
             "environment": {"ILCOURSE_HUB_TEST": tag, **{k: v for k, v in os.environ.items()
                                                          if k == "ILCOURSE_TEST_SESSION"}},
             "start_timeout": 150},
            roster, state, repo, env)
        cmd, environ = hub_py.hub_command(state, settings)
        log = open(base / "hub.log", "w")
        hub_proc = subprocess.Popen(cmd, env=environ | {"ILCOURSE_HUB_TEST": tag}, cwd=state,
                                    stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
        token = settings["service_token"]
        deadline = time.time() + 90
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
                request(f"{url}/hub/api/users/{name}/server", token, "POST", {}, timeout=180)
            except urllib.error.HTTPError as err:
                assert err.code in (201, 202), err.read().decode()
            deadline = time.time() + 180
            while time.time() < deadline:
                user = request(f"{url}/hub/api/users/{name}", token)
                if user["servers"].get("", {}).get("ready"):
                    return request(f"{url}/hub/api/users/{name}/tokens", token, "POST",
                                   {"expires_in": 900, "note": "test"})["token"]
                time.sleep(1)
            raise AssertionError(f"{name}'s server did not start:\n"
                                 + (base / "hub.log").read_text()[-4000:])

        with ThreadPoolExecutor(max_workers=5) as pool:  # every server starts at the same time
            tokens = dict(zip(students, pool.map(spawn, students)))
        print(f"5 servers up after {time.time() - started:.0f} s")
        output, _ = releasing.communicate(timeout=300)
        assert releasing.returncode == 0, output
        shutil.copy(release / "student" / FIXTURE.name, tree / "notebooks" / FIXTURE.name)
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
    with urllib.request.urlopen(req, timeout=120) as r:
        events = [json.loads(line[5:]) for line in r.read().decode().splitlines()
                  if line.startswith("data:")]
    assert events and events[-1]["phase"] == "finished", events[-3:]
    return events


NB_PATH = f"{collect_py.TREE}/notebooks/{FIXTURE.name}"


@pytest.fixture(scope="module")
def worked(hub):
    """Each student pulls, answers through their own contents API and runs it in their own kernel."""
    def work(i, name):
        pull(hub, name)
        token, api = hub["tokens"][name], f"{server(hub, name)}/api/contents/{NB_PATH}"
        model = request(api, token)
        answers, extra = PLANS[i]
        nb = answered(model["content"], answers, extra)
        request(api, token, "PUT", {"type": "notebook", "format": "json", "content": nb})
        kernel = Kernel(server(hub, name), token, NB_PATH)
        statuses = [kernel.run(c.source)["status"] for c in nb.cells if c.cell_type == "code"]
        return kernel, statuses

    with ThreadPoolExecutor(max_workers=5) as pool:
        done = list(pool.map(work, range(5), hub["students"]))
    return {name: {"kernel": k, "statuses": s} for name, (k, s) in zip(hub["students"], done)}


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
            limits = Path(f"/proc/{p.pid}/limits").read_text().splitlines()
            (address_space,) = [line.split()[4] for line in limits if "address space" in line]
            assert int(address_space) == MEM_MB * 2**20, limits
            assert p.environ()["OMP_NUM_THREADS"] == "1"
        assert oct(os.stat(hub["homes"] / name).st_mode & 0o777) == "0o700"


def test_answers_saved_by_each_student_and_run_in_their_kernel(hub, worked):
    for i, name in enumerate(hub["students"]):
        path = hub["homes"] / name / NB_PATH
        assert path.owner() == name, "the student's server, not root, wrote the notebook"
        statuses = worked[name]["statuses"]
        if PLANS[i][1]:  # the cell that raises
            assert "error" in statuses
        else:
            assert set(statuses) == {"ok"}, statuses


def test_isolation_from_a_students_kernel(hub, worked):
    a, b = hub["students"][:2]
    kernel = worked[a]["kernel"]
    targets = {"b_notebook": hub["homes"] / b / NB_PATH, "hub_db": hub["state"] / "jupyterhub.sqlite",
               "solutions": hub["state"] / "solutions.ipynb",
               "autograder": hub["release"] / "autograder" / f"{FIXTURE.stem}.zip"}
    for what, path in targets.items():
        assert path.exists(), what
        reply = kernel.run(f"open({str(path)!r}, 'rb').read(1)")
        assert reply["ename"] == "PermissionError", (what, reply)
    own = kernel.run(f"print(len(open({str(hub['homes'] / a / NB_PATH)!r}).read()) > 0)")
    assert own["status"] == "ok" and own["stdout"].strip() == "True", own


def test_memory_cap_fails_one_kernel_and_the_others_keep_running(hub, worked):
    a, b = hub["students"][:2]
    big = kernel_reply = worked[a]["kernel"].run(f"x = bytearray({2 * MEM_MB} * 2**20)")
    assert big["ename"] == "MemoryError", kernel_reply
    assert worked[a]["kernel"].run("print(6 * 7)")["stdout"].strip() == "42"  # A's kernel lives
    for name in hub["students"][1:]:
        assert worked[name]["kernel"].run("print(6 * 7)")["stdout"].strip() == "42"
    assert b


@pytest.fixture(scope="module")
def graded(hub, worked, tmp_path_factory):
    out = Path(tempfile.mkdtemp(prefix="ilcourse-hub-grades-", dir=hub["base"]))
    homes = {s: hub["homes"] / s for s in hub["students"]}
    collect_py.collect(hub["students"], homes, out / "submissions")
    grader = hub["students"][0][:7] + "g"
    python = str(hub["env"] / "bin" / "python")
    collect_py.grade_as(grader, out / "submissions", hub["release"] / "autograder", out / "grades",
                        python, timeout=120, memory_mb=GRADE_MB,
                        extra_env={"ILCOURSE_HUB_TEST": hub["tag"]})
    rows = collect_py.student_rows(out / "grades")
    feedback = collect_py.give_back(rows, out / "grades", homes)
    table = collect_py.write_tables(rows, out / "grades")
    return {"rows": {r["student"]: r for r in rows}, "feedback": feedback, "table": table,
            "out": out, "grader": grader, "homes": homes}


def scores(row):
    return (float(row[f"{FIXTURE.stem}:discounted_return"]), float(row[f"{FIXTURE.stem}:squared_error"]))


def test_collect_and_grade_each_row_is_what_that_student_did(hub, graded):
    assert set(graded["rows"]) == set(hub["students"])
    for name, expected in zip(hub["students"], EXPECTED):
        assert scores(graded["rows"][name]) == expected, (name, graded["rows"][name])
    for path in graded["feedback"]:
        assert path.owner() == path.parents[1].name
        assert "discounted_return" in path.read_text()
    table = {t["exercise"]: t for t in graded["table"]}
    assert table[f"{FIXTURE.stem}:discounted_return"]["lost_points"] == 3
    assert table[f"{FIXTURE.stem}:squared_error"]["lost_points"] == 3


def test_an_upstream_edit_is_merged_and_the_answer_survives(hub, graded):
    name = hub["students"][0]
    upstream = hub["repo"] / "notebooks" / FIXTURE.name
    nb = nbformat.read(upstream, as_version=4)
    prompt = next(i for i, c in enumerate(nb.cells) if c.cell_type == "markdown"
                  and c.source.startswith("### Your turn"))
    nb.cells[prompt].source += "\n\nA clarified prompt."
    nb.cells[-1].source += "\n\nA distant edit, far from every answer."
    distant = nb.cells[-1].source
    nbformat.write(nb, upstream)
    git = ["git", "-C", str(hub["repo"]), "-c", "user.name=t", "-c", "user.email=t@localhost"]
    subprocess.run([*git, "commit", "-qam", "an edit"], check=True)
    subprocess.run(["chmod", "-R", "a+rX", str(hub["repo"])], check=True)
    pull(hub, name)
    merged = nbformat.read(hub["homes"] / name / NB_PATH, as_version=4)
    nbformat.validate(merged)
    sources = [c.source for c in merged.cells]
    assert any(RIGHT["discounted_return"] in s for s in sources), "the answer was lost"
    assert distant in sources, "the distant upstream edit did not arrive"
    out = graded["out"] / "regrade"
    collect_py.collect([name], graded["homes"], out / "submissions")
    collect_py.grade_as(graded["grader"], out / "submissions", hub["release"] / "autograder",
                        out / "grades", str(hub["env"] / "bin" / "python"), timeout=120,
                        memory_mb=GRADE_MB, extra_env={"ILCOURSE_HUB_TEST": hub["tag"]})
    (row,) = collect_py.student_rows(out / "grades")
    assert scores(row) == EXPECTED[0]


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
