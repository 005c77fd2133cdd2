"""The self-contained HTML page of ``gfo view``: meshcat's three.js viewer bundle (``main.min.js`` of the
``meshcat`` package), the scene data as JSON with base64 float32 arrays, and :file:`player.js` (frames,
colours, play/pause, time slider). Nothing is fetched when the page opens.
"""

from __future__ import annotations

import base64
import html
import json
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..exceptions import GfoError
from .scene import ViewScene
from .sizes import camera, grasp_camera, sizes

COLORS = {
    "robot": [0.62, 0.64, 0.70],
    "cone": [0.15, 0.45, 0.95],
    "cone_edge": [0.05, 0.2, 0.6],
    "point": [0.1, 0.1, 0.1],
    "object": [0.95, 0.7, 0.3],
    "background_top": [1.0, 1.0, 1.0],
    "background_bottom": [0.86, 0.87, 0.90],
}


def _b64(a: NDArray[Any], dtype: type = np.float32) -> str:
    return base64.b64encode(np.ascontiguousarray(a, dtype=np.dtype(dtype).newbyteorder("<")).tobytes()).decode()


def meshcat_bundle() -> str:
    """The text of meshcat's viewer bundle (three.js, the viewer, its controls)."""
    from importlib.util import find_spec

    spec = find_spec("meshcat")  # located, not imported: its server modules are not needed
    if spec is None or not spec.submodule_search_locations:
        raise GfoError("gfo view needs the meshcat package (its three.js viewer): pip install meshcat")
    path = Path(list(spec.submodule_search_locations)[0]) / "viewer" / "dist" / "main.min.js"
    if not path.is_file():
        raise GfoError(f"the installed meshcat has no viewer bundle at {path}; reinstall meshcat")
    return path.read_text(encoding="utf-8")


def scene_data(scene: ViewScene) -> dict[str, Any]:
    """The JSON object that :file:`player.js` reads."""
    F, n = scene.contact_position.shape[:2]
    sz = sizes(scene)
    link_index = {name: i for i, name in enumerate(scene.links)}
    meshes = [
        {"link": link_index[m.link], "joint": scene.mesh_torque_joint[i], "vertices": _b64(m.vertices),
         "faces": _b64(m.faces, np.uint32)}
        for i, m in enumerate(scene.meshes)
    ]
    return {
        "title": scene.title,
        "frames": {
            "count": int(F), "time": [round(float(t), 6) for t in scene.times],
            "step": [int(k) for k in scene.steps], "status": list(scene.status),
        },
        "robot": {
            "links": scene.links, "meshes": meshes, "placements": _b64(scene.placements),
            "torque_use": None if scene.torque_use is None else _b64(np.nan_to_num(scene.torque_use, nan=-1.0)),
            "torque_joints": 0 if scene.torque_use is None else int(scene.torque_use.shape[1]),
        },
        "contacts": {
            "names": list(scene.contact_names), "models": list(scene.contact_models),
            "mu": [float(m) for m in scene.mu],
            "position": _b64(scene.contact_position), "normal": _b64(scene.contact_normal),
            "force": None if scene.force is None else _b64(np.nan_to_num(scene.force, nan=0.0)),
            "friction_use": None if scene.friction_use is None else _b64(np.nan_to_num(scene.friction_use, nan=-1)),
        },
        "object": {
            "position": _b64(scene.object_position), "rotation": _b64(scene.object_rotation.reshape(F, 9)),
            "shape": scene.object_shape,
        },
        "sizes": {
            "cone_height": sz.per_contact(sz.cone_height), "force_scale": sz.per_contact(sz.force_scale),
            "arrow_radius": sz.per_contact(0.02 * sz.hand_size), "arrow_head": sz.per_contact(0.1 * sz.hand_size),
            "point": sz.per_contact(0.03 * sz.hand_size),
            "axes": 0.5 * float(sz.hand_size.max()) if sz.hand_size.size else 0.05,
            "hands": [
                {"name": h, "size": float(sz.hand_size[k]), "force_scale": float(sz.force_scale[k]),
                 "force_max": float(sz.force_max[k]), "cone_height": float(sz.cone_height[k])}
                for k, h in enumerate(sz.hands)
            ],
        },
        "camera": camera(scene),
        "camera_grasp": grasp_camera(scene),
        "colors": COLORS,
    }


_PAGE = """<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="generator" content="gfo view">
<title>{title} - gfo view</title>
<style>
  body {{ margin: 0; font: 13px/1.35 system-ui, sans-serif; overflow: hidden; }}
  #meshcat-pane {{ width: 100vw; height: 100vh; overflow: hidden; }}
  #gfo-info {{ position: absolute; left: 12px; top: 10px; background: rgba(255,255,255,0.85); padding: 8px 10px;
              border-radius: 6px; max-width: 46vw; }}
  #gfo-info h1 {{ font-size: 15px; margin: 0 0 2px 0; }}
  .bar {{ display: inline-block; width: 90px; height: 9px; vertical-align: middle; margin: 0 4px;
         background: linear-gradient(to right, rgb(25,191,38), rgb(242,191,38), rgb(242,64,38)); }}
  .bar.torque {{ background: linear-gradient(to right, rgb(158,163,179), rgb(140,77,230), rgb(242,26,153)); }}
  .swatch {{ display: inline-block; width: 11px; height: 11px; vertical-align: middle; margin: 0 3px 0 10px; }}
  #gfo-controls {{ position: absolute; left: 12px; right: 12px; bottom: 10px; background: rgba(255,255,255,0.85);
                  padding: 6px 10px; border-radius: 6px; }}
  #gfo-controls .row {{ display: flex; align-items: center; gap: 8px; }}
  #gfo-slider {{ flex: 1; }}
  #gfo-strip {{ display: block; width: 100%; height: 5px; image-rendering: pixelated; margin-top: 3px; }}
  #gfo-label {{ font-variant-numeric: tabular-nums; white-space: pre; }}
</style>
</head>
<body>
<div id="meshcat-pane"></div>
<div id="gfo-info">
  <h1>{title}</h1>
  <div>{subtitle}</div>
  <div>{legend}</div>
</div>
<div id="gfo-controls">
  <div class="row">
    <button id="gfo-play">play</button>
    <button id="gfo-camera" title="frame the grasp or the whole robot (key g)">grasp</button>
    <select id="gfo-speed" title="playback speed"><option value="0.25">0.25x</option>
      <option value="1" selected>1x</option><option value="4">4x</option></select>
    <input id="gfo-slider" type="range" min="0" max="0" step="1" value="0" aria-label="time">
    <span id="gfo-label"></span>
  </div>
  <canvas id="gfo-strip" height="1"
          title="status per frame: green optimal, orange not converged, red infeasible"></canvas>
</div>
<script>{bundle}</script>
<script id="gfo-data" type="application/json">{data}</script>
<script>{player}</script>
</body>
</html>
"""


def render(scene: ViewScene) -> str:
    """The page's HTML text."""
    data = scene_data(scene)
    hands = data["sizes"]["hands"]
    swatch = '<span class="swatch" style="background: rgb({})"></span>'

    def per_hand(values: list[float], fmt: str, names: list[str]) -> str:
        """One value, or ``name value`` per hand when the hands' differ."""
        if len({f"{v:.3g}" for v in values}) <= 1:
            return fmt.format(values[0]) if values else ""
        return ", ".join(f"{html.escape(n or 'hand')} {fmt.format(v)}" for n, v in zip(names, values, strict=True))

    cones = per_hand([1000 * h["cone_height"] for h in hands], "{:.0f} mm", [h["name"] for h in hands])
    legend = [
        swatch.format(",".join(str(int(255 * c)) for c in COLORS["cone"]))
        + f"friction cone (height {cones}, radius mu x height)",
    ]
    pushing = [h for h in hands if h["force_max"] > 0]
    if scene.force is not None and pushing:
        mm_per_n = [1000 * h["force_scale"] for h in pushing]
        scales = per_hand(mm_per_n, "{:.3g} mm/N", [h["name"] for h in pushing])
        per = " (scaled per hand)" if len({f"{v:.3g}" for v in mm_per_n}) > 1 else ""
        longest = ", ".join(f"{h['force_max']:.3g} N" for h in pushing)
        legend.append(
            f"force arrow{per}: {scales} (longest {longest}); "
            'colour = friction use ||c_t||/(mu c_z) 0<span class="bar"></span>1'
        )
    elif scene.force is not None:
        legend.append("no force arrows: no step shown has forces (infeasible)")
    if scene.torque_use is not None:
        legend.append('hand links: torque use of their joint 0<span class="bar torque"></span>1 (at a limit)')
    if scene.force is not None:
        legend.append("red border: infeasible step; bar below the slider: status per frame")
    # a JSON text inside <script>: only "</" could end it early
    data_text = json.dumps(data, separators=(",", ":"), allow_nan=False).replace("</", "<\\/")
    player = resources.files("gfocli.view").joinpath("player.js").read_text(encoding="utf-8")
    return _PAGE.format(
        title=html.escape(scene.title), subtitle=html.escape(scene.subtitle), legend="<br>".join(legend),
        bundle=meshcat_bundle().replace("</script", "<\\/script"), data=data_text, player=player,
    )


def write(scene: ViewScene, output: str | Path) -> Path:
    """Write the page to ``output`` (parent folders created); returns the path."""
    out = Path(output)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(render(scene), encoding="utf-8")
    except OSError as err:
        raise GfoError(f"{out}: cannot write the view: {err.strerror or err}") from err
    return out
