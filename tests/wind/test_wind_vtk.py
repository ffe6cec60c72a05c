"""CFD output through pyvista: VTK files and a small OpenFOAM case resampled onto a grid."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import pyvista as pv

from counter_cli.errors import InputError, ParameterError
from counter_cli.wind.grid import read_wind
from counter_cli.wind.stage import convert_wind

HOLE = ((8.0, 12.0), (8.0, 12.0), (-1.0, 5.0))  # the "building" (m); it stands on z = 0


def linear_u(p: np.ndarray) -> np.ndarray:
    return np.column_stack([1 + 0.1 * p[:, 0], 2 + 0.2 * p[:, 1], 0.05 * p[:, 2]])


def in_hole(p: np.ndarray, strict: bool = True) -> np.ndarray:
    inside = np.ones(len(p), dtype=bool)
    for a, (lo, hi) in enumerate(HOLE):
        inside &= (p[:, a] > lo) & (p[:, a] < hi) if strict else (p[:, a] >= lo) & (p[:, a] <= hi)
    return inside


def fluid_box(point_data: bool = True, names=("U",)) -> pv.UnstructuredGrid:
    """A 20 x 20 x 10 m box of hexahedra with the building's cells removed."""
    ug = pv.ImageData(dimensions=(21, 21, 11)).cast_to_unstructured_grid()
    keep = np.nonzero(~in_hole(ug.cell_centers().points))[0]
    fluid = ug.extract_cells(keep)
    fluid.clear_data()
    pts = fluid.points if point_data else fluid.cell_centers().points
    vel = linear_u(np.asarray(pts))
    data = fluid.point_data if point_data else fluid.cell_data
    if names == ("U",):
        data["U"] = vel
    else:
        for n, c in zip(names, vel.T, strict=True):
            data[n] = c
    data["p"] = np.zeros(len(pts))
    return fluid


def _nodes(g):
    zz, yy, xx = np.meshgrid(g.z_m, g.y_m, g.x_m, indexing="ij")
    return np.column_stack([xx.ravel(), yy.ravel(), zz.ravel()])


def test_point_data_resampled_with_a_solid_hole(tmp_path):
    src = tmp_path / "flow.vtu"
    fluid_box().save(src)
    out = tmp_path / "wind.nc"
    s = convert_wind(source=src, output=out, spacing=0.5)
    g = read_wind(out)
    assert s["format"] == "vtk" and s["shape_xyz"] == [41, 41, 21]
    nodes = _nodes(g)
    solid = g.solid.ravel().astype(bool)
    assert np.array_equal(solid, in_hole(nodes))  # strictly inside the building, only
    vel = np.column_stack([g.u.ravel(), g.v.ravel(), g.w.ravel()])
    assert np.array_equal(vel[solid], np.zeros((solid.sum(), 3)))
    np.testing.assert_allclose(vel[~solid], linear_u(nodes[~solid]), atol=1e-5)
    assert s["solid_fraction"] == pytest.approx(solid.mean())
    assert g.header["params"]["data"] == "point"


def test_cell_data_and_uvw_triple_with_a_box(tmp_path):
    src = tmp_path / "flow.vtk"
    fluid_box(point_data=False, names=("u", "v", "w")).save(src)
    out = tmp_path / "wind.nc"
    convert_wind(source=src, output=out, spacing=1.0, box=[2, 2, 0.5, 18, 18, 8.5])
    g = read_wind(out)
    np.testing.assert_array_equal(g.x_m, np.arange(2.0, 19.0))
    np.testing.assert_array_equal(g.z_m, np.arange(0.5, 9.0))
    nodes = _nodes(g)
    # nodes at cell centres (z = k + 0.5 is a centre plane; x, y on cell faces) take the value
    # of one adjacent cell: within half a cell of the linear field
    solid = g.solid.ravel().astype(bool)
    assert np.array_equal(solid, in_hole(nodes))
    vel = np.column_stack([g.u.ravel(), g.v.ravel(), g.w.ravel()])
    err = np.abs(vel[~solid] - linear_u(nodes[~solid]))
    assert (err <= np.array([0.05, 0.1, 0.0]) + 1e-5).all()
    assert g.header["params"]["data"] == "cell"


def test_structured_and_image_files(tmp_path):
    img = pv.ImageData(dimensions=(6, 5, 4), spacing=(2.0, 2.0, 1.0), origin=(0, 0, 0))
    img.point_data["U"] = linear_u(np.asarray(img.points))
    img.save(tmp_path / "a.vti")
    img.cast_to_structured_grid().save(tmp_path / "a.vts")
    for name in ("a.vti", "a.vts"):
        out = tmp_path / f"{name}.nc"
        convert_wind(source=tmp_path / name, output=out, spacing=1.0)
        g = read_wind(out)
        assert (len(g.x_m), len(g.y_m), len(g.z_m)) == (11, 9, 4)
        nodes = _nodes(g)
        vel = np.column_stack([g.u.ravel(), g.v.ravel(), g.w.ravel()])
        np.testing.assert_allclose(vel, linear_u(nodes), atol=1e-5)
        assert not g.solid.any()


def test_default_spacing_is_the_mean_cell_size(tmp_path):
    src = tmp_path / "flow.vtu"
    fluid_box().save(src)
    out = tmp_path / "wind.nc"
    s = convert_wind(source=src, output=out)
    cells = 20 * 20 * 10 - 4 * 4 * 5
    want = float(f"{(4000 / cells) ** (1 / 3):.3g}")
    assert s["spacing_m"] == pytest.approx([want] * 3)


def test_bad_vtk_input(tmp_path):
    empty = tmp_path / "empty.vtu"
    empty.write_bytes(b"")
    junk = tmp_path / "junk.vtk"
    junk.write_text("this is not VTK\n")
    nou = tmp_path / "nou.vtu"
    m = fluid_box()
    del m.point_data["U"]
    m.save(nou)
    for path, word in ((empty, "empty"), (junk, "VTK"), (nou, "no velocity")):
        out = tmp_path / "o.nc"
        with pytest.raises(InputError) as info:
            convert_wind(source=path, output=out, spacing=1.0)
        assert info.value.path == str(path) and word in info.value.message
        assert not out.exists()
    src = tmp_path / "flow.vtu"
    fluid_box().save(src)
    for kw in ({"spacing": -1.0}, {"box": [0, 0, 0, -1, 1, 1]}, {"spacing": 50.0},
               {"time": 3.0}, {"direction": "to"}):
        with pytest.raises(ParameterError):
            convert_wind(source=src, output=tmp_path / "o.nc", **kw)
    assert not (tmp_path / "o.nc").exists()


# --- a tiny OpenFOAM case, written here in OpenFOAM's ASCII format ---------------------------
# The real, OpenFOAM-made fixture (tests/fixtures/openfoam_tiny) is tested in
# test_openfoam_fixture.py (solid mask, --time, .foam file, no U). This hand-written case stays
# for what a solver's output cannot give: an exactly known (linear) field to compare against.


def _foam_header(cls: str, obj: str, loc: str = "") -> str:
    location = f'    location "{loc}";\n' if loc else ""
    return (
        "FoamFile\n{\n    version 2.0;\n    format ascii;\n"
        f"    class {cls};\n{location}    object {obj};\n}}\n\n"
    )


def write_foam_case(root: Path, n=(8, 8, 4), hole=((3, 5), (3, 5), (0, 2)), times=("0", "100")
                    ) -> np.ndarray:
    """A structured hex mesh of unit cells with the ``hole`` cells removed (a "building").

    Writes constant/polyMesh (points, faces, owner, neighbour, boundary with patches walls and
    outer), system/controlDict and U in each time folder (zero at time 0, a linear field of
    the cell centres later). Returns the cell centres.
    """
    nx, ny, nz = n
    (root / "system").mkdir(parents=True)
    (root / "constant" / "polyMesh").mkdir(parents=True)
    (root / "system" / "controlDict").write_text(
        _foam_header("dictionary", "controlDict", "system")
        + "application simpleFoam;\nstartFrom latestTime;\nstartTime 0;\nstopAt endTime;\n"
        "endTime 100;\ndeltaT 1;\nwriteControl timeStep;\nwriteInterval 100;\n"
    )
    active = np.ones((nx, ny, nz), dtype=bool)
    (i0, i1), (j0, j1), (k0, k1) = hole
    active[i0:i1, j0:j1, k0:k1] = False
    cells = np.argwhere(active.transpose(2, 1, 0))[:, ::-1]  # (i, j, k), i fastest
    cid = -np.ones((nx, ny, nz), dtype=int)
    cid[tuple(cells.T)] = np.arange(len(cells))

    def pid(i, j, k):
        return i + (nx + 1) * (j + (ny + 1) * k)

    def face(axis, i, j, k):  # the + face of cell (i, j, k) along axis, normal pointing +
        if axis == 0:
            return [pid(i + 1, j, k), pid(i + 1, j + 1, k), pid(i + 1, j + 1, k + 1),
                    pid(i + 1, j, k + 1)]
        if axis == 1:
            return [pid(i, j + 1, k), pid(i, j + 1, k + 1), pid(i + 1, j + 1, k + 1),
                    pid(i + 1, j + 1, k)]
        return [pid(i, j, k + 1), pid(i + 1, j, k + 1), pid(i + 1, j + 1, k + 1),
                pid(i, j + 1, k + 1)]

    internal, walls, outer = [], [], []
    for c, (i, j, k) in enumerate(cells):
        for axis in range(3):
            d = np.eye(3, dtype=int)[axis]
            hi = (i + d[0], j + d[1], k + d[2])
            lo = (i - d[0], j - d[1], k - d[2])
            if hi[axis] >= n[axis]:
                outer.append((c, face(axis, i, j, k)))
            elif active[hi]:
                internal.append((c, cid[hi], face(axis, i, j, k)))
            else:
                walls.append((c, face(axis, i, j, k)))
            if lo[axis] < 0:
                outer.append((c, face(axis, *lo)[::-1]))
            elif not active[lo]:
                walls.append((c, face(axis, *lo)[::-1]))
    internal.sort(key=lambda t: (t[0], t[1]))
    faces = [f for *_, f in internal] + [f for _, f in walls] + [f for _, f in outer]
    owner = [t[0] for t in internal] + [o for o, _ in walls] + [o for o, _ in outer]
    pts = [(i, j, k) for k in range(nz + 1) for j in range(ny + 1) for i in range(nx + 1)]
    poly = root / "constant" / "polyMesh"

    def write_list(name, cls, items):
        (poly / name).write_text(_foam_header(cls, name, "constant/polyMesh")
                                 + f"{len(items)}\n(\n" + "\n".join(items) + "\n)\n")

    write_list("points", "vectorField", [f"({x} {y} {z})" for x, y, z in pts])
    write_list("faces", "faceList", ["4(" + " ".join(map(str, f)) + ")" for f in faces])
    write_list("owner", "labelList", [str(o) for o in owner])
    write_list("neighbour", "labelList", [str(t[1]) for t in internal])
    (poly / "boundary").write_text(
        _foam_header("polyBoundaryMesh", "boundary", "constant/polyMesh") + "2\n(\n"
        f"walls\n{{\n    type wall;\n    nFaces {len(walls)};\n    startFace {len(internal)};\n}}\n"
        f"outer\n{{\n    type patch;\n    nFaces {len(outer)};\n"
        f"    startFace {len(internal) + len(walls)};\n}}\n)\n"
    )
    centres = cells + 0.5
    for t in times:
        (root / t).mkdir()
        vel = np.zeros_like(centres) if t == "0" else linear_u(centres)
        body = "\n".join(f"({a:.9g} {b:.9g} {c:.9g})" for a, b, c in vel)
        (root / t / "U").write_text(
            _foam_header("volVectorField", "U", t) + "dimensions [0 1 -1 0 0 0 0];\n"
            f"internalField nonuniform List<vector>\n{len(vel)}\n(\n{body}\n);\n"
            "boundaryField\n{\n    walls { type noSlip; }\n    outer { type zeroGradient; }\n}\n"
        )
    return centres


def test_openfoam_case_last_time(tmp_path):
    case = tmp_path / "case"
    write_foam_case(case)
    out = tmp_path / "wind.nc"
    s = convert_wind(source=case, output=out, spacing=0.5)
    assert s["format"] == "openfoam"
    g = read_wind(out)
    assert g.header["params"]["time"] == 100.0
    roles = {r["role"]: r["path"] for r in g.header["inputs"]}
    assert roles["U"] == "case/100/U" and roles["mesh_points"] == "case/constant/polyMesh/points"
    nodes = _nodes(g)
    solid = g.solid.ravel().astype(bool)
    building = (nodes[:, 0] > 3) & (nodes[:, 0] < 5) & (nodes[:, 1] > 3) & (nodes[:, 1] < 5) & (
        nodes[:, 2] < 2)
    assert np.array_equal(solid, building)
    vel = np.column_stack([g.u.ravel(), g.v.ravel(), g.w.ravel()])
    assert np.array_equal(vel[solid], np.zeros((solid.sum(), 3)))
    # cell-to-point interpolation is exact for a linear field away from walls and the outside
    away = (~solid) & np.all((nodes >= 1.0) & (nodes <= [7, 7, 3]), axis=1)
    far = away & ~((nodes[:, 0] >= 2) & (nodes[:, 0] <= 6) & (nodes[:, 1] >= 2)
                   & (nodes[:, 1] <= 6) & (nodes[:, 2] <= 3))
    assert far.sum() > 50
    np.testing.assert_allclose(vel[far], linear_u(nodes[far]), atol=1e-4)


def test_folder_that_is_not_a_case(tmp_path):
    (tmp_path / "stuff").mkdir()
    with pytest.raises(InputError, match="not an OpenFOAM case"):
        convert_wind(source=tmp_path / "stuff", output=tmp_path / "w.nc")
