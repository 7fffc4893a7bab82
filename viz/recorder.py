"""An offline meshcat window: records the scene instead of sending it to a server.

``meshcat.Visualizer(window=SceneRecorder())`` takes the same calls as a
served viewer (``set_object``, ``set_transform``, ``set_property``,
``set_animation``, ``delete``), keeps the latest state of every path, as the
meshcat server's scene tree does, and writes it as one self-contained HTML
file: meshcat's viewer script and the scene's commands, nothing fetched from
the network. No socket is opened.
"""

from __future__ import annotations

import base64
import html as _html
from pathlib import Path

from armlaws.viz.viewer import import_meshcat

# Floats are packed in single precision: transforms and key frames need no more
# than ~1e-7 relative precision on screen, and it halves an animation's size.
FLOAT_PRECISION = "single"


def viewer_script() -> str:
    """meshcat's bundled browser viewer (``main.min.js``), as text."""
    return (Path(import_meshcat().__file__).parent / "viewer" / "dist" / "main.min.js").read_text()


def _split(path: str) -> tuple:
    return tuple(p for p in path.split("/") if p)


class SceneRecorder:
    """A meshcat window that records commands (the latest per path) for static HTML.

    Attributes
    ----------
    commands_sent : int
        Number of commands received, for tests and statistics.
    """

    def __init__(self):
        self._objects = {}  # path tuple -> packed set_object
        self._transforms = {}  # path tuple -> packed set_transform
        self._properties = {}  # (path tuple, property) -> packed set_property
        self._animation = None  # packed set_animation (the scene has one)
        self.commands_sent = 0
        self.web_url = None  # a served window has one; this one never serves

    # -- the window interface meshcat.Visualizer uses --------------------

    def send(self, command) -> None:
        """Record one meshcat command (anything with ``lower() -> dict``)."""
        import umsgpack  # meshcat's message packer, only when a scene is recorded

        data = command.lower()
        kind, path = data["type"], _split(data.get("path", ""))
        packed = umsgpack.packb(data, force_float_precision=FLOAT_PRECISION)
        self.commands_sent += 1
        if kind == "set_object":
            self._objects[path] = packed
            self._drop_properties(path)
        elif kind == "set_transform":
            self._transforms[path] = packed
        elif kind == "set_property":
            self._properties[(path, data["property"])] = packed
        elif kind == "set_animation":
            self._animation = packed
        elif kind == "delete":
            self._delete(path)
        else:
            raise ValueError(f"meshcat command type {kind!r} is not recorded")

    def get_scene(self) -> str:
        """The recorded scene as standalone HTML (what ``Visualizer.static_html`` returns)."""
        return self.html()

    def wait(self) -> str:
        return "ok"

    # -- scene state -----------------------------------------------------

    def _drop_properties(self, path) -> None:
        for key in [k for k in self._properties if k[0] == path]:
            del self._properties[key]

    def _delete(self, path) -> None:
        def under(p):
            return p[: len(path)] == path

        for table in (self._objects, self._transforms):
            for key in [k for k in table if under(k)]:
                del table[key]
        for key in [k for k in self._properties if under(k[0])]:
            del self._properties[key]
        if not path:
            self._animation = None

    def paths(self) -> list:
        """Paths holding an object, e.g. ``"/meshcat/arm/visuals/forearm_0"``."""
        return ["/" + "/".join(p) for p in self._objects]

    def packed_commands(self) -> list:
        """The scene as packed commands, in replay order: per path (parents first) its
        object, properties and transform; the animation last, once its targets exist."""
        paths = sorted(set(self._objects) | set(self._transforms)
                       | {p for p, _ in self._properties}, key=lambda p: (len(p), p))
        out = []
        for p in paths:
            if p in self._objects:
                out.append(self._objects[p])
            out += [v for (q, _), v in self._properties.items() if q == p]
            if p in self._transforms:
                out.append(self._transforms[p])
        if self._animation is not None:
            out.append(self._animation)
        return out

    def html(self, title: str = "armlaws replay", caption: str = "") -> str:
        """Standalone HTML of the scene: meshcat's viewer inline, commands as data URLs.

        Parameters
        ----------
        title : str
            The page title.
        caption : str
            Text shown in a box at the bottom left (HTML-escaped), e.g. what the
            colours mean.
        """
        commands = ",\n".join(
            '"' + base64.b64encode(c).decode("ascii") + '"' for c in self.packed_commands())
        box = (f'<div id="armlaws-caption">{_html.escape(caption)}</div>' if caption else "")
        return _PAGE.format(title=_html.escape(title), script=viewer_script(), commands=commands,
                            caption=box)


# The layout of meshcat's own static page (servers/zmqserver.py, get_scene), plus a
# caption box. meshcat's export replays each command through fetch() of a data URL,
# whose promises need not resolve in order; here they are decoded synchronously,
# in order, and ``armlawsReady`` says when all were handled.
_PAGE = """<!DOCTYPE html>
<html>
<head><meta charset="utf-8"><title>{title}</title>
<style>
body {{ margin: 0; }}
#meshcat-pane {{ width: 100vw; height: 100vh; overflow: hidden; }}
#armlaws-caption {{ position: fixed; left: 8px; bottom: 8px; max-width: 60vw; padding: 5px 8px;
  font: 12px/1.35 sans-serif; color: #222; background: rgba(255,255,255,0.85);
  border-radius: 4px; white-space: pre-line; pointer-events: none; }}
</style>
</head>
<body>
<div id="meshcat-pane"></div>
{caption}
<script>
{script}
</script>
<script>
var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
var armlawsCommands = [
{commands}
];
for (const c of armlawsCommands) {{
  viewer.handle_command_bytearray(Uint8Array.from(atob(c), ch => ch.charCodeAt(0)));
}}
var armlawsReady = true;
</script>
</body>
</html>
"""
