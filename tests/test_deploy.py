"""deploy/: the repo2docker files match the locks, repo2docker installs them, the Zero-to-JupyterHub
values parse, use the chart's keys and carry the measured sizing figures."""

import importlib.util
import json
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
        "students per core": f"{sizing['students_per_core']:g} students per core",
        "a class of 100: memory": f"{sizing['class_of_100']['memory_gib']:g} GiB",
        "a class of 100: cores": f"{sizing['class_of_100']['cores']} cores",
    }
    for name, peak in result["per_notebook"].items():
        figures[f"peak of {name}"] = f"{name}: {peak['peak_rss_gib']:g} GiB"
    for what, text in figures.items():
        assert text in section, f"README's 'Running a class' should say {text!r} ({what})"
    assert "benchmarks/bench_hub_sizing.py" in section
