"""Headless Chromium for checking and photographing meshcat pages (test tooling).

Drives Debian's ``chromium`` through Playwright (``pip install playwright``,
part of the test extra) with ``executable_path``: ``playwright install`` is
never needed. WebGL runs on SwiftShader, so no GPU or display is used. Each
launch gets a fresh temporary profile from Playwright.

    python -m armlaws.viz.browser run.html docs/replay.png --time 0.6

writes a screenshot of an exported replay at t = 0.6 s (how the README's
picture is made).
"""

from __future__ import annotations

import argparse
import io
import shutil
from pathlib import Path

import numpy as np

CHROMIUM_ARGS = (
    "--no-sandbox", "--disable-gpu", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
    "--no-first-run", "--disable-dev-shm-usage",
)
CANDIDATES = ("chromium", "chromium-browser", "google-chrome", "chrome")

# True once every listed scene path holds an object with at least one mesh vertex.
# Walks ``children`` (``scene_tree.find`` would create missing nodes).
_MESHES_READY = """(paths) => {
  if (typeof viewer === "undefined") return false;
  return paths.every(p => {
    let node = viewer.scene_tree;
    for (const name of p.split("/").filter(x => x)) {
      node = node.children[name];
      if (node === undefined) return false;
    }
    const leaf = node.children["<object>"];
    if (leaf === undefined) return false;
    let vertices = 0;
    leaf.object.traverse(m => {
      if (m.isMesh && m.geometry && m.geometry.attributes.position)
        vertices += m.geometry.attributes.position.count;
    });
    return vertices > 0;
  });
}"""

_SET_VISIBLE = """([paths, visible]) => {
  for (const p of paths) viewer.scene_tree.find(p.split("/").filter(x => x)).object.visible = visible;
  viewer.render();
}"""

_SEEK = """(t) => {
  viewer.animator.pause(); viewer.animator.seek(t); viewer.animator.display_progress(t);
  viewer.render();
}"""

_NODE_POSE = """(p) => {
  const o = viewer.scene_tree.find(p.split("/").filter(x => x)).object;
  return [o.position.toArray(), o.quaternion.toArray()];
}"""


def find_chromium() -> str | None:
    """Path of a Chromium-family browser on PATH, or None."""
    for name in CANDIDATES:
        path = shutil.which(name)
        if path:
            return path
    return None


class Browser:
    """A headless Chromium session (context manager).

    Parameters
    ----------
    executable : str, optional
        Browser binary (default ``find_chromium()``).
    """

    def __init__(self, executable: str | None = None):
        self.executable = executable or find_chromium()
        if self.executable is None:
            raise FileNotFoundError("no chromium on PATH (Debian: apt-get install chromium)")
        self._playwright = None
        self._browser = None

    def __enter__(self):
        try:
            # playwright drives a browser: only for screenshots and browser tests
            from playwright.sync_api import sync_playwright
        except ModuleNotFoundError:
            raise ModuleNotFoundError("browser checks need playwright: pip install playwright") from None
        self._playwright = sync_playwright().start()
        self._browser = self._playwright.chromium.launch(
            executable_path=self.executable, headless=True, args=list(CHROMIUM_ARGS))
        return self

    def __exit__(self, *exc):
        self.close()

    def close(self) -> None:
        if self._browser is not None:
            self._browser.close()
            self._browser = None
        if self._playwright is not None:
            self._playwright.stop()
            self._playwright = None

    def open(self, url: str, width: int = 900, height: int = 600):
        """A new page at url (``file://`` paths are accepted as plain paths)."""
        if "://" not in url:
            url = Path(url).resolve().as_uri()
        page = self._browser.new_page(viewport={"width": width, "height": height})
        page.errors, page.requests = [], []
        page.on("pageerror", lambda exc: page.errors.append(str(exc)))
        page.on("request", lambda request: page.requests.append(request.url))
        page.goto(url)
        return page


def wait_for_meshes(page, paths, timeout: float = 30.0) -> None:
    """Block until every scene path (e.g. ``/meshcat/arm/visuals/forearm_0``) has its mesh.

    Parameters
    ----------
    timeout : float
        [s]; playwright raises ``TimeoutError`` after it.
    """
    page.wait_for_function(_MESHES_READY, arg=list(paths), timeout=timeout * 1000, polling=100)


def set_visible(page, paths, visible: bool) -> None:
    """Show or hide scene nodes, then render."""
    page.evaluate(_SET_VISIBLE, [list(paths), bool(visible)])


def seek(page, t: float) -> None:
    """Pause the page's animation at time t [s] and render."""
    page.evaluate(_SEEK, float(t))


def node_pose(page, path) -> tuple:
    """(position [m], quaternion x, y, z, w) of a scene node, as the page draws it."""
    position, quaternion = page.evaluate(_NODE_POSE, path)
    return position, quaternion


def animation_state(page) -> dict:
    """Duration [s] and number of actions of the page's meshcat animation."""
    return page.evaluate(
        "() => ({duration: viewer.animator.duration, actions: viewer.animator.actions.length})")


def changed_pixels(png_a: bytes, png_b: bytes, threshold: int = 24):
    """Pixels that differ between two screenshots.

    Returns
    -------
    count : int
        Pixels whose largest channel difference exceeds ``threshold`` (of 255).
    box : tuple or None
        (left, top, right, bottom) of those pixels [px].
    """
    from PIL import Image  # Pillow (with matplotlib) only to read screenshots

    a = np.asarray(Image.open(io.BytesIO(png_a)).convert("RGB"), dtype=int)
    b = np.asarray(Image.open(io.BytesIO(png_b)).convert("RGB"), dtype=int)
    mask = np.abs(a - b).max(axis=2) > threshold
    if not mask.any():
        return 0, None
    rows, cols = np.nonzero(mask)
    return int(mask.sum()), (int(cols.min()), int(rows.min()), int(cols.max()), int(rows.max()))


def save_small_png(png: bytes, path, colours: int = 256) -> Path:
    """Write a screenshot as a palette PNG (a few tens of kB); returns the path."""
    from PIL import Image  # Pillow (with matplotlib) only to read screenshots

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    image = Image.open(io.BytesIO(png)).convert("RGB")
    image.quantize(colors=colours, method=Image.Quantize.MEDIANCUT).save(path, optimize=True)
    return path


def screenshot_replay(html, out, t: float, width: int = 900, height: int = 560,
                      controls: bool = True) -> Path:
    """Screenshot of an exported replay (``armlaws.viz.html_export``) at time t [s].

    With ``controls``, meshcat's panel is open, showing the animation's
    play, pause, reset and time slider.
    """
    with Browser() as browser:
        page = browser.open(str(html), width, height)
        page.wait_for_function("() => window.armlawsReady === true", timeout=30000)
        paths = page.evaluate("""() => Object.keys(viewer.scene_tree.find(["meshcat", "arm",
            "visuals"]).children).map(n => "/meshcat/arm/visuals/" + n)""")
        wait_for_meshes(page, paths)
        if controls:
            page.evaluate("() => viewer.gui.open()")
        seek(page, t)
        return save_small_png(page.screenshot(), out)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description="screenshot of an armlaws HTML replay")
    parser.add_argument("html")
    parser.add_argument("png")
    parser.add_argument("--time", type=float, default=0.6, help="replay time [s] (default 0.6)")
    parser.add_argument("--no-controls", action="store_true", help="keep meshcat's panel closed")
    args = parser.parse_args(argv)
    path = screenshot_replay(args.html, args.png, args.time, controls=not args.no_controls)
    print(f"wrote {path} ({path.stat().st_size / 1e3:.0f} kB)")


if __name__ == "__main__":
    main()
