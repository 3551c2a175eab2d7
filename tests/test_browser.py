"""An exported Reacher replay, opened from file:// in headless Chromium, shows the arm.

A pixel test: the learner's arm is painted magenta and the screenshot must contain a patch
of magenta near the image centre (where the arm is); the same scene with the arm in another
colour must contain none. Chromium runs with its network cut (a proxy that only records
requests), and the page must ask for nothing: it plays offline. Without Chromium this
skips, except in CI (ILCOURSE_CI=1), where it fails.
"""

import subprocess

import numpy as np
from browser import FLAGS, Trap, chromium

from ilcourse.envs.reacher import ReacherEnv
from ilcourse.viz.replay import replay

MAGENTA = (1.0, 0.0, 1.0)
# a fixed window, and a virtual-time budget so the screenshot waits for the WebGL frames
SCREENSHOT = ["--window-size=800,600", "--virtual-time-budget=5000"]


def _screenshot(browser: str, html_path, tmp_path, tag: str) -> tuple[np.ndarray, list]:
    """Load the page offline; return the screenshot's RGB pixels and the page's requests."""
    import matplotlib.image

    png, trap = tmp_path / f"{tag}.png", Trap()
    try:
        subprocess.run(
            [
                browser,
                *FLAGS,
                *SCREENSHOT,
                f"--user-data-dir={tmp_path / ('profile-' + tag)}",
                f"--screenshot={png}",
                trap.flag,
                html_path.as_uri(),
            ],
            capture_output=True,
            timeout=90,
            check=True,
        )
    finally:
        trap.close()
    pixels = (matplotlib.image.imread(png)[..., :3] * 255).astype(int)
    return pixels, trap.page_requests()


def _magenta(pixels: np.ndarray) -> np.ndarray:
    """Shaded magenta: red and blue high, green low (the arena walls' pink has green ~100)."""
    r, g, b = pixels[..., 0], pixels[..., 1], pixels[..., 2]
    return (r > 150) & (b > 150) & (g < 60)


def test_exported_reacher_replay_shows_the_arm(tmp_path):
    browser = chromium()
    env = ReacherEnv(horizon=30)
    obs0, _ = env.reset(seed=0)
    obs = [obs0] + [env.step(np.array([0.3, 0.3]))[0] for _ in range(30)]

    replay(np.array(obs), env, learner_color=MAGENTA, html_path=tmp_path / "arm.html")
    replay(np.array(obs), env, html_path=tmp_path / "plain.html")  # same scene, arm not magenta
    pixels, requests = _screenshot(browser, tmp_path / "arm.html", tmp_path, "arm")
    plain, _ = _screenshot(browser, tmp_path / "plain.html", tmp_path, "plain")

    mask = _magenta(pixels)
    assert pixels.shape == (600, 800, 3)
    assert mask.sum() > 300, f"only {mask.sum()} magenta pixels: the arm is not drawn"
    rows, cols = np.nonzero(mask)
    # The arm (21 cm) sits at the centre of the 60 cm arena, which fills the middle of the view.
    assert 150 < rows.mean() < 450 and 200 < cols.mean() < 600, (rows.mean(), cols.mean())
    assert _magenta(plain).sum() < 20, "magenta pixels without a magenta arm"
    # The page played with the network cut, and asked for nothing from it.
    assert requests == [], requests


def test_network_trap_sees_what_a_page_fetches(tmp_path):
    """The check above can fail: a page that loads an image and a script is caught."""
    browser = chromium()
    page = tmp_path / "online.html"
    page.write_text(
        '<img src="http://192.0.2.1/a.png"><script src="https://example.org/b.js"></script>'
    )
    _, requests = _screenshot(browser, page, tmp_path, "online")
    assert "GET http://192.0.2.1/a.png HTTP/1.1" in requests
    assert "CONNECT example.org:443 HTTP/1.1" in requests
