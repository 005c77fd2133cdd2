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


def screenshot(page: Path, frame: int, out: Path) -> np.ndarray:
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
