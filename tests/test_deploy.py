"""deploy/: the repo2docker files match the locks, repo2docker installs them, the Zero-to-JupyterHub
values parse, use the chart's keys and carry the measured sizing figures. Also the lab room's
pieces that need no running hub: the memory cap's choice (a cgroup v2 where one is writable, else
prlimit) and the students' environment in its default (install) mode."""

import importlib.util
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from conftest import skip_or_fail

ROOT = Path(__file__).resolve().parents[1]
IMAGE = ROOT / "deploy" / "image"
VALUES = ROOT / "deploy" / "values.yaml"
SIZING = ROOT / "benchmarks" / "results" / "hub_sizing.json"

sys.path.insert(0, str(ROOT / "hub"))
import cgroup  # noqa: E402 - hub/cgroup.py

spec = importlib.util.spec_from_file_location("image_files", ROOT / "deploy" / "image_files.py")
image_files = importlib.util.module_from_spec(spec)
spec.loader.exec_module(image_files)

# The keys this values file may use, as jupyterhub/values.schema.yaml of chart 4.4.0 defines them
# (the schema forbids any other key: additionalProperties is false). hub.config is free-form
# (JupyterHub's own configuration); hub.loadRoles, lifecycleHooks and extraEnv are maps.
SCHEMA_KEYS = {
    "": set("""
        cull custom debug enabled fullnameOverride global httpRoute hub imagePullSecret
        imagePullSecrets ingress nameOverride prePuller proxy rbac scheduling singleuser
    """.split()),
    "hub": set("""
        activeServerLimit allowNamedServers annotations args authenticatePrometheus baseUrl
        command concurrentSpawnLimit config consecutiveFailureLimit containerSecurityContext
        cookieSecret db deploymentStrategy existingSecret extraConfig extraContainers
        extraEnv extraFiles extraPodSpec extraVolumeMounts extraVolumes fsGid image
        initContainers labels lifecycle livenessProbe loadRoles namedServerLimitPerUser
        networkPolicy nodeSelector pdb podSecurityContext readinessProbe redirectToServer
        resources revisionHistoryLimit service serviceAccount services shutdownOnLogout
        templatePaths templateVars tolerations
    """.split()),
    "singleuser": set("""
        allowPrivilegeEscalation cloudMetadata cmd cpu defaultUrl events extraAnnotations
        extraContainers extraEnv extraFiles extraLabels extraNodeAffinity extraPodAffinity
        extraPodAntiAffinity extraPodConfig extraResource extraTolerations fsGid image
        initContainers lifecycleHooks memory networkPolicy networkTools nodeSelector
        podNameTemplate profileList serviceAccountName startTimeout storage uid
    """.split()),
    "singleuser.image": set("""
        name pullPolicy pullSecrets tag
    """.split()),
    "singleuser.memory": set("""
        guarantee limit
    """.split()),
    "singleuser.cpu": set("""
        guarantee limit
    """.split()),
    "singleuser.storage": set("""
        capacity dynamic extraLabels extraVolumeMounts extraVolumes homeMountPath static
        type
    """.split()),
    "cull": set("""
        adminUsers concurrency enabled every maxAge removeNamedServers timeout users
    """.split()),
    "prePuller": set("""
        annotations containerSecurityContext continuous extraImages extraTolerations hook
        labels pause pullProfileListImages resources revisionHistoryLimit
    """.split()),
    "scheduling": set("""
        corePods podPriority userPlaceholder userPods userScheduler
    """.split()),
}


def test_generated_image_files_match_the_locks(tmp_path):
    image_files.write(tmp_path)
    for name in ("requirements.txt", "runtime.txt", "postBuild"):
        assert (tmp_path / name).read_text() == (IMAGE / name).read_text(), (
            f"deploy/image/{name} drifted from the locks: run python deploy/image_files.py")
    requirements = (IMAGE / "requirements.txt").read_text().splitlines()
    for lock in ("student.lock", "hub.txt"):
        for pin in image_files.pins(ROOT / "requirements" / lock):
            assert pin in requirements, f"{pin} of requirements/{lock} is not in the image"


@pytest.mark.integration
def test_repo2docker_installs_the_generated_requirements(tmp_path):
    repo2docker = Path(sys.executable).parent / "jupyter-repo2docker"
    if not repo2docker.exists():
        skip_or_fail("jupyter-repo2docker is not installed")
    tree = tmp_path / "student-tree"
    (tree / "notebooks").mkdir(parents=True)
    shutil.copy(ROOT / "pyproject.toml", tree)
    image_files.write(tree)
    run = subprocess.run([str(repo2docker), "--no-build", "--debug", str(tree)],
                         capture_output=True, text=True, timeout=300)
    dockerfile = run.stdout + run.stderr
    assert "COPY --chown=0:0 src/requirements.txt ${REPO_DIR}/requirements.txt" in dockerfile, (
        dockerfile[-3000:])
    assert 'pip install --no-cache-dir -r "requirements.txt"' in dockerfile
    assert "postBuild" in dockerfile
    assert "python=3.11" in dockerfile or "python-3.11" in dockerfile


def _keys(node, path=""):
    if not isinstance(node, dict) or path in ("hub.config", "hub.loadRoles",
                                              "singleuser.extraEnv", "singleuser.lifecycleHooks"):
        return
    if path in SCHEMA_KEYS:
        unknown = set(node) - SCHEMA_KEYS[path]
        assert not unknown, f"{path or 'top level'}: keys outside chart 4.4.0's schema: {unknown}"
    for key, value in node.items():
        _keys(value, f"{path}.{key}" if path else key)


def test_values_parse_use_the_charts_keys_and_carry_the_sizing():
    values = yaml.safe_load(VALUES.read_text())
    _keys(values)
    sizing = json.loads(SIZING.read_text())["sizing"]
    single = values["singleuser"]
    assert single["memory"]["guarantee"] == f"{sizing['memory_guarantee_gib']:g}G"
    assert single["memory"]["limit"] == f"{sizing['memory_limit_gib']:g}G"
    assert single["cpu"]["guarantee"] == sizing["cpu_guarantee"]
    assert single["cpu"]["limit"] == sizing["cpu_limit"]
    assert single["extraEnv"]["OMP_NUM_THREADS"] == "1"
    assert values["cull"]["enabled"] is True
    assert values["hub"]["config"]["Authenticator"]["allow_all"] is False
    assert single["lifecycleHooks"]["postStart"]["exec"]["command"][0] == "gitpuller"


def test_readme_sizing_figures_are_the_benchmarks():
    """README's "Running a class" quotes benchmarks/results/hub_sizing.json and its command."""
    readme = (ROOT / "README.md").read_text()
    assert "## Running a class" in readme, "README.md has no 'Running a class' section"
    section = readme.split("## Running a class", 1)[1].split("\n## ", 1)[0]
    result = json.loads(SIZING.read_text())
    sizing = result["sizing"]
    figures = {
        "GiB per student (guarantee)": f"{sizing['memory_guarantee_gib']:g} GiB",
        "GiB per student (limit)": f"{sizing['memory_limit_gib']:g} GiB",
        "students per core": f"students per core: {sizing['students_per_core']:g}",
        "a class of 100: memory": f"{sizing['class_of_100']['memory_gib']:g} GiB",
        "a class of 100: cores": f"{sizing['class_of_100']['cores']} cores",
    }
    assert result["all_notebooks"], "the sizing should cover every notebook"
    for name, run in result["per_notebook"].items():  # a table row per notebook
        figures[f"peak of {name}"] = f"| {name} | {run['peak_rss_gib']:g} | {run['kernel_cpu_s']:g} |"
    for what, text in figures.items():
        assert text in section, f"README's 'Running a class' should say {text!r} ({what})"
    assert result["command"] in section, "README should quote the command that measured them"
    # Wall times depend on the machine's load: the README says when they were measured under load.
    cores = result["machine"]["cores"]
    loads = [x for run in result["per_notebook"].values()
             for x in (run["load_average_start"][0], run["load_average_end"][0])]
    if max(loads) >= cores:
        assert "measured under load" in section and f"{min(loads):g}-{max(loads):g}" in section
    assert sizing["basis"] in section, "README should say what students per core rests on"


# --- the lab room's memory cap (hub/cgroup.py, hub/jupyterhub_config.py) -------------------------


def _fake_cgroup2(tmp_path, controllers: str, with_mount=True):
    mount, own = tmp_path / "cg", "/hub.slice"
    (mount / own.lstrip("/")).mkdir(parents=True)
    (mount / "hub.slice" / "cgroup.controllers").write_text(controllers + "\n")
    (mount / "hub.slice" / "cgroup.subtree_control").write_text("\n")
    mounts = tmp_path / "mounts"
    mounts.write_text("proc /proc proc rw 0 0\n"
                      + (f"cgroup2 {mount} cgroup2 rw,nosuid 0 0\n" if with_mount else ""))
    self_cgroup = tmp_path / "self_cgroup"
    self_cgroup.write_text(f"4:memory:/x\n0::{own}\n")
    return mounts, self_cgroup, mount / "hub.slice"


def test_a_cgroup_is_used_only_where_v2_has_the_memory_controller(tmp_path):
    mounts, self_cgroup, base = _fake_cgroup2(tmp_path, "cpuset cpu io memory pids")
    assert cgroup.find(mounts, self_cgroup) == (base, f"cgroup v2 with the memory controller at {base}")
    hybrid = tmp_path / "hybrid"
    hybrid.mkdir()
    mounts, self_cgroup, base = _fake_cgroup2(hybrid, "hugetlb")
    found, why = cgroup.find(mounts, self_cgroup)
    assert found is None and "no memory controller" in why and "hugetlb" in why
    none = tmp_path / "none"
    none.mkdir()
    mounts, self_cgroup, _ = _fake_cgroup2(none, "memory", with_mount=False)
    assert cgroup.find(mounts, self_cgroup) == (None, "no cgroup2 file system is mounted")


def test_the_cgroup_cap_writes_memory_max_and_moves_the_server(tmp_path):
    mounts, self_cgroup, base = _fake_cgroup2(tmp_path, "cpu memory")
    parent = cgroup.prepare(base)
    assert parent == base / cgroup.PARENT
    assert (base / "cgroup.subtree_control").read_text() == "+memory"
    (parent / "cgroup.subtree_control").write_text("memory\n")  # already enabled: left as is
    assert cgroup.prepare(base) == parent
    assert (parent / "cgroup.subtree_control").read_text() == "memory\n"
    (base / "cgroup.procs").write_text("77\n")  # the hub's own process moves out first
    cgroup.prepare(base)
    assert (base / "hub" / "cgroup.procs").read_text() == "77"
    group = cgroup.cap(parent, "alice", 4321, 3 * 2**30)
    assert (group / "memory.max").read_text() == str(3 * 2**30)
    assert (group / "cgroup.procs").read_text() == "4321"


def _spawner_cmd(tmp_path, cgroup_dir) -> list[str]:
    """Spawner.cmd as hub/jupyterhub_config.py sets it for these settings."""
    from traitlets.config import Config

    settings = {"url": "http://127.0.0.1:1", "hub_port": 2, "proxy_api_port": 3, "proxy": "chp",
                "proxy_token": "x", "service_token": "y", "mem_mb": 1024, "threads": 1,
                "idle_timeout": 60, "start_timeout": 60, "authenticator": "pam",
                "roster": {"alice": "student"}, "singleuser_env": str(tmp_path / "env"),
                "cgroup": cgroup_dir}
    config, path = Config(), ROOT / "hub" / "jupyterhub_config.py"
    old = dict(os.environ)
    os.environ.update({"ILCOURSE_HUB_STATE": str(tmp_path),
                       "ILCOURSE_HUB_SETTINGS": json.dumps(settings)})
    try:
        exec(compile(path.read_text(), str(path), "exec"),
             {"get_config": lambda: config, "__file__": str(path)})
    finally:
        os.environ.clear()
        os.environ.update(old)
    return list(config.Spawner.cmd)


def test_the_spawner_uses_the_cgroup_when_there_is_one_else_prlimit(tmp_path):
    pytest.importorskip("jupyterhub")
    capped = _spawner_cmd(tmp_path, None)
    assert Path(capped[0]).name == "prlimit" and capped[1] == f"--as={1024 * 2**20}", capped
    in_cgroup = _spawner_cmd(tmp_path, str(tmp_path / "cg"))
    assert in_cgroup == [str(tmp_path / "env" / "bin" / "python"), "-m", "jupyterhub.singleuser"]


def test_install_mode_refuses_an_interpreter_too_old_for_the_lock(tmp_path):
    """Before minutes of pip: an interpreter older than some pin's Requires-Python is named."""
    import hub as hub_py  # hub/hub.py

    old = tmp_path / "python3"
    old.write_text("#!/bin/sh\necho 3.9.0\n")  # answers the version probe like a Python 3.9.0
    old.chmod(0o755)
    with pytest.raises(ValueError, match=r"cannot install .*requires Python .*is 3\.9\.0"):
        hub_py.build_env(tmp_path / "env", "install", base_python=str(old))
    assert not (tmp_path / "env").exists(), "no half-built environment is left"


def test_every_pin_of_the_student_lock_accepts_the_systems_python3():
    """Debian 12's python3 is 3.11.2: no pin may require more (the hub builds from it)."""
    import hub as hub_py  # hub/hub.py

    debian = Path("/usr/bin/python3")
    if not debian.exists():
        pytest.skip("no /usr/bin/python3 here")
    assert hub_py.lock_python_problems(str(debian)) == []


@pytest.mark.integration
def test_install_mode_builds_the_students_environment(tmp_path):
    """`make hub`'s default environment: a venv with the student lock, requirements/hub.txt and
    the course package, from the package index only.

    Built from Debian's /usr/bin/python3, the default, where there is one: on Debian 12 that is
    3.11.2, which every pin of the lock must accept (requirements/constraints.txt keeps soupsieve
    below 3, whose releases need 3.11.5); elsewhere from this checkout's interpreter."""
    import hub as hub_py  # hub/hub.py

    package = tmp_path / "tree"  # what the student tree holds of the package
    package.mkdir()
    for name in ("pyproject.toml", "README.md", "LICENSE"):
        if (ROOT / name).exists():
            shutil.copy(ROOT / name, package / name)
    shutil.copytree(ROOT / "ilcourse", package / "ilcourse",
                    ignore=shutil.ignore_patterns("__pycache__"))
    debian = Path("/usr/bin/python3")
    base = str(debian) if debian.exists() else sys._base_executable
    env = hub_py.build_env(tmp_path / "env", "install", package=package, base_python=base)
    python = env / "bin" / "python"
    probe = subprocess.run(
        [str(python), "-c", "import ilcourse, jupyterhub, nbgitpuller, otter, torch, "
         "jupyterhub.singleuser; print(ilcourse.__file__); print(jupyterhub.__version__); "
         "print(torch.__version__)"], capture_output=True, text=True, cwd=tmp_path, timeout=300)
    assert probe.returncode == 0, probe.stderr[-3000:]
    where, hub_version, torch_version = probe.stdout.split()
    assert Path(where).is_relative_to(env), f"ilcourse imported from {where}, not the env"
    import jupyterhub
    assert hub_version == jupyterhub.__version__, "the single-user server and the hub differ"
    pinned = f"torch=={torch_version.split('+')[0]}"  # 2.13.0+cpu: the CPU wheel of the pin
    assert pinned in (ROOT / "requirements" / "student.lock").read_text().splitlines()
    mode = os.stat(env / "lib").st_mode
    assert mode & 0o005 == 0o005, "every account must read and enter the env"
