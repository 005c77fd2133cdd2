"""``gfo view`` and the stored geometry it draws: the world geometry of the results file (physics: the
world forces balance the object wrench), the HTML page (self-contained, offline), the bad inputs, and the
page in a real browser (headless Chromium: the canvas shows the robot and the cones, at two slider times).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
from dataclasses import replace
from pathlib import Path

import h5py
import numpy as np
import pytest
from click.testing import CliRunner

from gfocli.build.builder import ProblemBuilder, load_robot
from gfocli.cli import cli
from gfocli.results import GEOMETRY_DATASETS, open_results
from gfocli.scenario import Scenario
from gfocli.view import friction_use, torque_use
from gfocli.view.mesh import decimate
from gfocli.view.robot_visuals import load_visuals

sys.path.insert(0, str(Path(__file__).parent))
from test_scenario import BASE_YAML, write_tiny_hand  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
SCENARIOS = REPO / "scenarios"
PINCH = SCENARIOS / "allegro-pinch.yaml"


def invoke(*args: object):
    return CliRunner().invoke(cli, [str(a) for a in args])


@pytest.fixture(scope="module")
def pinch_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The Allegro pinch, every step (51), with the geometry stored."""
    out = tmp_path_factory.mktemp("view") / "pinch.h5"
    result = invoke("-q", "run", PINCH, "-o", out)
    assert result.exit_code == 0, result.output
    return out


@pytest.fixture(scope="module")
def pinch_view(pinch_run: Path) -> Path:
    out = pinch_run.with_name("pinch.html")
    result = invoke("view", pinch_run, "-o", out)
    assert result.exit_code == 0, result.output
    return out


# -- the stored geometry ---------------------------------------------------------------------------------
def test_geometry_is_stored_and_balances_the_object_wrench(pinch_run: Path):
    with open_results(pinch_run) as rf:
        assert rf.has_geometry
        T, n = rf.steps_done, rf.contacts.n
        q = rf.read("robot/q")
        pos, frames = rf.read("contact/position_world"), rf.read("contact/frame_world")
        force, R_o = rf.read("contact/force_world"), rf.read("object/rotation")
        p_o = rf.read("object/position")
        wrench = rf.wrench
        h_e = rf.read("problem/wrench")
        robot_joints = tuple(rf.read("robot/joint_name"))
        assert rf.scenario_path == str(PINCH.resolve())
    assert q.shape == (T, len(robot_joints)) and pos.shape == (T, n, 3) and frames.shape == (T, n, 3, 3)
    assert force.shape == (T, n, 3) and R_o.shape == (T, 3, 3) and p_o.shape == (T, 3)
    # contact frames are rotations; the world force is R_ci c_i
    eye = np.broadcast_to(np.eye(3), frames.shape)
    np.testing.assert_allclose(np.swapaxes(frames, -1, -2) @ frames, eye, atol=1e-12)
    np.testing.assert_allclose(force, np.einsum("tnij,tnj->tni", frames, wrench[..., :3]), atol=1e-12)
    # G c = h_e (object frame): the world forces sum to R_o h_e[:3], and their moments about p_o to R_o h_e[3:]
    np.testing.assert_allclose(force.sum(axis=1), np.einsum("tij,tj->ti", R_o, h_e[:, :3]), atol=1e-5)
    moment = np.cross(pos - p_o[:, None, :], force).sum(axis=1)
    np.testing.assert_allclose(moment, np.einsum("tij,tj->ti", R_o, h_e[:, 3:]), atol=1e-6)
    # the stored geometry is the builder's, step by step
    builder = ProblemBuilder(Scenario.load(PINCH))
    for k in (0, T - 1):
        points, fr = builder.contact_points(k)
        np.testing.assert_allclose(pos[k], points, atol=1e-12)
        np.testing.assert_allclose(frames[k], fr, atol=1e-12)
        np.testing.assert_allclose(q[k], builder.q(k), atol=0)
    # the normal (z) points at the ball's centre, the object frame's origin
    to_centre = p_o[:, None, :] - pos
    to_centre /= np.linalg.norm(to_centre, axis=2, keepdims=True)
    np.testing.assert_allclose(frames[..., :, 2], to_centre, atol=1e-9)


def test_builder_geometry_after_problem_equals_fresh_kinematics():
    builder = ProblemBuilder(Scenario.load(PINCH))
    builder.problem(7)
    cached = builder.geometry(7)  # from the problem's kinematics
    fresh_points, fresh_frames = builder.contact_points(7)
    np.testing.assert_allclose(cached.contact_position, fresh_points, atol=1e-12)
    np.testing.assert_allclose(cached.contact_frame, fresh_frames, atol=1e-12)
    far = builder.geometry(30)  # not built: computed
    np.testing.assert_allclose(far.contact_position, builder.contact_points(30)[0], atol=1e-12)


def test_no_store_problem_leaves_the_geometry_out_and_view_says_how_to_get_it(tmp_path: Path):
    out = tmp_path / "small.h5"
    assert invoke("-q", "run", PINCH, "--steps", "3", "--no-store-problem", "-o", out).exit_code == 0
    with h5py.File(out) as f:
        assert not any(d in f for d in GEOMETRY_DATASETS)
    result = invoke("view", out)
    assert result.exit_code == 2
    line = result.stderr.strip()
    assert "\n" not in line and "Traceback" not in result.output
    assert "no stored geometry" in line and "--no-store-problem" in line and "gfo view SCENARIO.yaml --step" in line
    assert not (tmp_path / "small-view.html").exists()


def test_file_of_an_older_version_gets_the_same_hint(pinch_run: Path, tmp_path: Path):
    old = tmp_path / "old.h5"
    shutil.copy(pinch_run, old)
    with h5py.File(old, "a") as f:  # as gfocli wrote it before the geometry (nor store_geometry) existed
        for d in (*GEOMETRY_DATASETS, "robot/joint_name"):
            del f[d]
        del f.attrs["store_geometry"]
    result = invoke("view", old)
    assert result.exit_code == 2
    assert "no stored geometry" in result.stderr and "older gfocli" in result.stderr


# -- the page ----------------------------------------------------------------------------------------------
def test_page_is_self_contained(pinch_view: Path):
    text = pinch_view.read_text()
    assert '<meta name="generator" content="gfo view">' in text
    assert "<script src" not in text and "<link" not in text  # nothing is fetched
    assert "MeshCat" in text and 'id="gfo-data"' in text
    assert 0.5e6 < pinch_view.stat().st_size < 5e6


def test_view_of_a_scenario_step(tmp_path: Path):
    out = tmp_path / "step.html"
    result = invoke("view", PINCH, "--time", "0.5", "-o", out)
    assert result.exit_code == 0, result.output
    assert '"status":["not solved"]' in out.read_text()
    bad = invoke("view", PINCH, "--step", "9999", "-o", tmp_path / "x.html")
    assert bad.exit_code == 2 and "--step 9999 is out of range" in bad.stderr
    assert invoke("view", PINCH, "--every", "3").exit_code == 2  # --every is for results files


def test_a_grasp_without_force_closure_can_be_viewed_before_solving(tmp_path: Path):
    """Two contacts (G of rank 5): gfo run refuses the scenario, gfo view shows its contacts."""
    text = BASE_YAML.replace("  - name: c\n    frame: c_tip\n    mu: 0.6\n    normal: {point: [0, 0, 0]}\n", "")
    path = write_tiny_hand(tmp_path, text)
    run = invoke("run", path, "-o", tmp_path / "x.h5")
    assert run.exit_code == 2 and "rank 5 < 6" in run.stderr
    result = invoke("view", path, "--step", "3", "-o", tmp_path / "two.html")
    assert result.exit_code == 0, result.output
    assert '"names":["a","b"]' in (tmp_path / "two.html").read_text()


def test_view_does_not_overwrite_a_foreign_file(pinch_run: Path, tmp_path: Path):
    foreign = tmp_path / "notes.html"
    foreign.write_text("<html>my notes</html>")
    result = invoke("view", pinch_run, "-o", foreign)
    assert result.exit_code == 2 and "not overwriting" in result.stderr
    assert foreign.read_text() == "<html>my notes</html>"


def test_view_help_has_an_example():
    result = invoke("view", "--help")
    assert result.exit_code == 0 and "gfo view " in result.stdout.split("Examples:")[1]


# -- colours and meshes ---------------------------------------------------------------------------------------
def test_friction_use_is_the_cone_ratio():
    w = np.array([[[0.3, 0.4, 1.0, 0.0], [0.0, 0.0, 2.0, 0.01], [0.6, 0.8, 1.0, 0.0]]])
    use = friction_use(w, ("pcwf", "sfc", "pcwf"), np.array([1.0, 0.5, 1.0]), np.array([1.0, 0.02, 1.0]))
    np.testing.assert_allclose(use, [[0.5, np.hypot(0.0, 0.01 / 0.02) / 2.0, 1.0]], rtol=1e-12)


def test_torque_use_is_zero_mid_range_and_one_at_a_limit():
    tau = np.array([[0.0, 0.5, -1.0, 0.2, np.nan]])
    lo = np.array([[-1.0, -1.0, -1.0, 0.0, -1.0]])
    hi = np.array([[1.0, 1.0, 1.0, np.inf, 1.0]])
    u = torque_use(tau, lo, hi)
    np.testing.assert_allclose(u[0, :3], [0.0, 0.5, 1.0], atol=1e-12)
    assert np.isnan(u[0, 3]) and np.isnan(u[0, 4])


def test_decimate_caps_faces_and_keeps_the_shape():
    import trimesh

    sphere = trimesh.creation.icosphere(subdivisions=5, radius=0.05)  # 20480 faces
    v, f = decimate(np.asarray(sphere.vertices), np.asarray(sphere.faces), 800)
    assert 100 < len(f) <= 800 and f.max() < len(v)
    np.testing.assert_allclose(np.linalg.norm(v, axis=1), 0.05, rtol=0.1)  # still a 50 mm sphere


def _decimate_by_rows(v, f, max_faces):
    """The clustering of :func:`decimate` with NumPy's row-wise unique (its form before the flat keys)."""
    lo, extent, cells = v.min(axis=0), float(np.max(v.max(axis=0) - v.min(axis=0))), 256
    while cells >= 2:
        keys = np.floor((v - lo) / (extent / cells)).astype(np.int64)
        inverse = np.unique(keys, axis=0, return_inverse=True)[1].reshape(-1)
        nf = inverse[f]
        keep = (nf[:, 0] != nf[:, 1]) & (nf[:, 1] != nf[:, 2]) & (nf[:, 0] != nf[:, 2])
        first = np.unique(np.sort(nf[keep], axis=1), axis=0, return_index=True)[1]
        if len(first) <= max_faces:
            break
        cells = int(cells * 0.8)
    faces = inverse[f][keep][np.sort(first)]
    counts = np.bincount(inverse).astype(float)
    merged = np.stack([np.bincount(inverse, weights=v[:, i]) for i in range(3)], axis=1) / counts[:, None]
    used, remap = np.unique(faces, return_inverse=True)
    return merged[used], remap.reshape(-1, 3)


@pytest.mark.parametrize("max_faces", [50, 800, 5000])
def test_decimate_with_flat_keys_is_the_row_wise_clustering(max_faces):
    import trimesh

    rng = np.random.default_rng(3)
    mesh = trimesh.creation.icosphere(subdivisions=5, radius=0.05)
    v = np.asarray(mesh.vertices) * rng.uniform(0.5, 2.0, 3) + rng.normal(0, 1e-3, (len(mesh.vertices), 3))
    f = np.asarray(mesh.faces, dtype=np.int64)
    got, want = decimate(v, f, max_faces), _decimate_by_rows(v, f, max_faces)
    assert np.array_equal(got[0], want[0]) and np.array_equal(got[1], want[1])


def test_row_keys_order_rows_as_lexicographic_sort_does():
    from gfocli.view.mesh import _row_keys

    rows = np.random.default_rng(0).integers(0, 7, (500, 3))
    want_first = np.unique(rows, axis=0, return_index=True)[1]
    flat = _row_keys(rows, 7)  # one int64 per row, in the rows' lexicographic order
    assert flat.dtype == np.int64 and np.array_equal(np.unique(flat, return_index=True)[1], want_first)
    records = _row_keys(rows, 2**21)  # base**3 does not fit: records, equal exactly when the rows are
    assert records.dtype.kind == "V"
    assert np.array_equal(np.sort(np.unique(records, return_index=True)[1]), np.sort(want_first))


def test_a_mesh_file_is_loaded_and_decimated_once_per_file():
    """Two copies of a robot (the two Pandas) share their link meshes: the second is the first's arrays."""
    from gfocli.view import robot_visuals

    robot_visuals._decimated_mesh.cache_clear()
    robot = load_robot(Scenario.load(SCENARIOS / "dual-panda-box.yaml"))
    meshes = load_visuals(robot, max_faces=600)
    info = robot_visuals._decimated_mesh.cache_info()
    assert len(meshes) == 22 and info.misses == 10 and info.hits == 12  # 22 visuals of 10 mesh files
    assert all(len(m.faces) <= 600 for m in meshes)


@pytest.mark.parametrize("scenario, kinds", [
    ("allegro-pinch.yaml", "meshes"),  # example-robot-data, package:// STL meshes
    ("bottle-pouring-n6.yaml", "shapes"),  # boxes, cylinders, spheres
])
def test_robot_visuals_load(scenario: str, kinds: str):
    robot = load_robot(Scenario.load(SCENARIOS / scenario))
    meshes = load_visuals(robot, max_faces=600)
    assert len(meshes) >= 15
    assert all(len(m.faces) <= (600 if kinds == "meshes" else 1000) for m in meshes)
    moving = [m for m in meshes if m.joint >= 0]
    assert moving and all(0 <= m.joint < len(robot.joint_names) for m in moving)


def test_urdf_without_visuals_draws_the_contacts_alone(tmp_path: Path):
    """The tiny hand of tests/test_scenario.py has no <visual>: the page has no robot mesh, but the contacts,
    cones and forces of every step."""
    path = write_tiny_hand(tmp_path)
    assert load_visuals(load_robot(Scenario.load(path))) == []
    results, page = tmp_path / "tiny.h5", tmp_path / "tiny.html"
    assert invoke("-q", "run", path, "-o", results).exit_code == 0
    result = invoke("view", results, "-o", page)
    assert result.exit_code == 0, result.output
    text = page.read_text()
    assert '"meshes":[]' in text and '"names":["a","b","c"]' in text and '"force":"' in text


def test_robot_files_moved_away_need_scenario(tmp_path: Path):
    (tmp_path / "run").mkdir()
    path = write_tiny_hand(tmp_path / "run")
    results = tmp_path / "tiny.h5"
    assert invoke("-q", "run", path, "-o", results).exit_code == 0
    moved = tmp_path / "moved"
    shutil.move(tmp_path / "run", moved)
    result = invoke("view", results, "-o", tmp_path / "a.html")
    assert result.exit_code == 2 and "--scenario" in result.stderr and "\n" not in result.stderr.strip()
    result = invoke("view", results, "-o", tmp_path / "a.html", "--scenario", moved / "tiny.yaml")
    assert result.exit_code == 0, result.output


# -- in a browser -------------------------------------------------------------------------------------------
def _chromium() -> str | None:
    for name in ("chromium", "chromium-browser", "google-chrome"):
        path = shutil.which(name)
        if path:
            return path
    if os.environ.get("CI") == "true":
        pytest.fail("CI=true but no chromium: .ci/run installs it (apt-get install chromium)")
    pytest.skip("no chromium on this machine (CI installs it): apt-get install chromium")
    return None


def screenshot(page: Path, frame: int | str, out: Path) -> np.ndarray:
    """A headless-Chromium screenshot of the page at a slider frame, as (H, W, 3) floats in [0, 1]."""
    import matplotlib.image

    browser = _chromium()
    with tempfile.TemporaryDirectory() as profile:
        subprocess.run(
            [browser, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
             "--disable-background-networking", "--disable-component-update", "--disable-sync",
             f"--user-data-dir={profile}", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
             "--window-size=1000,700", "--virtual-time-budget=5000", f"--screenshot={out}",
             f"{page.resolve().as_uri()}#frame={frame}"],
            check=True, capture_output=True, timeout=120,
        )
    return matplotlib.image.imread(out)[..., :3]


def _robot_pixels(img: np.ndarray) -> float:
    """Share of grey-blue pixels darker than the background (the robot's colour, shaded)."""
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    return float(np.mean((b < 0.8) & (b > 0.2) & (b - r > 0.01) & (b - r < 0.12) & (np.abs(r - g) < 0.05)))


def _cone_pixels(img: np.ndarray) -> float:
    """Share of clearly blue pixels (the friction cones)."""
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    return float(np.mean((b - r > 0.25) & (b - g > 0.1)))


def _red_border(img: np.ndarray) -> float:
    """Share of the 4-pixel frame round the image that is the infeasible marker's red."""
    edge = np.concatenate([img[:4].reshape(-1, 3), img[-4:].reshape(-1, 3), img[:, :4].reshape(-1, 3),
                           img[:, -4:].reshape(-1, 3)])
    return float(np.mean((edge[:, 0] > 0.7) & (edge[:, 1] < 0.3) & (edge[:, 2] < 0.3)))


def test_page_in_a_browser_shows_robot_and_cones_at_two_times(pinch_run: Path, tmp_path: Path):
    # the pinch with its last 6 steps marked infeasible (as a run records them: status, NaN wrenches)
    marked = tmp_path / "marked.h5"
    shutil.copy(pinch_run, marked)
    with h5py.File(marked, "a") as f:
        f["solver/status"][45:] = 2
        for name in ("contact/wrench", "contact/force_world", "joint/torque"):
            f[name][45:] = np.nan
    page = tmp_path / "marked.html"
    assert invoke("view", marked, "-o", page).exit_code == 0
    first = screenshot(page, 0, tmp_path / "first.png")
    middle = screenshot(page, 40, tmp_path / "middle.png")
    last = screenshot(page, 50, tmp_path / "last.png")
    for img in (first, middle, last):
        assert img.std() > 0.05  # not blank
        assert _robot_pixels(img) > 0.05  # the hand
        assert _cone_pixels(img) > 0.002  # the cones
    # the ball fills from 40 to 80 g: the force arrows grow, the slider and its label move
    assert np.mean(np.any(np.abs(first - middle) > 0.1, axis=2)) > 0.001
    # an infeasible step is framed in red, a solved one is not
    assert _red_border(first) < 0.01 and _red_border(middle) < 0.01
    assert _red_border(last) > 0.9
    # the grasp view (the page's "grasp" button) comes closer: the cones fill more of the image
    grasp = screenshot(page, "40&camera=grasp", tmp_path / "grasp.png")
    assert _cone_pixels(grasp) > 1.5 * _cone_pixels(middle)


# -- sizes and camera (gfocli/view/sizes.py), without a browser --------------------------------------------
def _pinch_scene(width: float = 0.06, force: float = 8.0, far_hand: float | None = None):
    """A synthetic pinch: two fingertips ``width`` apart squeezing a ball at the origin with up to ``force``
    [N] over 3 frames, a 20 mm box per fingertip as its 'link'; ``far_hand``: a second hand 0.5 m away
    pushing with that force."""
    from gfocli.view.robot_visuals import VisualMesh
    from gfocli.view.scene import ViewScene

    F = 3
    pos = [[width / 2, 0, 0], [-width / 2, 0, 0]]
    normal = [[-1.0, 0, 0], [1.0, 0, 0]]
    hands = ["right", "right"]
    if far_hand is not None:
        pos.append([0.0, 0.5, 0.0])
        normal.append([0.0, -1.0, 0.0])
        hands.append("left")
    n = len(pos)
    position = np.broadcast_to(np.array(pos), (F, n, 3)).copy()
    nrm = np.broadcast_to(np.array(normal), (F, n, 3)).copy()
    mag = np.array([force] * 2 + ([far_hand] if far_hand is not None else []))
    force_w = nrm * (mag[None, :, None] * np.linspace(0.5, 1.0, F)[:, None, None])
    box = 0.01 * np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=np.float32)
    meshes = [VisualMesh(f"tip{i}", -1, box, np.array([[0, 1, 2]], dtype=np.uint32)) for i in range(n)]
    placements = np.zeros((F, n, 12), dtype=np.float32)
    placements[..., :9] = np.eye(3).reshape(-1)
    placements[..., 9:] = position - 0.01 * nrm  # the tip's centre just outside the contact
    return ViewScene(
        title="pinch", subtitle="", times=np.arange(F, dtype=float), steps=np.arange(F), status=["optimal"] * F,
        meshes=meshes, links=[m.link for m in meshes], placements=placements, mesh_torque_joint=[-1] * n,
        torque_use=None, contact_names=tuple(f"c{i}" for i in range(n)), contact_models=("pcwf",) * n,
        mu=np.full(n, 0.5), contact_position=position, contact_normal=nrm, force=force_w,
        friction_use=np.zeros((F, n)), object_position=np.zeros((F, 3)), object_rotation=np.tile(np.eye(3), (F, 1, 1)),
        object_shape={"type": "sphere", "radius": width / 2}, contact_hands=tuple(hands),
    )


def _longest_arrows(scene) -> np.ndarray:
    from gfocli.view.html import scene_data

    scale = np.array(scene_data(scene)["sizes"]["force_scale"])
    return np.nanmax(np.linalg.norm(scene.force, axis=2), axis=0) * scale  # (n,) [m]


def _all_points(scene) -> np.ndarray:
    """Every vertex of every mesh at every frame, every contact point, the object's centre."""
    link = {name: i for i, name in enumerate(scene.links)}
    out = [scene.contact_position.reshape(-1, 3), scene.object_position]
    for m in scene.meshes:
        pl = scene.placements[:, link[m.link]].astype(float)
        R, p = pl[:, :9].reshape(-1, 3, 3), pl[:, 9:]
        out.append((np.einsum("fij,vj->fvi", R, m.vertices.astype(float)) + p[:, None, :]).reshape(-1, 3))
    return np.concatenate(out)


def _assert_in_view(scene, camera: str = "camera", points: np.ndarray | None = None) -> None:
    """Every point of the scene (or ``points``) is in front of the page's ``camera`` and inside its field of
    view (vertical fov; horizontal for a page ASPECT times wider than high), world z up."""
    import math

    from gfocli.view.html import scene_data
    from gfocli.view.sizes import ASPECT

    cam = scene_data(scene)[camera]
    eye, target = np.array(cam["position"]), np.array(cam["target"])
    forward = (target - eye) / np.linalg.norm(target - eye)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    v = (_all_points(scene) if points is None else points) - eye
    depth = v @ forward
    assert depth.min() > 0.01  # in front of the camera, beyond three.js's near plane
    t = math.tan(math.radians(cam["fov"] / 2))
    assert np.max(np.abs(v @ up) / depth) <= t
    assert np.max(np.abs(v @ right) / depth) <= ASPECT * t


def test_a_6cm_pinch_gets_arrows_a_few_cm_long():
    from gfocli.view.sizes import ARROW_FRACTION, sizes

    scene = _pinch_scene(0.06, force=8.0)
    sz = sizes(scene)
    assert sz.hands == ("right",) and sz.hand_size[0] == pytest.approx(0.06)
    arrows = _longest_arrows(scene)
    np.testing.assert_allclose(arrows, ARROW_FRACTION * 0.06, rtol=1e-9)  # 36 mm
    assert np.all((arrows >= 0.3 * 0.06) & (arrows <= 1.0 * 0.06)) and arrows.min() > 0.02  # past a 10 mm tip
    assert 0.1 * 0.06 <= sz.cone_height[0] <= 0.3 * 0.06
    _assert_in_view(scene)


def test_arrows_are_scaled_per_hand():
    """A hand that pushes 100 N does not shrink the pinch's arrows: each hand's longest arrow is a fixed
    fraction of its own size (0.06 m for the pinch, the span of the scene for the single-contact hand)."""
    from gfocli.view.sizes import ARROW_FRACTION, sizes

    scene = _pinch_scene(0.06, force=8.0, far_hand=100.0)
    sz = sizes(scene)
    assert sz.hands == ("right", "left")
    arrows = _longest_arrows(scene)
    np.testing.assert_allclose(arrows[:2], ARROW_FRACTION * 0.06, rtol=1e-9)
    np.testing.assert_allclose(arrows[2], ARROW_FRACTION * sz.hand_size[1], rtol=1e-9)
    assert 0.06 <= sz.hand_size[1] <= 0.51
    _assert_in_view(scene)


def test_legend_gives_each_hands_scale(monkeypatch: pytest.MonkeyPatch):
    from gfocli.view import html as page

    monkeypatch.setattr(page, "meshcat_bundle", lambda: "")
    text = page.render(_pinch_scene(0.06, force=8.0, far_hand=100.0))
    legend = text.split('<div id="gfo-info">')[1].split("</div>\n</div>")[0]
    assert "scaled per hand" in legend and "right 4.5 mm/N" in legend and "left " in legend
    assert "longest 8 N, 100 N" in legend


def test_pinch_run_arrows_and_camera(pinch_run: Path):
    """The Allegro pinch of a 60 mm ball: the longest arrow is 0.6 of the hand's size (the three
    fingertips' spread), a few cm; the camera frames the whole hand and the ball at every frame."""
    from gfocli.view.scene import from_results
    from gfocli.view.sizes import ARROW_FRACTION, sizes

    scene = from_results(pinch_run)
    sz = sizes(scene)
    assert 0.04 <= sz.hand_size[0] <= 0.08
    assert np.nanmax(_longest_arrows(scene)) == pytest.approx(ARROW_FRACTION * sz.hand_size[0], rel=1e-6)
    assert 0.02 <= np.nanmax(_longest_arrows(scene)) <= 0.06
    _assert_in_view(scene)


@pytest.mark.parametrize("name, lo, hi", [
    ("tri-allegro-ball.yaml", 0.06, 0.11),  # three hands around a 100 mm ball, two fingertips each
    ("bottle-pouring-n10.yaml", 0.05, 0.2),  # a dual-arm torso, five fingertips per hand on a bottle
])
def test_shipped_scenarios_cones_and_camera(name: str, lo: float, hi: float):
    from gfocli.view.scene import from_scenario
    from gfocli.view.sizes import CONE_FRACTION, CONE_MIN_FRACTION, sizes

    scene = from_scenario(SCENARIOS / name)
    sz = sizes(scene)
    assert len(sz.hands) >= 2
    assert np.all((sz.hand_size >= lo) & (sz.hand_size <= hi)), sz.hand_size
    assert np.all(sz.cone_height >= CONE_MIN_FRACTION * sz.hand_size - 1e-12)
    assert np.all(sz.cone_height <= CONE_FRACTION * sz.hand_size + 1e-12)
    assert sz.cone_height.min() >= 0.008  # visible: cones of 8 mm or more on these grasps
    _assert_in_view(scene)
    # the "grasp" button's camera: closer, and it still sees every contact point and the object's centre
    from gfocli.view.html import scene_data

    data = scene_data(scene)
    distance = {k: np.linalg.norm(np.subtract(data[k]["position"], data[k]["target"]))
                for k in ("camera", "camera_grasp")}
    assert distance["camera_grasp"] < 0.7 * distance["camera"]
    grasp = np.concatenate([scene.contact_position.reshape(-1, 3), scene.object_position])
    _assert_in_view(scene, "camera_grasp", grasp)


def test_force_scale_option_sets_one_scale_for_every_hand(pinch_run: Path, tmp_path: Path):
    from gfocli.view.html import scene_data
    from gfocli.view.scene import from_results

    out = tmp_path / "scaled.html"
    result = invoke("view", pinch_run, "-o", out, "--force-scale", "20")
    assert result.exit_code == 0, result.output
    text = out.read_text()
    assert "force arrow: 20 mm/N" in text
    scene = replace(from_results(pinch_run), force_scale=0.02)
    assert scene_data(scene)["sizes"]["force_scale"] == [0.02] * 3
    bad = invoke("view", PINCH, "--force-scale", "20", "-o", tmp_path / "x.html")
    assert bad.exit_code == 2 and "--force-scale" in bad.stderr
    assert invoke("view", pinch_run, "--force-scale", "0", "-o", tmp_path / "y.html").exit_code == 2
