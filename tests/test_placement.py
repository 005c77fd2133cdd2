"""Contacts placed from geometry (``at: surface``, ``gfocli.build.placement``), ``gfo scenario contacts``, and
the contacts' gap and normal angle along the trajectory (``gfocli.analysis.contact_gap``).

The shipped ball scenarios: the tri-Allegro fingertip frames lie on the 100 mm ball (its generator keeps
them there), the allegro-pinch ones do not (1.6 mm and 1.8 mm outside the 60 mm ball, 2.7 mm inside):
there the placed contacts are tested against their construction, and frozen ones against placed ones.
"""

from __future__ import annotations

import re
import sys
from collections.abc import Callable
from pathlib import Path

import h5py
import numpy as np
import pytest
import yaml
from click.testing import CliRunner

from gfocli import open_results
from gfocli.analysis.drift import contact_geometry
from gfocli.cli import cli
from gfocli.inputs import load_scenario, make_builder
from gfocli.solvers import SolverSettings
from gfocli.solvers.sequence import SequenceSolver

sys.path.insert(0, str(Path(__file__).parent))
from problems import box_stl  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
SCENARIOS = REPO / "scenarios"
PINCH = SCENARIOS / "allegro-pinch.yaml"
TRI = SCENARIOS / "tri-allegro-ball.yaml"
BALL = {"type": "sphere", "radius": 0.05}  # the tri-Allegro's ball (tri_allegro/generate_tri_allegro.py)


def variant(src: Path, out: Path, edit: Callable[[dict], None]) -> Path:
    """A copy of a shipped scenario (paths made absolute) changed by ``edit``."""
    d = yaml.safe_load(src.read_text())
    if "urdf" in d["robot"]:
        d["robot"]["urdf"] = str((src.parent / d["robot"]["urdf"]).resolve())
    d["trajectory"]["file"] = str((src.parent / d["trajectory"]["file"]).resolve())
    edit(d)
    out.write_text(yaml.safe_dump(d, sort_keys=False))
    return out


def placed(at: object = "surface", shape: dict | None = None) -> Callable[[dict], None]:
    def edit(d: dict) -> None:
        if shape is not None:
            d["object"]["shape"] = shape
        for c in d["contacts"]:
            c.pop("normal", None)
            c.pop("offset", None)
            c["at"] = at
    return edit


def one_error_line(res, *words: str) -> str:
    assert res.exit_code == 2, res.output
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1, res.stderr
    for w in words:
        assert w in lines[0], lines[0]
    return lines[0]


# -- placement ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("src,shape,step", [(PINCH, None, 0), (TRI, BALL, 0), (TRI, BALL, 60)])
def test_placed_contact_lies_on_the_sphere(tmp_path, src, shape, step):
    """|p - centre| = r to 1e-9 at the reference step, the normal towards the centre."""
    at = "surface" if step == 0 else {"surface": True, "step": step}
    b = make_builder(load_scenario(variant(src, tmp_path / "v.yaml", placed(at, shape))))
    r = b.scenario.object.shape.parameters["radius"]
    geo = b.geometry(step)
    d = geo.contact_position - geo.object_position
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), r, rtol=0, atol=1e-9)
    np.testing.assert_allclose(geo.contact_frame[:, :, 2], -d / r, atol=1e-9)
    assert [p.step for p in b.placements] == [step] * len(b.scenario.contacts)


def test_placed_contact_on_a_box_face_has_its_normal(tmp_path):
    box = {"type": "box", "size": [0.06, 0.05, 0.07]}
    b = make_builder(load_scenario(variant(PINCH, tmp_path / "v.yaml", placed(shape=box))))
    points, normals = contact_geometry(b.problem(0))  # object frame
    half = 0.5 * np.array(box["size"])
    for p, n in zip(points, normals, strict=True):
        axis = int(np.argmax(np.abs(n)))
        face = np.zeros(3)
        face[axis] = np.sign(p[axis])
        np.testing.assert_allclose(n, -face, atol=1e-9)  # inward: minus the face's outward normal
        assert abs(abs(p[axis]) - half[axis]) < 1e-9  # on that face
        others = [j for j in range(3) if j != axis]
        assert np.all(np.abs(p[others]) <= half[others] + 1e-12)


@pytest.mark.parametrize("shape", [{"type": "capsule", "radius": 0.02, "length": 0.03},
                                   {"type": "cylinder", "radius": 0.028, "length": 0.05}])
def test_placed_contact_lies_on_the_capsule_and_cylinder(tmp_path, shape):
    from gfocli.model.shapes import normal_angle, signed_distance

    b = make_builder(load_scenario(variant(PINCH, tmp_path / "v.yaml", placed(shape=shape))))
    points, normals = contact_geometry(b.problem(0))
    params = {k: v for k, v in shape.items() if k != "type"}
    gap, inward = signed_distance(shape["type"], params, points)
    np.testing.assert_allclose(gap, 0.0, atol=1e-9)
    assert normal_angle(normals, inward).max() < 1e-9


def test_a_normal_or_at_is_needed(tmp_path):
    def drop(d: dict) -> None:
        d["contacts"][0].pop("normal")
    one_error_line(_contacts_cli(variant(PINCH, tmp_path / "v.yaml", drop)), "contacts[0]", "'normal'", "at: surface")


def test_placed_on_a_mesh_as_on_the_same_box(tmp_path):
    """Apart from the fingertips (a box inside the ball they hold, within a loosened contact_tolerance): the
    nearest points are unique."""
    size = [0.02, 0.016, 0.024]
    mesh = {"type": "mesh", "file": str(box_stl(tmp_path / "box.stl", tuple(size)))}
    def apart(shape: dict) -> Callable[[dict], None]:
        def edit(d: dict) -> None:
            placed(shape=shape)(d)
            d["contact_tolerance"] = 0.02  # the links are up to ~5 mm from the box: placed all the same
        return edit

    a = make_builder(load_scenario(variant(PINCH, tmp_path / "a.yaml", apart({"type": "box", "size": size}))))
    m = make_builder(load_scenario(variant(PINCH, tmp_path / "m.yaml", apart(mesh))))
    for pa, pm in zip(a.placements, m.placements, strict=True):
        np.testing.assert_allclose(pm.point_object, pa.point_object, atol=1e-8)  # single-precision vertices
        np.testing.assert_allclose(pm.normal, pa.normal, atol=1e-6)
        assert pa.link_gap > 1e-3 and pm.link_gap == pytest.approx(pa.link_gap, abs=1e-8)


def test_pinch_placement_is_the_radial_projection_of_the_fingertip(tmp_path):
    """The allegro fingertips' collision spheres are centred at the tip frames: the surface point nearest
    to one is the ball's point on the line from its centre through the tip frame's origin. The shipped
    offsets (the tip frames' origins) lie on the ball to a few micrometres (scenarios/make_allegro_pinch.py)."""
    hand = make_builder(load_scenario(PINCH)).geometry(0)
    b = make_builder(load_scenario(variant(PINCH, tmp_path / "v.yaml", placed())))
    geo = b.geometry(0)
    d = hand.contact_position - hand.object_position
    gap = np.linalg.norm(d, axis=1) - 0.03
    assert np.abs(gap).max() < 1e-5  # the shipped offsets are on the surface
    want = hand.object_position + 0.03 * d / np.linalg.norm(d, axis=1)[:, None]
    np.testing.assert_allclose(geo.contact_position, want, atol=1e-9)
    for p, g in zip(b.placements, gap, strict=True):
        assert p.link_gap < -0.012 + g + 1e-9 and p.link_gap == pytest.approx(g - 0.012, abs=1e-9)


def _world_forces(builder, k: int, c: np.ndarray) -> np.ndarray:
    frames = builder.geometry(k).contact_frame
    return np.einsum("nij,nj->ni", frames, c.reshape(len(frames), -1)[:, :3])


@pytest.mark.parametrize("step", [0, 90])
def test_tri_allegro_placed_gives_the_same_optimum_at_its_reference_step(tmp_path, step):
    """The tri-Allegro fingertips lie on the ball: placed at step k, the contacts give the same optimum
    there as the shipped ones (normals at the centre), in the world (the tangent axes differ)."""
    at = "surface" if step == 0 else {"surface": True, "step": step}
    ref = make_builder(load_scenario(TRI))
    b = make_builder(load_scenario(variant(TRI, tmp_path / "v.yaml", placed(at, BALL))))
    settings = SolverSettings(method="newton")
    r0 = SequenceSolver(settings).solve(ref.problem(step))
    r1 = SequenceSolver(settings).solve(b.problem(step))
    assert r0.status.name == r1.status.name == "OPTIMAL"
    assert r1.objective == pytest.approx(r0.objective, rel=1e-8)
    np.testing.assert_allclose(_world_forces(b, step, r1.c), _world_forces(ref, step, r0.c), atol=1e-7)


# -- gfo scenario contacts: freezing --------------------------------------------------------------------
def test_frozen_contacts_give_the_identical_run(tmp_path):
    src = variant(PINCH, tmp_path / "placed.yaml", placed())
    res = CliRunner().invoke(cli, ["scenario", "contacts", str(src)])
    assert res.exit_code == 0, res.output
    assert res.stdout.count("placed at step 0") == 3
    frozen = variant(src, tmp_path / "frozen.yaml", lambda d: d.update(contacts=yaml.safe_load(res.stdout)["contacts"]))
    assert "at:" not in frozen.read_text()
    a, b = make_builder(load_scenario(src)), make_builder(load_scenario(frozen))
    for k in (0, 20, 50):
        pa, pb = a.problem(k), b.problem(k)
        assert np.array_equal(pa.G, pb.G) and np.array_equal(pa.J, pb.J) and np.array_equal(pa.h_e, pb.h_e)
    outs = []
    for scen in (src, frozen):
        out = tmp_path / f"{scen.stem}.h5"
        run = CliRunner().invoke(cli, ["run", str(scen), "-o", str(out), "--steps", "6"])
        assert run.exit_code == 0, run.output
        outs.append(out)
    assert "contact index placed at step 0" in CliRunner().invoke(
        cli, ["run", str(src), "-o", str(tmp_path / "again.h5"), "--steps", "2"]).stderr
    ra, rb = open_results(outs[0]), open_results(outs[1])
    assert np.array_equal(ra.wrench, rb.wrench)
    np.testing.assert_allclose(ra.gap, 0.0, atol=1e-12)  # placed: on the surface at every (held) step
    assert np.array_equal(ra.gap, rb.gap) and np.array_equal(ra.normal_angle, rb.normal_angle)
    with h5py.File(outs[0]) as f:
        assert f["contact/gap"].attrs["units"] == "m" and f["contact/normal_angle"].attrs["units"] == "rad"


# -- the gap along the trajectory ------------------------------------------------------------------------
def test_fingertips_5mm_inside_warn_at_step_0(tmp_path):
    """The tri-Allegro tips are on the 100 mm ball: on a 110 mm one they are 5 mm inside from step 0."""
    out = tmp_path / "inside.h5"
    args = ["run", str(TRI), "-o", str(out), "--steps", "3", "--set", "object.shape={type: sphere, radius: 0.055}"]
    res = CliRunner().invoke(cli, args)
    assert res.exit_code == 0, res.output
    warning = [ln for ln in res.stderr.splitlines() if "off the object's surface" in ln]
    assert len(warning) == 1, res.stderr
    assert "h1_index (t = 0-0.04 s, up to 5 mm inside)" in warning[0]
    assert all(name in warning[0] for name in ("h1_middle", "h2_index", "h3_middle"))
    gap = open_results(out).gap
    np.testing.assert_allclose(gap, -0.005, atol=1e-9)
    # a tolerance above the 5 mm: no warning
    res = CliRunner().invoke(cli, [*args, "--set", "contact_tolerance=0.006"])
    assert res.exit_code == 0 and "off the object's surface" not in res.stderr


def test_a_contact_beyond_the_tolerance_on_one_step_is_caught(tmp_path):
    from gfocli.analysis.contact_gap import GapTracker
    from gfocli.build.object_shape import ObjectGeometry
    from gfocli.scenario.spec import ObjectShape

    b = make_builder(load_scenario(TRI, ["object.shape={type: sphere, radius: 0.05}"]))
    tracker = GapTracker(tuple(b.contact_set.names), ObjectGeometry(ObjectShape("sphere", {"radius": 0.0485})), 1.4e-3)
    G = np.stack([b.problem(k).G for k in range(4)])
    gap, angle = tracker.update_block(b.times[:4], G, b.contact_set.offsets)
    np.testing.assert_allclose(gap, 0.0015, atol=1e-9)
    assert angle.max() < 1e-9  # the shipped normals point at the centre
    assert set(tracker.off_surface) == set(b.contact_set.names)
    assert "1.5 mm outside" in tracker.warning()


def test_shipped_results_without_shape_have_no_gap(tmp_path):
    out = tmp_path / "tri.h5"
    res = CliRunner().invoke(cli, ["-q", "run", str(TRI), "-o", str(out), "--steps", "2"])
    assert res.exit_code == 0, res.output
    with h5py.File(out) as f:
        assert "contact/gap" not in f and "contact/normal_angle" not in f
    assert not open_results(out).has_gap


def test_a_file_missing_one_gap_dataset_is_corrupt(tmp_path):
    out = tmp_path / "pinch.h5"
    assert CliRunner().invoke(cli, ["-q", "run", str(PINCH), "-o", str(out), "--steps", "2"]).exit_code == 0
    csv = CliRunner().invoke(cli, ["export", str(out), "--format", "csv", "-o", str(tmp_path / "p.csv")])
    assert csv.exit_code == 0, csv.output
    header = (tmp_path / "p.csv").read_text().splitlines()[0]
    assert "contact_gap:thumb" in header and "contact_normal_angle:index" in header
    with h5py.File(out, "a") as f:
        del f["contact/normal_angle"]
    res = CliRunner().invoke(cli, ["report", str(out)])
    one_error_line(res, "corrupt", "contact/normal_angle")


def test_view_of_a_placed_scenario_shows_the_placed_contacts(tmp_path):
    from gfocli.view.scene import from_scenario

    src = variant(PINCH, tmp_path / "v.yaml", placed())
    scene = from_scenario(src)
    b = make_builder(load_scenario(src))
    np.testing.assert_allclose(scene.contact_position[0], b.geometry(0).contact_position, atol=1e-15)
    assert "3 contacts placed" in scene.subtitle


# -- bad input: one line, the key and its line, exit 2 ------------------------------------------------------
def _contacts_cli(path: Path, *sets: str):
    return CliRunner().invoke(cli, ["scenario", "contacts", str(path), *[a for s in sets for a in ("--set", s)]])


def test_bad_mesh_files(tmp_path):
    (tmp_path / "bad.stl").write_text("solid nothing here\n")
    for file, why in (("missing.stl", "no such mesh file"), ("bad.stl", "not a mesh file")):
        src = variant(PINCH, tmp_path / "v.yaml", placed(shape={"type": "mesh", "file": str(tmp_path / file)}))
        line = one_error_line(_contacts_cli(src), "object.shape.file", why)
        assert re.match(r".*v\.yaml:\d+: object\.shape\.file: ", line), line


def test_bad_at_values(tmp_path):
    line = one_error_line(_contacts_cli(variant(PINCH, tmp_path / "a.yaml", placed(at="sideways"))),
                          "contacts[0].at", "expected 'surface'", "'sideways'")
    assert re.match(r".*a\.yaml:\d+: contacts\[0\]\.at: ", line), line
    one_error_line(_contacts_cli(variant(PINCH, tmp_path / "b.yaml", placed(at={"surface": True, "stp": 1}))),
                   "contacts[0].at.stp", "unknown key")
    one_error_line(_contacts_cli(variant(PINCH, tmp_path / "c.yaml", placed(at={"surface": True, "step": 999}))),
                   "contacts[0].at", "step 999 is beyond")
    # at together with the shipped normal, in the file (an --set of at replaces the file's normal)
    def both(d: dict) -> None:
        d["contacts"][1]["at"] = "surface"
    line = one_error_line(_contacts_cli(variant(PINCH, tmp_path / "d.yaml", both)), "contacts[1].at", "not both")
    assert re.match(r".*d\.yaml:\d+: ", line), line


def test_at_surface_needs_a_shape(tmp_path):
    line = one_error_line(_contacts_cli(variant(TRI, tmp_path / "v.yaml", placed())), "contacts[0].at",
                          "needs object.shape")
    assert re.match(r".*v\.yaml:\d+: contacts\[0\]\.at: ", line), line


def test_a_link_without_collision_geometry(tmp_path):
    """The DEXMART URDF has no <collision> shapes."""
    src = variant(SCENARIOS / "bottle-pouring-n6.yaml", tmp_path / "v.yaml", placed())
    one_error_line(_contacts_cli(src, "steps=2"), "contacts[0].at", "no collision geometry", "right_thumb")


def test_contact_tolerance_is_range_checked():
    one_error_line(_contacts_cli(PINCH, "contact_tolerance=0.5"), "contact_tolerance", "(0, 0.1]")
    one_error_line(_contacts_cli(PINCH, "contact_tolerance=-1"), "contact_tolerance", "> 0")


def test_placed_on_the_box_by_two_composed_pandas(tmp_path):
    """`robots:` (two example-robot-data Pandas, prefixed): the pads are placed from the composed robot's
    prefixed collision geometry, each on a +-y face of the box with that face's inward normal, and the
    placed grasp solves like the hand-written one (all optimal)."""
    src = SCENARIOS / "dual-panda-box.yaml"
    d = yaml.safe_load(src.read_text())
    d["trajectory"]["file"] = str((src.parent / d["trajectory"]["file"]).resolve())
    for c in d["contacts"]:
        c.pop("normal")
        c.pop("offset")
        c["at"] = "surface"
    path = tmp_path / "dp.yaml"
    path.write_text(yaml.safe_dump(d, sort_keys=False))
    b = make_builder(load_scenario(path))
    points, normals = contact_geometry(b.problem(0))  # object frame
    half = 0.5 * np.array(d["object"]["shape"]["size"])
    for p, n in zip(points, normals, strict=True):
        assert abs(abs(p[1]) - half[1]) < 1e-9  # on a +-y face
        np.testing.assert_allclose(n, [0.0, -np.sign(p[1]), 0.0], atol=1e-9)
    assert sorted(np.sign(points[:, 1])) == [-1, -1, 1, 1]  # each gripper on both faces
    seq = SequenceSolver(SolverSettings(method="newton"))
    statuses = [seq.solve(b.problem(k)).status.name for k in range(0, 101, 10)]
    assert statuses == ["OPTIMAL"] * 11, statuses


def test_a_link_far_outside_the_object_is_refused(tmp_path):
    """A 10 mm ball where the pinch's fingertips hold a 30 mm one: the 12 mm tip spheres are ~8 mm outside
    it, more than contact_tolerance (2 mm): no rigid offset of that length is made up."""
    src = variant(PINCH, tmp_path / "v.yaml", placed(shape={"type": "sphere", "radius": 0.01}))
    line = one_error_line(_contacts_cli(src), "contacts[0].at", "mm from the object at step 0",
                          "contact_tolerance (2 mm)")
    assert re.match(r".*v\.yaml:\d+: contacts\[0\]\.at: link '[^']+' \(of frame '[^']+'\) is [\d.]+ mm", line), line
    res = _contacts_cli(src, "contact_tolerance=0.02")  # 20 mm: placed
    assert res.exit_code == 0, res.output


def test_a_frame_of_no_link_is_refused(tmp_path):
    def edit(d: dict) -> None:
        placed()(d)
        d["contacts"][0]["frame"] = "universe"
    src = variant(PINCH, tmp_path / "v.yaml", edit)
    one_error_line(_contacts_cli(src), "contacts[0].at", "frame 'universe' belongs to no link")


def test_a_composed_robot_link_without_collision_geometry_names_its_source(tmp_path):
    """panda_link8 has no <collision>: the error names the Panda's URDF and its robots: entry, not the
    scenario."""
    src = SCENARIOS / "dual-panda-box.yaml"
    d = yaml.safe_load(src.read_text())
    d["trajectory"]["file"] = str((src.parent / d["trajectory"]["file"]).resolve())
    d["contacts"][2].update(frame="right_panda_link8", at="surface")
    d["contacts"][2].pop("normal")
    d["contacts"][2].pop("offset")
    path = tmp_path / "dp.yaml"
    path.write_text(yaml.safe_dump(d, sort_keys=False))
    line = one_error_line(_contacts_cli(path, "steps=2"), "contacts[2].at", "no collision geometry",
                          "in panda.urdf (robots[1])")
    assert "in dp.yaml" not in line


def test_the_help_example_places_a_contact_given_by_offset_and_normal():
    """``--set contacts[0].at=...`` (the ``gfo scenario contacts --help`` example) places a contact the file
    gives by offset and normal: the override replaces them; both given by overrides is still an error."""
    example = "contacts[0].at={surface: true, step: 40}"
    assert example in CliRunner().invoke(cli, ["scenario", "contacts", "--help"]).stdout
    res = _contacts_cli(PINCH, example)
    assert res.exit_code == 0, res.output
    assert "contact index placed at step 40" in res.stdout
    assert "name: middle" in res.stdout and "normal: {point: [0.0, 0.0, 0.0]}" in res.stdout  # the others as given
    one_error_line(_contacts_cli(PINCH, example, "contacts[0].normal={axis: z}"), "contacts[0]", "not both")
