"""``ilcourse demo multimodal`` at small settings, through the command line, with an HTML page."""

from ilcourse.cli import main


def test_multimodal_demo_runs_and_writes_its_page(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("MPLBACKEND", "Agg")
    page = tmp_path / "multimodal.html"
    code = main(["demo", "multimodal", "--demos", "5", "--steps", "50", "--episodes", "4",
                 "--html", str(page), "--figure", str(tmp_path / "fig.png")])
    out = capsys.readouterr().out
    assert code == 0
    text = page.read_text(encoding="utf-8")
    assert "<img" in text and "MeshCat.Viewer" in text  # the figure and the 3D replay, one page
    for name in ("MSE", "mixture, drawn every step", "mixture, committed for 4 steps"):
        assert name in out
    assert "success" in out and "crashed into the obstacle" in out
