"""Results as labelled data: dimension scales read by xarray/netCDF, to_xarray, to_dataframe, CSV/Parquet
export, the Python API page's example."""

from __future__ import annotations

import csv
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import h5py
import numpy as np
import pytest

# the synthetic two-contact run lives with the results-file tests (tests/ is on sys.path under pytest)
from test_results import INFEASIBLE_STEP, JOINTS, synthetic_step, write_mixed, write_synthetic

import gfocli
from gfocli.exceptions import GfoError, ResultsFileError
from gfocli.results import ResultsWriter
from gfocli.results.export import export, step_columns
from gfocli.results.layout import Spec

xr = pytest.importorskip("xarray", reason="the dev extra installs xarray (gfocli[data])")
REPO = Path(gfocli.__file__).resolve().parent.parent


@pytest.fixture
def run_file(tmp_path: Path) -> Path:
    return write_synthetic(tmp_path / "run.h5")


def test_netcdf_readers_get_named_dims_and_coordinates(run_file: Path) -> None:
    """``xr.open_dataset(file, group=...)`` through h5netcdf: named dims, the time/joint/contact
    coordinates, values equal to the file's, one unit per units attribute."""
    with gfocli.open_results(run_file) as r:
        torque, wrench, residual, time = r.torque, r.wrench, r.residual, r.time
        solve_time = r.solve_time
    joint = xr.open_dataset(run_file, group="joint", engine="h5netcdf")
    assert joint["torque"].dims == ("time", "joint")
    assert joint["residual"].dims == ("time", "constraint")
    assert list(joint["joint"].values) == list(JOINTS)
    np.testing.assert_array_equal(joint["time"].values, time)
    np.testing.assert_array_equal(joint["torque"].values, torque)
    assert joint["constraint"].values[0] == "r_j0:lower" and joint["constraint"].values[5] == "r_j0:upper"
    np.testing.assert_array_equal(joint["residual"].sel(constraint="l_j1:upper").values, residual[:, 8])
    contact = xr.open_dataset(run_file, group="contact", engine="h5netcdf")
    assert contact["wrench"].dims == ("time", "contact", "component")
    assert list(contact["component"].values) == ["x", "y", "z"]
    np.testing.assert_array_equal(contact["wrench"].sel(contact="left_thumb", component="z").values,
                                  wrench[:, 1, 2])
    solver = xr.open_dataset(run_file, group="solver", engine="h5netcdf")
    np.testing.assert_array_equal(solver["time"].values, time)  # the time coordinate, not the solve time
    np.testing.assert_array_equal(solver["solve_time"].values, solve_time)
    problem = xr.open_dataset(run_file, group="problem", engine="h5netcdf")
    assert problem["jacobian"].dims == ("time", "wrench_entry", "joint")
    assert list(problem["wrench"].attrs["units_by_wrench_axis"]) == ["N", "N", "N", "N m", "N m", "N m"]
    root = xr.open_dataset(run_file, engine="h5netcdf")
    assert list(root["hands"].values) == ["right", "left"]
    hand = xr.open_dataset(run_file, group="hand", engine="h5netcdf")
    assert hand["name"].dims == ("hands",) and list(hand["name"].values) == ["right", "left"]
    assert hand["load_share"].dims == ("time", "hands") and hand["torque_margin_share"].dims == ("time", "hands")
    assert hand["wrench"].dims == ("time", "hands", "wrench_axis")
    assert list(hand["wrench"].attrs["units_by_wrench_axis"]) == ["N", "N", "N", "N m", "N m", "N m"]
    with h5py.File(run_file, "r") as f:
        units = []
        f.visititems(lambda name, obj: units.append((name, obj.attrs.get("units"))) if isinstance(obj, h5py.Dataset)
                     else None)
    for name, u in units:
        assert isinstance(u, str) and u and "," not in u and "(" not in u, (name, u)


def test_to_xarray(run_file: Path) -> None:
    with gfocli.open_results(run_file) as r:
        ds = r.to_xarray()
        c, torque = r.c, r.torque
    assert ds.sizes["time"] == 10 and ds.sizes["joint"] == 5 and ds.sizes["contact"] == 2
    assert ds["joint_torque"].attrs["units"] == "N m" and ds["time"].attrs["units"] == "s"
    np.testing.assert_array_equal(ds["joint_torque"].values, torque)
    k = 2
    np.testing.assert_allclose(ds["contact_wrench"].sel(contact="right_thumb").isel(time=k).values, c[k, :3])
    assert np.isnan(ds["contact_wrench"].isel(time=INFEASIBLE_STEP).values).all()
    assert list(ds["contact_hand"].values) == ["right", "left"]  # static data as coordinates
    assert ds["solver_status"].attrs["flag_meanings"].split()[:2] == ["optimal", "max-iterations"]
    assert ds.attrs["steps_done"] == 10 and ds.attrs["solver"] == "test"
    assert "problem_jacobian" in ds and "problem_jacobian" not in r_to_xarray(run_file, include_problem=False)


def r_to_xarray(path: Path, **kw):
    with gfocli.open_results(path) as r:
        return r.to_xarray(**kw)


def test_to_dataframe_long_format(run_file: Path) -> None:
    with gfocli.open_results(run_file) as r:
        df = r.to_dataframe()
        torque, residual, T = r.torque, r.residual, r.steps_done
    assert list(df.columns[:3]) == ["step", "time", "quantity"] and list(df.columns[-2:]) == ["value", "units"]
    q = df[df.quantity == "joint_torque"]
    assert len(q) == T * len(JOINTS)
    row = q[(q.step == 3) & (q.joint == "l_j0")]
    assert row.value.item() == torque[3, 2] and row.units.item() == "N m"
    assert row.time.item() == pytest.approx(0.03)
    res = df[(df.quantity == "joint_residual") & (df.constraint == "r_j1:upper")]
    np.testing.assert_array_equal(res.value.to_numpy(), residual[:, 6])
    assert df[df.quantity == "joint_torque"].contact.isna().all()
    assert not (df.quantity.astype(str).str.startswith("problem_")).any()
    only = gfocli.open_results(run_file).to_dataframe(quantities=["solver_solve_time"])
    assert set(only.quantity) == {"solver_solve_time"} and len(only) == T
    with pytest.raises(GfoError, match="no quantity nope"):
        gfocli.open_results(run_file).to_dataframe(quantities=["nope"])


def test_mixed_grasp_units_per_component(tmp_path: Path) -> None:
    path, c, _ = write_mixed(tmp_path / "mixed.h5")
    with gfocli.open_results(path) as r:
        cols = {col.name: col for col in step_columns(r)}
        df = r.to_dataframe(quantities=["contact_wrench"])
    assert cols["contact_wrench:right_pad:t"].units == "N m" and cols["contact_wrench:right_pad:z"].units == "N"
    assert cols["contact_wrench:right_pad:t"].values[0] == pytest.approx(c[3])
    t = df[(df.contact == "right_pad") & (df.component == "t")]
    assert t.units.item() == "N m" and t.value.item() == pytest.approx(c[3])


class _WriterWithQ(ResultsWriter):
    """A writer with per-step datasets the layout does not have (as a later version may add): with
    dimensions named by the spec, by the table DIMENSIONS, by neither, and named wrongly (q has 7 entries,
    not one per joint)."""

    def _make_specs(self, n, nm, N):
        return super()._make_specs(n, nm, N) | {
            "robot/tau_ff": Spec((N,), np.float64, "N m", description="feed-forward torque", dims=("joint",)),
            "object/rotation": Spec((3, 3), np.float64, "-", description="object rotation"),
            "extra/matrix": Spec((2, 4), np.float64, "-", description="something new"),
            "robot/q": Spec((7,), np.float64, "rad", description="configuration", dims=("joint",)),
        }


def test_new_per_step_datasets_appear_everywhere(tmp_path: Path) -> None:
    from test_results import SCENARIO, contacts

    path = tmp_path / "q.h5"
    with _WriterWithQ(path, scenario_text=SCENARIO, solver_name="test", contacts=contacts(), joint_names=JOINTS,
                      steps_total=3) as w:
        for k in range(3):
            w.write_step(k, 0.01 * k, *synthetic_step(k))
    robot = xr.open_dataset(path, group="robot", engine="h5netcdf")
    assert robot["tau_ff"].dims == ("time", "joint") and robot["time"].values.tolist() == [0.0, 0.01, 0.02]
    assert robot["q"].dims == ("time", "q_1")  # "joint" does not fit 7 entries: a generic dimension
    with gfocli.open_results(path) as r:
        ds = r.to_xarray()
        headers = [c.header for c in step_columns(r)]
        df = r.to_dataframe(quantities=["object_rotation"])
    assert ds["robot_tau_ff"].dims == ("time", "joint") and ds["robot_tau_ff"].attrs["units"] == "N m"
    assert ds["object_rotation"].dims == ("time", "xyz", "frame_axis")
    assert ds["extra_matrix"].dims == ("time", "matrix_1", "matrix_2")
    assert "robot_tau_ff:l_j1 [N m]" in headers and "object_rotation:z:y [-]" in headers
    assert "extra_matrix:1:3 [-]" in headers and "robot_q:6 [rad]" in headers
    assert len(df) == 3 * 9 and set(df.xyz.dropna()) == {"x", "y", "z"}


def _copy_without_scales(src: Path, dst: Path) -> None:
    """The file as the development layouts before the dimension scales wrote it: no scales."""
    with h5py.File(src, "r") as f, h5py.File(dst, "w") as g:
        for k, v in f.attrs.items():
            g.attrs[k] = v

        def copy(name, obj):
            scale = obj.attrs.get("CLASS") == b"DIMENSION_SCALE"
            if not isinstance(obj, h5py.Dataset) or (scale and name != "time"):
                return
            ds = g.create_dataset(name, data=obj[()])
            for k, v in obj.attrs.items():
                if k not in ("DIMENSION_LIST", "REFERENCE_LIST", "CLASS", "NAME"):
                    ds.attrs[k] = v

        f.visititems(copy)
        for k, v in f["problem"].attrs.items():
            g["problem"].attrs[k] = v


def test_a_file_without_dimension_scales_is_refused(run_file: Path, tmp_path: Path) -> None:
    """Every axis of a results file is a named dimension: the labelled views of a file without its scales
    say so in one line instead of guessing names, and the files of the layouts before the scales (which
    have no ``layout_version``) are refused when opened."""
    old = tmp_path / "old.h5"
    _copy_without_scales(run_file, old)
    no_scale = r"old\.h5: corrupt: \S+ has no dimension scale on axis 0 \(every axis of a results file is a named"
    with pytest.raises(ResultsFileError, match=no_scale):  # one check at open, for every reader
        gfocli.open_results(old)
    with h5py.File(old, "a") as f:
        del f.attrs["layout_version"]
    with pytest.raises(ResultsFileError, match=r"old\.h5: no 'layout_version' attribute"):
        gfocli.open_results(old)


def test_export_csv_round_trip(run_file: Path, tmp_path: Path) -> None:
    out = tmp_path / "tables" / "run.csv"
    with gfocli.open_results(run_file) as r:
        path, rows, columns = export(r, out, "csv")
        torque, status, wrench = r.torque, r.status, r.wrench
    assert path == out and rows == 10
    with out.open(newline="") as fh:
        table = list(csv.reader(fh))
    header, body = table[0], table[1:]
    assert len(body) == 10 and len(header) == columns
    assert header[:3] == ["step", "time [s]", "status"]
    for name in ("joint_torque:l_j0 [N m]", "joint_residual:r_j0:upper [N m]", "contact_wrench:left_thumb:z [N]",
                 "solver_solve_time [s]", "hand_torque_margin_share:right [-]",
                 "hand_load_share:left [-]", "hand_wrench:right:force_z [N]", "hand_wrench:left:moment_x [N m]"):
        assert name in header, name
    col = header.index("joint_torque:l_j0 [N m]")
    assert [float(row[col]) for row in body if row[2] != "infeasible"] == [
        torque[k, 2] for k in range(10) if k != INFEASIBLE_STEP
    ]  # exact: floats written with repr
    assert body[INFEASIBLE_STEP][2] == "infeasible" and body[INFEASIBLE_STEP][col] == "nan"
    assert [row[2] for row in body].count("max-iterations") == int(np.count_nonzero(status == 1))
    assert float(body[7][header.index("contact_wrench:right_thumb:y [N]")]) == wrench[7, 0, 1]
    assert not any(h.startswith("problem_") for h in header)
    with gfocli.open_results(run_file) as r, pytest.raises(GfoError, match="exists; pass --force"):
        export(r, out, "csv")
    with gfocli.open_results(run_file) as r, pytest.raises(GfoError, match="would overwrite the results file"):
        export(r, run_file, "csv", force=True)
    assert [p.name for p in out.parent.iterdir()] == ["run.csv"]  # no temporary file left


def test_export_parquet(run_file: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    pq = pytest.importorskip("pyarrow.parquet", reason="the dev extra installs pyarrow (gfocli[parquet])")
    out = tmp_path / "run.parquet"
    with gfocli.open_results(run_file) as r:
        export(r, out, "parquet")
        torque = r.torque
    table = pq.read_table(out)
    field = table.schema.field("joint_torque:r_j1 [N m]")
    assert field.metadata[b"units"] == b"N m"
    np.testing.assert_array_equal(table.column("joint_torque:r_j1 [N m]").to_numpy(), torque[:, 1])
    assert table.column("status").to_pylist()[INFEASIBLE_STEP] == "infeasible"
    monkeypatch.setitem(sys.modules, "pyarrow", None)  # as if pyarrow were not installed
    with gfocli.open_results(run_file) as r, pytest.raises(GfoError, match=r"pip install 'gfocli\[parquet\]'"):
        export(r, tmp_path / "other.parquet", "parquet")
    assert not (tmp_path / "other.parquet").exists()


def test_import_gfocli_stays_light() -> None:
    code = "import sys, gfocli; print(all(m not in sys.modules for m in ('h5py', 'xarray', 'pandas', 'numpy')))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "True"


def test_python_api_page_example_runs(tmp_path: Path) -> None:
    """The code block of docs/python-api.md, run as written on a results file at the path it uses."""
    text = (REPO / "docs" / "python-api.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    assert blocks, "docs/python-api.md has no python block"
    write_synthetic(tmp_path / "run.h5")
    script = tmp_path / "example.py"
    script.write_text(textwrap.dedent(blocks[0]))
    out = subprocess.run([sys.executable, str(script)], cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "joint_torque" in out.stdout


def test_export_streams_in_blocks_with_the_same_output(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """``gfo export`` writes its table a block of steps at a time (issue 18: memory bounded whatever the
    run's length): blocks of a few steps give the bytes of one block (CSV), the same table (Parquet, one
    row group per block), and the columns of :func:`step_columns`."""
    import gfocli.results.export as export_mod

    run = write_synthetic(tmp_path / "run.h5", steps=10)
    with gfocli.open_results(run) as r:
        export(r, tmp_path / "one.csv", "csv")
        export(r, tmp_path / "one.parquet", "parquet")
        width = len(step_columns(r))
        monkeypatch.setattr(export_mod, "CSV_BLOCK_CELLS", 3 * width)  # blocks of 3 steps
        monkeypatch.setattr(export_mod, "PARQUET_BLOCK_CELLS", 4 * width)
        reads = []
        real = type(r).read_rows
        monkeypatch.setattr(type(r), "read_rows", lambda self, n, a, z: reads.append(z - a) or real(self, n, a, z))
        export(r, tmp_path / "blocks.csv", "csv")
        export(r, tmp_path / "blocks.parquet", "parquet")
    assert max(reads) <= 4 and sum(1 for n in reads if n == 1) > 0  # 3 + 3 + 3 + 1, 4 + 4 + 2
    assert (tmp_path / "blocks.csv").read_bytes() == (tmp_path / "one.csv").read_bytes()
    pq = pytest.importorskip("pyarrow.parquet")
    blocks, one = pq.read_table(tmp_path / "blocks.parquet"), pq.read_table(tmp_path / "one.parquet")
    assert blocks.schema.equals(one.schema, check_metadata=True)
    assert blocks.to_pandas().equals(one.to_pandas())  # NaN where NaN
    assert pq.ParquetFile(tmp_path / "blocks.parquet").num_row_groups == 3


def test_export_of_a_run_without_steps(tmp_path: Path) -> None:
    run = write_synthetic(tmp_path / "run.h5", steps=4, done=0)
    with gfocli.open_results(run) as r:
        _, rows, columns = export(r, tmp_path / "x.csv", "csv")
        export(r, tmp_path / "x.parquet", "parquet")
    lines = (tmp_path / "x.csv").read_text().splitlines()
    assert rows == 0 and len(lines) == 1 and len(lines[0].split(",")) == columns
