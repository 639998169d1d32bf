"""The HTML page of a playback: meshcat's three.js bundle, the run's data and the player, inline.

The page fetches nothing (its Content-Security-Policy forbids any connection): meshcat's own
`main.min.js` gives three.js and the orbit camera; `playback.js` (beside this module) decodes the
data, draws the robots, the ghosts and the arrows, and the plots beside them, and keeps them in
time. The data is one JSON document in a `<script type="application/json">` element.
"""

from __future__ import annotations

import html
import json
from importlib import resources
from pathlib import Path
from typing import Any

import meshcat

from ..runs import Written

_CSP = (
    "default-src 'none'; script-src 'unsafe-inline' 'unsafe-eval'; style-src 'unsafe-inline'; "
    "img-src data: blob:; worker-src blob:"
)

_STYLE = """
body { margin: 0; display: flex; font: 12px sans-serif; color: #222; overflow: hidden; }
#view { position: relative; width: 60vw; height: 100vh; }
#meshcat-pane { width: 100%; height: 100vh; overflow: hidden; }
#side { width: 40vw; height: 100vh; display: flex; flex-direction: column; background: #fff; }
#readout { font: 12px monospace; padding: 6px; white-space: pre-wrap;
           border-bottom: 1px solid #ccc; }
#plots { flex: 1; overflow: hidden; }
svg.panel { display: block; cursor: crosshair; }
svg .frame { fill: none; stroke: #999; }
svg .grid { stroke: #eee; }
svg .series { fill: none; stroke-width: 1.5; }
svg .cursor { stroke: #000; stroke-width: 1; }
svg .tick { font-size: 10px; fill: #555; }
svg .title { font-size: 11px; font-weight: bold; }
svg .legend { font-size: 10px; }
#controls { position: absolute; left: 8px; top: 8px; background: rgba(255,255,255,0.8);
            padding: 4px 6px; border-radius: 3px; }
#legend { position: absolute; left: 8px; bottom: 8px; background: rgba(255,255,255,0.85);
          padding: 4px 8px; border-radius: 3px; line-height: 1.5; }
.swatch { display: inline-block; width: 22px; height: 4px; vertical-align: middle;
          margin-right: 4px; }
"""


def _legend(robots: list[dict[str, str]], object_color: tuple[float, ...]) -> str:
    """Which arrow and ghost is whose."""
    rows = []
    for robot in robots:
        name, color = html.escape(robot["name"]), robot["color"]
        rows.append(
            f'<div><span class="swatch" style="background:{color}"></span>{name}: force on the '
            f'object, measured <span class="swatch" style="background:{color};height:8px;'
            f'opacity:0.35"></span>desired (wide, translucent); ghost: desired posture q_d</div>'
        )
    r, g, b = (int(255 * c) for c in object_color[:3])
    rows.append(
        f'<div><span class="swatch" style="background:rgb({r},{g},{b});height:8px;opacity:0.5">'
        "</span>ghost: desired object pose</div>"
    )
    return "\n".join(rows)


def _meshcat_bundle() -> str:
    """The viewer bundle of the meshcat package (three.js, orbit controls), as shipped."""
    return (Path(meshcat.__file__).parent / "viewer" / "dist" / "main.min.js").read_text()


def _script_text(text: str) -> str:
    """Text safe inside a <script> element (no closing tag; JSON and JS read it unchanged)."""
    return text.replace("</script", "<\\/script").replace("</SCRIPT", "<\\/SCRIPT")


def _json_text(data: dict[str, Any]) -> str:
    """JSON safe inside a <script> element (a slash after "<" escaped, which JSON reads back)."""
    return json.dumps(data).replace("</", "<\\/")


def _is_playback(head: bytes) -> bool:
    return head.startswith(b"<!DOCTYPE html>") and b"<title>coop-pin: " in head


PLAYBACK = Written("playback (an HTML file from --html)", _is_playback)  # as `render_page` writes


def render_page(title: str, data: dict[str, Any]) -> str:
    """The whole HTML page of a playback, from its data (see `playback.js`)."""
    player = resources.files(__package__).joinpath("playback.js").read_text()
    legend = _legend(data["robots"], data["object_ghost_color"])
    return f"""<!DOCTYPE html>
<html><head><meta charset="utf-8">
<meta http-equiv="Content-Security-Policy" content="{_CSP}">
<title>{html.escape(title)}</title><style>{_STYLE}</style></head>
<body>
<div id="view"><div id="meshcat-pane"></div>
<div id="controls"><button id="play">pause</button>
<label><input type="checkbox" id="ghosts" checked> desired ghosts</label></div>
<div id="legend">{legend}</div></div>
<div id="side"><div id="readout">loading</div><div id="plots"></div></div>
<script>{_script_text(_meshcat_bundle())}</script>
<script id="coop-pin-data" type="application/json">{_json_text(data)}</script>
<script>{_script_text(player)}</script>
</body></html>
"""
