"""``ilcourse demo``: the list, usage errors (exit 2, no traceback), one demo end to end.

Cheap on purpose: the demos' timings are in benchmarks/bench_demos.py, not here.
"""

import os
import subprocess
import sys

import matplotlib
import pytest

from ilcourse import cli

matplotlib.use("Agg")  # no display: the demo saves its figure and prints the path


def _run(*args):
    env = dict(os.environ, MPLBACKEND="Agg")
    return subprocess.run([sys.executable, "-m", "ilcourse", *args], capture_output=True, text=True,
                          env=env, timeout=120)


def test_list_names_every_demo():
    done = _run("demo", "--list")
    assert done.returncode == 0, done.stderr
    listed = [line.split()[0] for line in done.stdout.splitlines()]
    assert listed == list(cli.DEMOS)
    assert {"bc-drift", "t2-vs-t", "dagger-reacher", "coverage"} <= set(listed)


@pytest.mark.parametrize("args", [
    ["demo", "bc-drift", "--demos", "0"],          # a knob out of range
    ["demo", "bc-drift", "--demos", "many"],       # not a number
    ["demo", "no-such-demo"],                      # an unknown demo
    ["demo", "t2-vs-t", "--horizon", "1"],         # a value only the demo can refuse
    ["demo", "irl-reward", "--rationality", "-1"],
    ["demo", "coverage", "--sizes", "10", "0"],     # one of a list of values out of range
    ["demo", "coverage", "--narrow", "200"],       # wider than the training half: the demo refuses it
    ["demo"],                                      # no demo named
    [],                                            # no command
])
def test_bad_arguments_get_the_usage_message_and_exit_2(args, capsys):
    with pytest.raises(SystemExit) as stop:
        cli.main(args)
    assert stop.value.code == 2
    assert "usage:" in capsys.readouterr().err


def test_bad_argument_from_the_command_line_prints_no_traceback():
    done = _run("demo", "t2-vs-t", "--horizon", "1")
    assert done.returncode == 2, (done.returncode, done.stderr)
    assert "usage:" in done.stderr and "Traceback" not in done.stderr


def test_every_demo_says_its_lecture_settings_in_its_help(capsys):
    for name in cli.DEMOS:
        with pytest.raises(SystemExit) as stop:
            cli.main(["demo", name, "--help"])
        assert stop.value.code == 0
        text = capsys.readouterr().out
        assert "--seed" in text and "--html" in text and "Lecture settings" in " ".join(text.split())


def test_demo_end_to_end_writes_its_html_replay(tmp_path, capsys):
    page, figure = tmp_path / "drift.html", tmp_path / "drift.png"
    status = cli.main(["demo", "bc-drift", "--demos", "2", "--horizon", "20", "--episodes", "2",
                       "--html", str(page), "--figure", str(figure)])
    out = capsys.readouterr().out
    assert status == 0
    assert str(page.resolve()) in out and str(figure.resolve()) in out  # both paths printed
    text = page.read_text(encoding="utf-8")
    assert "data:image/png;base64," in text  # the figure, inline
    assert "<iframe srcdoc=" in text and "MeshCat.Viewer" in text  # the 3D replay, self-contained
    assert "src=\"http" not in text and "src='http" not in text  # nothing to fetch
    assert figure.stat().st_size > 1000


# Every demo end to end at tiny settings (wiring, not results: the numbers are the notebooks' job).
TINY = {
    "bc-drift": ["--demos", "2", "--horizon", "20", "--episodes", "2"],
    "t2-vs-t": ["--horizon", "20"],
    "dagger-reacher": ["--demos", "2", "--horizon", "20", "--rounds", "1", "--episodes", "2",
                       "--bc-steps", "5"],
    "irl-reward": ["--demos", "5"],
    "multimodal": ["--demos", "5", "--steps", "50", "--episodes", "4"],
    "gail-steer": ["--demos", "1", "--steps", "2048", "--episodes", "2"],
    "exposure-bias": ["--conversations", "4"],
    "coverage": ["--sizes", "2", "4", "--steps", "5", "--episodes", "2"],
}


def test_every_demo_has_tiny_settings_here():
    assert set(TINY) == set(cli.DEMOS), "a demo without an end-to-end test below"


@pytest.mark.integration  # ~45 s in all: make test runs it, test-fast does not
@pytest.mark.parametrize("name", sorted(TINY))
def test_each_demo_runs_end_to_end(name, tmp_path, capsys):
    figure = tmp_path / f"{name}.png"
    status = cli.main(["demo", name, *TINY[name], "--no-replay", "--figure", str(figure)])
    out = capsys.readouterr().out
    assert status == 0
    assert str(figure.resolve()) in out and figure.stat().st_size > 1000
    assert len(out.strip().splitlines()) >= 2  # its numbers, then the figure's path
