"""ParaView: the plugin's panel XML, the example script in pvpython, pvbatch and
``mpirun -np 2 pvbatch`` through ``env.sh``, and the GUI under Xvfb.

These run under the venv's pytest (the STEP files are checked with its OCP) and spawn
Debian's ParaView 5.11 (``scripts/test.sh`` installs paraview, python3-paraview, xvfb,
xauth and openmpi-bin), set up once per session by ``meshcad paraview-setup``. Without
ParaView they skip, which fails a CI run (``tests/conftest.py``).
"""

import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
SAMPLE = ROOT / "sample_data" / "block_hole_ccx.frd"
PVPYTHON = shutil.which("pvpython")
pytestmark = pytest.mark.skipif(
    PVPYTHON is None,
    reason="ParaView is not installed (apt-get install paraview python3-paraview xvfb "
           "xauth openmpi-bin)")

PROXIES = {"MeshcadFEReader": "sources", "MeshcadReconstruct": "filters",
           "MeshcadBoundaryFaces": "filters",
           "MeshcadWaltonRefine": "filters", "MeshcadFitFaces": "filters",
           "MeshcadMorphCAD": "filters", "MeshcadSTEPWriter": "writers"}

#: pvpython probe: the XML ParaView generates from the decorators (parsed), then the
#: proxies as ParaView's server manager registers them, on a tiny time series.
XML_PROBE = r'''
import json, sys
import xml.etree.ElementTree as ET
from paraview.detail.pythonalgorithm import (get_plugin_name, get_plugin_version,
                                             get_plugin_xmls, load_plugin)

plugin, series = sys.argv[1], sys.argv[2]
module = load_plugin(plugin)
out = {"name": get_plugin_name(module), "version": get_plugin_version(module), "proxies": {}}
for text in get_plugin_xmls(module):
    group = ET.fromstring(text).find("ProxyGroup")
    proxy = group[0]
    props = {}
    for p in proxy:
        if p.tag.endswith("Property") and p.get("name"):
            props[p.get("name")] = {
                "tag": p.tag, "default": p.get("default_values"), "command": p.get("command"),
                "visibility": p.get("panel_visibility"),
                "info": p.get("information_only"), "si_class": p.get("si_class"),
                "doc": (p.findtext("Documentation") or "").strip(),
                "domains": {d.tag: dict(d.attrib) for d in p if d.tag.endswith("Domain")},
                "input_arrays": sorted(d.get("name") for d in p if d.tag == "InputArrayDomain"),
                "strings": [s.get("value") for s in p.iter("String")],
                "hints": [dict(h.attrib, tag=h.tag) for hs in p.iter("Hints") for h in hs]}
    hints = proxy.find("Hints")
    out["proxies"][proxy.get("name")] = {
        "group": group.get("name"), "tag": proxy.tag, "label": proxy.get("label"),
        "class": proxy.get("class"), "supports_parallel": proxy.get("supports_parallel"),
        "doc": (proxy.findtext("Documentation") or "").strip(),
        "hints": [dict(h.attrib, tag=h.tag) for h in hints] if hints is not None else [],
        "properties": props}

from paraview import servermanager
import paraview.simple as simple
simple.LoadPlugin(plugin)
pxm = servermanager.ProxyManager().SMProxyManager
out["registered"] = {n: pxm.GetPrototypeProxy(g, n) is not None for n, g in
                     [(n, p["group"]) for n, p in out["proxies"].items()]}
out["simple"] = {n: hasattr(simple, n) for n in out["proxies"]}

def strings(proxy, prop, domain):
    d = proxy.GetProperty(prop).SMProperty.GetDomain(domain)
    return [d.GetString(i) for i in range(d.GetNumberOfStrings())]

reader = simple.MeshcadFEReader(FileName=series)
reader.UpdatePipelineInformation()
out["timesteps"] = list(reader.TimestepValues)
out["displacement_list"] = strings(reader, "Displacement", "list")
bounds = {}
for t in out["timesteps"]:
    reader.UpdatePipeline(t)
    bounds[t] = reader.GetDataInformation().GetBounds()
out["xmax_by_time"] = [bounds[t][1] for t in out["timesteps"]]
faces = simple.MeshcadBoundaryFaces(Input=reader)
faces.UpdatePipeline(out["timesteps"][-1])
out["face_array_list"] = strings(faces, "FaceArray", "list")
# A tagged mesh, read before the filter is made (as in the GUI: Apply, then the filter).
bracket = simple.MeshcadFEReader(FileName=sys.argv[3])
bracket.UpdatePipeline()
out["bracket_face_arrays"] = strings(simple.MeshcadBoundaryFaces(Input=bracket), "FaceArray",
                                     "list")
out["displacement_array_list"] = strings(faces, "Displacement", "array_list")
fit = simple.MeshcadFitFaces(Input=faces)
fit.UpdatePipeline(out["timesteps"][-1])
out["defaults"] = {}
for p in (reader, faces, simple.MeshcadWaltonRefine(Input=faces), fit,
          simple.MeshcadReconstruct(Input=reader)):
    name = p.GetXMLName()
    out["defaults"][name] = {k: p.GetPropertyValue(k) for k in p.ListProperties()
                             if k not in ("Input", "FileName", "TimestepValues",
                                          "PointFieldInfo", "FaceArrayInfo")}
for k, v in out["defaults"].items():
    for kk, vv in v.items():
        if not isinstance(vv, (str, int, float, type(None))):
            vv = list(vv)
            v[kk] = vv[0] if len(vv) == 1 else vv
out["groups"] = {}
for name in ("MeshcadReconstruct", "MeshcadFitFaces"):
    sm = pxm.GetPrototypeProxy("filters", name)
    out["groups"][name] = [
        [sm.GetPropertyGroup(i).GetXMLLabel(),
         [sm.GetPropertyGroup(i).GetProperty(k).GetXMLName()
          for k in range(sm.GetPropertyGroup(i).GetNumberOfProperties())]]
        for i in range(sm.GetNumberOfPropertyGroups())]
smpm = servermanager.vtkSMProxyManager.GetProxyManager()
out["writers_for_fit"] = smpm.GetWriterFactory().GetSupportedFileTypes(fit.SMProxy, 0)
out["writers_for_faces"] = smpm.GetWriterFactory().GetSupportedFileTypes(faces.SMProxy, 0)
print("PROBE " + json.dumps(out))
'''

#: paraview --script: the README's state (bracket.pvsm), what the user sees of it (the
#: colouring, the colour bar, the Reconstruct panel's properties in order), a screenshot,
#: and File > Save Data's STEP file.
GUI_SCRIPT = r'''
import json, os
from paraview.simple import (FindSource, GetActiveView, GetColorTransferFunction,
                             GetDisplayProperties, GetScalarBar, LoadPlugin, LoadState,
                             Render, SaveData, SaveScreenshot)

LoadPlugin(os.environ["MESHCAD_PLUGIN"])
LoadState(os.environ["MESHCAD_STATE"], data_directory=os.environ["MESHCAD_DATA"])
fit = FindSource("Meshcad Reconstruct")
view = GetActiveView()
display = GetDisplayProperties(fit, view)
lut = GetColorTransferFunction("fit_deviation")
bar = GetScalarBar(lut, view)
proxy = fit.SMProxy
# The iterator ParaView's panel (pqProxyWidget) lays the properties out by.
from paraview.servermanager import vtkSMOrderedPropertyIterator
it = vtkSMOrderedPropertyIterator()
it.SetProxy(proxy)
order = []
it.Begin()
while not it.IsAtEnd():
    if not it.GetProperty().GetInformationOnly():  # no widget
        order.append(it.GetKey())
    it.Next()
groups = [(proxy.GetPropertyGroup(i).GetXMLLabel(),
           [proxy.GetPropertyGroup(i).GetProperty(k).GetXMLName()
            for k in range(proxy.GetPropertyGroup(i).GetNumberOfProperties())])
          for i in range(proxy.GetNumberOfPropertyGroups())]
seen = {"color": list(display.ColorArrayName), "range": list(fit.PointData["fit_deviation"].GetRange()),
        "lut_range": [lut.RGBPoints[0], lut.RGBPoints[-4]], "bar_visible": bool(bar.Visibility),
        "bar_title": bar.Title, "bar_unit": bar.ComponentTitle, "bar_format": bar.RangeLabelFormat,
        "bar_auto_format": int(bar.AutomaticLabelFormat),
        "properties": order, "groups": groups}
Render(view)
SaveScreenshot(os.environ["MESHCAD_PNG"], view, ImageResolution=[1024, 768])
SaveData(os.environ["MESHCAD_STEP"], proxy=fit)
with open(os.environ["MESHCAD_DONE"], "w") as f:
    json.dump(seen, f)
'''


def _clean_env(**extra):
    """The environment for ParaView: none of the venv's Python settings."""
    env = {k: v for k, v in os.environ.items()
           if k not in ("PYTHONPATH", "PYTHONHOME", "PV_PLUGIN_PATH", "VIRTUAL_ENV")}
    venv_bin = os.path.dirname(sys.executable)
    env["PATH"] = os.pathsep.join(p for p in env.get("PATH", "").split(os.pathsep)
                                  if p != venv_bin)
    env.update(extra)
    return env


def run_in_env(prefix, argv, *, timeout=600, **extra):
    """argv after ``set -u; source PREFIX/env.sh``; returns (CompletedProcess, seconds)."""
    t0 = time.perf_counter()
    res = subprocess.run(["bash", "-c", 'set -eu; source "$1"; shift; exec "$@"', "bash",
                          str(prefix / "env.sh"), *map(str, argv)],
                         capture_output=True, text=True, timeout=timeout,
                         env=_clean_env(**extra))
    return res, time.perf_counter() - t0


def _summary(res):
    """The example script's last JSON line."""
    assert res.returncode == 0, f"exit {res.returncode}:\n{res.stdout[-2000:]}\n{res.stderr[-4000:]}"
    lines = [ln for ln in res.stdout.splitlines() if ln.startswith("{")]
    assert lines, f"no summary printed:\n{res.stdout[-2000:]}\n{res.stderr[-2000:]}"
    return json.loads(lines[-1])


def step_figures(path):
    """Validity, solids, faces and volume of a STEP file, as OCCT reads it."""
    from OCP.BRepCheck import BRepCheck_Analyzer
    from OCP.BRepGProp import BRepGProp
    from OCP.GProp import GProp_GProps
    from OCP.TopAbs import TopAbs_SOLID
    from OCP.TopExp import TopExp_Explorer

    from meshcad_vtk.cad.brep import count
    from meshcad_vtk.cad.step import read_step

    shape = read_step(path)
    solids = 0
    exp = TopExp_Explorer(shape, TopAbs_SOLID)
    while exp.More():
        solids += 1
        exp.Next()
    props = GProp_GProps()
    BRepGProp.VolumeProperties_s(shape, props)
    return {"valid": bool(BRepCheck_Analyzer(shape).IsValid()), "solids": solids,
            "faces": count(shape, "FACE"), "volume": props.Mass()}


@pytest.fixture(scope="session")
def pv_prefix(tmp_path_factory):
    """``meshcad paraview-setup --prefix <tmp>``, once."""
    prefix = tmp_path_factory.mktemp("paraview") / "meshcad-pv"
    exe = Path(sys.executable).with_name("meshcad")
    cmd = [str(exe)] if exe.is_file() else [sys.executable, "-m", "meshcad_vtk.cli"]
    t0 = time.perf_counter()
    res = subprocess.run([*cmd, "paraview-setup", "--prefix", str(prefix)],
                         capture_output=True, text=True, timeout=1200,
                         env={k: v for k, v in os.environ.items() if k != "PYTHONPATH"})
    assert res.returncode == 0, f"paraview-setup failed:\n{res.stdout}\n{res.stderr}"
    print(f"\nparaview-setup: {time.perf_counter() - t0:.1f} s")
    return prefix


@pytest.fixture(scope="session")
def cli_reference(tmp_path_factory):
    """The command line on the sample: its STEP figures and report."""
    out = tmp_path_factory.mktemp("cli")
    res = subprocess.run([sys.executable, "-m", "meshcad_vtk.cli", "reconstruct", str(SAMPLE),
                          "-o", str(out / "cli.step"), "--report", str(out / "r.json")],
                         capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr
    report = json.loads((out / "r.json").read_text())
    return {"report": report, "step": step_figures(out / "cli.step")}


@pytest.fixture(scope="session")
def serial_run(pv_prefix, tmp_path_factory):
    """The example script in pvpython: (summary, STEP path, seconds)."""
    out = tmp_path_factory.mktemp("pvpython") / "pvpython.step"
    res, sec = run_in_env(pv_prefix, ["pvpython", pv_prefix / "examples" / "reconstruct_pvpython.py",
                                      SAMPLE, out])
    print(f"\npvpython example: {sec:.1f} s")
    return _summary(res), out, sec


def _check_against_cli(summary, step, cli):
    rep, ref = cli["report"], cli["step"]
    got = step_figures(step)
    assert got["valid"] and ref["valid"]
    assert got["faces"] == ref["faces"] == rep["model"]["faces"]
    assert got["solids"] == ref["solids"] == rep["model"]["solids"] == 1
    assert got["volume"] == pytest.approx(ref["volume"], rel=1e-6)
    assert summary["faces"] == rep["model"]["fe_faces"]
    by_name = {f"face_{f['id']}": f for f in rep["faces"]}
    assert sorted(b["name"] for b in summary["blocks"]) == sorted(by_name)
    for b in summary["blocks"]:
        f = by_name[b["name"]]
        assert b["status"] == f["status"], b
        assert b["points"] > 0 and 0.0 <= b["max_deviation"] < rep["model"]["diagonal"] * 0.01
        # The figure ParaView colours by is the report's (one code path; ParaView's own
        # numpy and BLAS round differently).
        assert b["max_fit_deviation"] == pytest.approx(f["fit_max_dist"], rel=1e-6), b


def _deviations(summary):
    return {b["name"]: b["max_deviation"] for b in summary["blocks"]}


def test_setup_installs_without_numpy2(pv_prefix):
    """The prefix holds our package, OCP, the shim and the plugin, but no numpy: pvpython
    keeps Debian's numpy 1.x and scipy; env.sh sources under set -u."""
    site = pv_prefix / "site-packages"
    assert (site / "meshcad_vtk" / "vtk" / "filters.py").is_file()
    assert (site / "OCP").exists()
    assert not (site / "numpy").exists() and not (site / "scipy").exists()
    assert (pv_prefix / "plugins" / "meshcad_plugin.py").is_file()
    env_sh = (pv_prefix / "env.sh").read_text()
    assert "${PYTHONPATH:+:$PYTHONPATH}" in env_sh and "${PV_PLUGIN_PATH:+:$PV_PLUGIN_PATH}" in env_sh
    code = ("import inspect, sys, numpy, scipy, meshio, OCP, meshcad_vtk, json; "
            "print(json.dumps([numpy.__version__, numpy.__file__, scipy.__file__, "
            "meshcad_vtk.__file__, hasattr(inspect, 'getargspec'), sys.version_info[:2]]))")
    res, _ = run_in_env(pv_prefix, ["pvpython", "-c", code])
    assert res.returncode == 0, res.stderr
    version, np_file, sp_file, mc_file, shim, py = json.loads(res.stdout.strip().splitlines()[-1])
    assert int(version.split(".")[0]) == 1, version
    assert not np_file.startswith(str(pv_prefix)) and not sp_file.startswith(str(pv_prefix))
    assert mc_file.startswith(str(site))
    assert shim  # getargspec is there for paraview.detail.pythonalgorithm
    assert (site / "sitecustomize.py").is_file() == (tuple(py) >= (3, 11))


@pytest.fixture(scope="module")
def probe(pv_prefix, tmp_path_factory):
    """The XML probe's findings, on a tiny 3-step .xdmf series (cube, U = 0.1 k x)."""
    import meshio

    folder = tmp_path_factory.mktemp("probe")
    g = np.linspace(0.0, 1.0, 3)
    pts = np.array([(x, y, z) for z in g for y in g for x in g])
    idx = np.arange(27).reshape(3, 3, 3)  # [z, y, x]
    tets = []
    for k in range(2):
        for j in range(2):
            for i in range(2):
                c = [idx[k, j, i], idx[k, j, i + 1], idx[k, j + 1, i + 1], idx[k, j + 1, i],
                     idx[k + 1, j, i], idx[k + 1, j, i + 1], idx[k + 1, j + 1, i + 1],
                     idx[k + 1, j + 1, i]]
                # Six tetrahedra around the diagonal c0-c6 (Kuhn subdivision).
                for a, b in ((1, 2), (2, 3), (3, 7), (7, 4), (4, 5), (5, 1)):
                    tets.append([c[0], c[a], c[b], c[6]])
    tets = np.array(tets)
    series = folder / "cube_series.xdmf"
    cwd = os.getcwd()
    os.chdir(folder)  # meshio puts the .h5 beside the working folder
    try:
        with meshio.xdmf.TimeSeriesWriter(series.name) as w:
            w.write_points_cells(pts, [("tetra", tets)])
            for k in range(3):
                u = np.zeros_like(pts)
                u[:, 0] = 0.1 * k * pts[:, 0]
                w.write_data(float(k), point_data={"U": u, "T": pts[:, 2].copy()})
    finally:
        os.chdir(cwd)
    script = folder / "probe.py"
    script.write_text(XML_PROBE)
    res, sec = run_in_env(pv_prefix, ["pvpython", script, pv_prefix / "plugins" / "meshcad_plugin.py",
                                      series, BRACKET])
    assert res.returncode == 0, res.stderr[-4000:]
    line = [ln for ln in res.stdout.splitlines() if ln.startswith("PROBE ")]
    assert line, res.stdout[-2000:] + res.stderr[-2000:]
    print(f"\nXML probe: {sec:.1f} s")
    return json.loads(line[-1][len("PROBE "):])


def test_panel_xml_proxies_and_menus(probe):
    assert probe["name"] == "meshcad"
    from meshcad_vtk import __version__

    assert probe["version"] == __version__
    got = probe["proxies"]
    assert {n: p["group"] for n, p in got.items()} == PROXIES
    assert all(probe["registered"].values()) and all(probe["simple"].values())
    for name, p in got.items():
        assert p["class"] == f"meshcad_plugin.{name}"
        assert p["doc"], f"{name} has no help text"
        menu = [h for h in p["hints"] if h["tag"] == "ShowInMenu"]
        if p["group"] == "filters":
            assert menu == [{"tag": "ShowInMenu", "category": "meshcad"}], name
        for prop, d in p["properties"].items():
            if prop != "Input" and not d["info"]:
                assert d["doc"], f"{name}.{prop} has no tooltip"
        # ParaView's developer button is not on a user's panel.
        assert not any("Reload" in prop for prop in p["properties"]), name


def test_panel_xml_lays_the_panels_out_in_workflow_order(probe):
    """ParaView lays a panel out in XML order (it would sort by method name): each
    proxy's properties as the job runs, the options in their stages' sections."""
    from meshcad_vtk.core.options import OPTIONS

    px = probe["proxies"]

    def shown(proxy):  # the properties with a widget, in XML order
        return [n for n, d in px[proxy]["properties"].items() if not d["info"]]

    assert shown("MeshcadReconstruct") == RECONSTRUCT_PANEL
    assert shown("MeshcadFitFaces") == ["Input"] + RECONSTRUCT_PANEL[6:]
    assert shown("MeshcadBoundaryFaces") == RECONSTRUCT_PANEL[:6]
    assert list(px["MeshcadFEReader"]["properties"])[:3] == ["FileName", "Displacement", "Scale"]
    assert probe["groups"]["MeshcadReconstruct"] == RECONSTRUCT_GROUPS
    # Behind the gear: the options the library calls advanced, and only those.
    for name, d in px["MeshcadReconstruct"]["properties"].items():
        opt = next((o for o in OPTIONS.values() if o.vtk_name == name), None)
        if opt is not None:
            assert (d["visibility"] == "advanced") == opt.advanced, name


def test_panel_xml_has_every_option_with_the_librarys_default(probe):
    # Every option a filter carries is on its panel, its default the library's own.
    from meshcad_vtk.core.options import OPTIONS
    from meshcad_vtk.vtk import filters

    for proxy, cls in (("MeshcadBoundaryFaces", filters.BoundaryFaces),
                       ("MeshcadWaltonRefine", filters.WaltonRefine),
                       ("MeshcadFitFaces", filters.FitFaces),
                       ("MeshcadReconstruct", filters.Reconstruct)):
        props = probe["proxies"][proxy]["properties"]
        defaults = probe["defaults"][proxy]
        for name in cls.CARRIES:
            opt = OPTIONS[name]
            assert opt.vtk_name in props, (proxy, opt.vtk_name)
            want = filters._to_vtk(opt, opt.default)
            if opt.kind == "name":
                want = "(auto)"
            elif opt.kind == "bool":
                want = int(want)
            assert defaults[opt.vtk_name] == want, (proxy, opt.vtk_name)
            assert OPTIONS[name].help.split(".")[0] in props[opt.vtk_name]["doc"], (proxy, name)


def test_panel_xml_reader(probe):
    r = probe["proxies"]["MeshcadFEReader"]
    rf = [h for h in r["hints"] if h["tag"] == "ReaderFactory"]
    assert len(rf) == 1
    assert set(rf[0]["extensions"].split()) >= {"inp", "med", "msh", "frd", "exo", "e", "xdmf"}
    props = r["properties"]
    assert props["FileName"]["domains"].keys() == {"FileListDomain"}
    assert props["Scale"]["default"] == "1.0"
    assert props["Scale"]["domains"]["DoubleRangeDomain"]["min"] == "0.0"
    assert props["Displacement"]["default"] == "(auto)"
    assert "StringListDomain" in props["Displacement"]["domains"]
    assert props["PointFieldInfo"]["info"] == "1"
    assert props["TimestepValues"]["si_class"] == "vtkSITimeStepsProperty"
    # Registered: the time steps and the file's point fields reach the panel.
    assert probe["timesteps"] == [0.0, 1.0, 2.0]
    assert probe["xmax_by_time"] == pytest.approx([1.0, 1.1, 1.2], abs=1e-9)
    assert probe["displacement_list"][0] == "(auto)" and "U" in probe["displacement_list"]
    assert probe["defaults"]["MeshcadFEReader"] == {"Displacement": "(auto)", "Scale": 1.0}


def test_panel_xml_filters(probe):
    px = probe["proxies"]
    bf = px["MeshcadBoundaryFaces"]["properties"]
    assert bf["Input"]["domains"]["DataTypeDomain"]["composite_data_supported"] == "0"
    assert bf["Input"]["input_arrays"] == ["cell_arrays", "vector_point_arrays"]
    # The face arrays as the filter lists them: tags first, then the sets in natural
    # order (ParaView's own array list sorted cell_set:face_10 before gmsh:physical).
    assert bf["FaceArray"]["domains"]["StringListDomain"]["name"] == "list"
    assert bf["FaceArrayInfo"]["info"] == "1"
    sets = [f"cell_set:face_{i}" for i in range(1, 15)] + ["cell_set:solid"]
    assert probe["bracket_face_arrays"] == ["(auto)", "gmsh:physical", "gmsh:geometrical"] + sets
    # The displacement is picked from the input's 3-component point arrays.
    dom = bf["Displacement"]["domains"]["ArrayListDomain"]
    assert dom["input_domain_name"] == "vector_point_arrays" and dom["none_string"] == "(auto)"
    assert probe["displacement_array_list"][0] == "(auto)" and "U" in probe["displacement_array_list"]
    assert bf["Scale"]["domains"]["DoubleRangeDomain"]["min"] == "0.0"
    assert "BooleanDomain" in bf["CurvatureSplit"]["domains"]
    assert probe["face_array_list"][0] == "(auto)"
    assert probe["defaults"]["MeshcadBoundaryFaces"] == {
        "Displacement": "(auto)", "Scale": 1.0, "FaceArray": "(auto)", "FeatureAngle": 30.0,
        "CurvatureSplit": 1}
    for name in ("MeshcadWaltonRefine", "MeshcadFitFaces"):
        assert px[name]["properties"]["Insertion"]["strings"] == ["walton", "loop", "none"]
    assert probe["defaults"]["MeshcadWaltonRefine"] == {"Insertion": "walton", "Level": 0,
                                                      "Normals": "jet"}
    assert probe["defaults"]["MeshcadFitFaces"] == {
        "Insertion": "walton", "Degree": 3, "Tolerance": 0.0, "ControlPoints": 0,
        "Level": 0, "Normals": "jet", "Smoothing": 0.0001, "Samples": 0, "Jobs": 0}
    ff = px["MeshcadFitFaces"]["properties"]
    assert ff["Degree"]["domains"]["IntRangeDomain"] == {"name": "range", "min": "1", "max": "5"}


def test_panel_xml_writer(probe):
    w = probe["proxies"]["MeshcadSTEPWriter"]
    assert w["tag"] == "WriterProxy" and w["supports_parallel"] == "1"
    wf = [h for h in w["hints"] if h["tag"] == "WriterFactory"]
    assert wf == [{"tag": "WriterFactory", "extensions": "step stp",
                   "file_description": "B-rep STEP (meshcad)"}]
    props = w["properties"]
    assert props["Schema"]["strings"] == ["ap214", "ap242"] and props["Schema"]["default"] == "ap214"
    assert props["Units"]["strings"] == ["mm", "m", "in"] and props["Units"]["default"] == "mm"
    assert props["Input"]["domains"]["DataTypeDomain"]["composite_data_supported"] == "1"
    # File > Save Data offers it for the fitted faces, and only there.
    # First in the list, so Save Data proposes it (ParaView sorts by description).
    assert probe["writers_for_fit"].startswith("B-rep STEP (meshcad)(*.step *.stp )")
    assert "STEP (meshcad)" not in probe["writers_for_faces"]


def test_pvpython_example_matches_cli(serial_run, cli_reference):
    summary, step, sec = serial_run
    assert summary["processes"] == 1
    _check_against_cli(summary, step, cli_reference)


def test_pvbatch_example(pv_prefix, serial_run, cli_reference, tmp_path):
    out = tmp_path / "pvbatch.stp"
    res, sec = run_in_env(pv_prefix, ["pvbatch", pv_prefix / "examples" / "reconstruct_pvpython.py",
                                      SAMPLE, out])
    print(f"\npvbatch example: {sec:.1f} s")
    summary = _summary(res)
    _check_against_cli(summary, out, cli_reference)
    ref = _deviations(serial_run[0])
    got = _deviations(summary)
    assert got.keys() == ref.keys()
    for k in ref:
        assert got[k] == pytest.approx(ref[k], rel=1e-9, abs=1e-12), k


@pytest.mark.skipif(shutil.which("mpirun") is None, reason="mpirun missing (openmpi-bin)")
def test_mpirun_two_ranks(pv_prefix, serial_run, cli_reference, tmp_path):
    """mpirun -np 2 pvbatch: rank 0 writes one STEP, with the serial run's faces and
    deviations; each rank fitted some of the faces."""
    out = tmp_path / "mpi.step"
    res, sec = run_in_env(
        pv_prefix, ["mpirun", "-np", "2", "--allow-run-as-root", "--oversubscribe", "pvbatch",
                    pv_prefix / "examples" / "reconstruct_pvpython.py", SAMPLE, out],
        timeout=900)
    print(f"\nmpirun -np 2 pvbatch example: {sec:.1f} s")
    summary = _summary(res)
    assert summary["processes"] == 2
    _check_against_cli(summary, out, cli_reference)
    ref = _deviations(serial_run[0])
    got = _deviations(summary)
    assert got.keys() == ref.keys()
    for k in ref:
        # Same fit, other process: equal up to floating-point summation order.
        assert got[k] == pytest.approx(ref[k], rel=1e-6, abs=1e-9), k
    # The faces were split by size: each block says which rank fitted it, as dealt.
    from meshcad_vtk.core.model import deal

    blocks = summary["blocks"]  # in the model's face order, as the filter dealt them
    ranks = [b["rank"] for b in blocks]
    assert all(r is not None for r in ranks)
    assert sorted(set(ranks)) == [0, 1]
    dealt = deal([b["triangles"] for b in blocks], 2)
    assert [i for i, r in enumerate(ranks) if r == 0] == dealt[0]


#: Load factors of the morph series: the field of tests/test_morph.py times each.
MORPH_LOADS = (0.0, 0.5, 1.0)


def _morph_series(folder):
    """test_morph's box with a hole (OCCT, named faces) meshed in tet10 by gmsh, with its
    exact field u = (0, 0, a x^2) ramped over three steps, as an XDMF time series."""
    import meshio

    from tests.test_morph import _mesh, _part, _write_cad, exact

    cad = _write_cad(folder / "part.step", _part())
    one = meshio.read(_mesh(cad, folder / "tet10.vtu", 2))
    series = folder / "ramp.xdmf"
    cwd = os.getcwd()
    os.chdir(folder)  # meshio puts the .h5 beside the working folder
    try:
        with meshio.xdmf.TimeSeriesWriter(series.name) as w:
            w.write_points_cells(one.points, one.cells)
            for t in MORPH_LOADS:
                w.write_data(t, point_data={"U": t * exact(one.points)})
    finally:
        os.chdir(cwd)
    return cad, series


def test_morph_cad_follows_time_in_pvpython(pv_prefix, tmp_path):
    """Meshcad Morph CAD in pvpython over a 3-step series, each step saved as STEP by
    File > Save Data's route: every step has the CAD's faces and names, and the top of
    the part rises by the known lift (a x^2 at x = 40: 3.2 mm at full load)."""
    from meshcad_vtk.cad.brep import count
    from meshcad_vtk.cad.step import read_step, read_step_faces
    from tests.test_morph import A

    pytest.importorskip("gmsh")
    cad, series = _morph_series(tmp_path)
    res, sec = run_in_env(pv_prefix, ["pvpython", pv_prefix / "examples" / "morph_pvpython.py",
                                      cad, series, tmp_path / "m.step", "--all-steps"])
    print(f"\npvpython morph example, {len(MORPH_LOADS)} steps: {sec:.1f} s")
    steps = _summary(res)["steps"]
    assert [s["time"] for s in steps] == list(MORPH_LOADS)
    original = read_step(cad)
    names = sorted(f"wall_{i}" for i in range(7))
    for s, load in zip(steps, MORPH_LOADS):
        assert sorted(f["name"] for f in s["faces"]) == names
        assert all(f["status"] == "ok" for f in s["faces"]), s["faces"]
        shape, named = read_step_faces(s["output"])
        for kind in ("FACE", "EDGE", "VERTEX", "SOLID"):
            assert count(shape, kind) == count(original, kind), (load, kind)
        assert sorted(n for n, _ in named) == names
        top = max(f["bounds"][5] for f in s["faces"])
        assert top == pytest.approx(20.0 + load * A * 40.0 ** 2, abs=1e-3), load
        assert step_figures(s["output"])["valid"]


#: Meshcad Reconstruct's panel, top to bottom: the input's displacement, then the job's
#: stages in workflow order (tests the XML order ParaView lays the panel out by).
RECONSTRUCT_PANEL = ["Input", "Displacement", "Scale", "FaceArray", "FeatureAngle",
                     "CurvatureSplit", "Insertion", "Level", "Normals", "Degree", "Tolerance",
                     "ControlPoints", "Smoothing", "Samples", "Jobs"]
RECONSTRUCT_GROUPS = [["Faces", ["FaceArray", "FeatureAngle", "CurvatureSplit"]],
                      ["Points", ["Insertion", "Level", "Normals"]],
                      ["Surface (0 = automatic)", ["Degree", "Tolerance", "ControlPoints",
                                                   "Smoothing"]],
                      ["Output (0 = automatic)", ["Samples", "Jobs"]]]
BRACKET = ROOT / "sample_data" / "l_bracket_tet4.msh"
#: Where the GUI test leaves its screenshot (a CI artifact; the README's is docs/).
SCREENSHOT = ROOT / "out" / "paraview_bracket.png"


@pytest.mark.skipif(shutil.which("xvfb-run") is None, reason="xvfb-run missing (xvfb xauth)")
def test_gui_state_screenshot_and_step(pv_prefix, tmp_path):
    """The GUI opens the README's state: the bracket through Meshcad Reconstruct,
    coloured by fit_deviation over the faces' own fit error (the CLI's figure), a colour
    bar in mm with a fixed format, the panel in workflow order with no Reload button;
    File > Save Data writes the CLI's solid."""
    from vtkmodules.util.numpy_support import vtk_to_numpy
    from vtkmodules.vtkIOImage import vtkPNGReader

    from meshcad_vtk.cli import main

    script = tmp_path / "gui.py"
    script.write_text(GUI_SCRIPT)
    png, step, done = tmp_path / "faces.png", tmp_path / "gui.step", tmp_path / "done"
    res, sec = run_in_env(
        pv_prefix, ["timeout", "300", "xvfb-run", "-a", "-s", "-screen 0 1280x1024x24",
                    "paraview", "--dr", f"--script={script}", "--exit"],
        timeout=360, MESHCAD_PLUGIN=pv_prefix / "plugins" / "meshcad_plugin.py",
        MESHCAD_STATE=ROOT / "paraview_plugin" / "examples" / "bracket.pvsm",
        MESHCAD_DATA=ROOT / "sample_data", MESHCAD_PNG=png, MESHCAD_STEP=step,
        MESHCAD_DONE=done)
    print(f"\nparaview GUI under Xvfb: {sec:.1f} s")
    assert res.returncode == 0 and done.is_file(), res.stderr[-4000:]
    seen = json.loads(done.read_text())
    ref = tmp_path / "cli.json"
    assert main(["reconstruct", str(BRACKET), "-o", str(tmp_path / "cli.step"), "--report",
                 str(ref)]) == 0
    report = json.loads(ref.read_text())
    # The colour: fit_deviation, spanning the faces' fit error as the CLI reports it.
    assert seen["color"] == ["POINTS", "fit_deviation"]
    top = max(f["fit_max_dist"] for f in report["faces"] if f["fit_max_dist"] is not None)
    assert seen["range"][1] == pytest.approx(top, rel=1e-6)
    assert 0.0 <= seen["range"][0] < 1e-3 * top
    assert seen["lut_range"] == pytest.approx(seen["range"], rel=1e-9, abs=1e-12)
    assert seen["bar_visible"] and seen["bar_title"] == "fit deviation"
    assert seen["bar_unit"] == "(mm)" and seen["bar_format"] == "%-#.4f"
    assert seen["bar_auto_format"] == 0
    # The panel: workflow order, sections, no developer's Reload button.
    assert seen["properties"] == RECONSTRUCT_PANEL
    assert seen["groups"] == RECONSTRUCT_GROUPS
    # The STEP file: a valid solid with the command line's faces and volume.
    got, want = step_figures(step), step_figures(tmp_path / "cli.step")
    assert got["valid"] and got["solids"] == 1 and got["faces"] == want["faces"]
    assert got["volume"] == pytest.approx(want["volume"], rel=1e-6)
    # The screenshot: 1024 x 768, not one colour, with the colour map's hues on the faces.
    assert png.stat().st_size > 10_000
    reader = vtkPNGReader()
    reader.SetFileName(str(png))
    reader.Update()
    img = reader.GetOutput()
    nx, ny, _ = img.GetDimensions()
    assert (nx, ny) == (1024, 768)
    rgb = vtk_to_numpy(img.GetPointData().GetScalars())[:, :3].astype(int)
    colours = np.unique(rgb, axis=0)
    assert len(colours) > 100
    background = np.bincount(np.ravel_multi_index(rgb.T, (256, 256, 256))).argmax()
    share_bg = np.mean(np.ravel_multi_index(rgb.T, (256, 256, 256)) == background)
    assert 0.2 < share_bg < 0.95  # the model covers part of the picture
    saturated = (rgb.max(axis=1) - rgb.min(axis=1)) > 60
    assert saturated.mean() > 0.02  # cool-to-warm colours, not grey shading only
    SCREENSHOT.parent.mkdir(exist_ok=True)
    shutil.copyfile(png, SCREENSHOT)


def test_setup_refuses_a_missing_pvpython(tmp_path):
    """A wrong --pvpython is exit 2 with one line naming it, and nothing installed."""
    res = subprocess.run([sys.executable, "-m", "meshcad_vtk.cli", "paraview-setup", "--prefix",
                          str(tmp_path / "pv"), "--pvpython", str(tmp_path / "no-pvpython")],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 2
    assert "no-pvpython: not found" in res.stderr and len(res.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "pv").exists()


#: pvpython: each file through the plugin's reader; counts and bounds as JSON.
READ_PROBE = r'''
import json, sys
import paraview.simple as simple

simple.LoadPlugin(sys.argv[1])
out = {}
for path in sys.argv[2:]:
    reader = simple.MeshcadFEReader(FileName=path)
    reader.UpdatePipeline()
    info = reader.GetDataInformation()
    out[path] = {"points": info.GetNumberOfPoints(), "cells": info.GetNumberOfCells(),
                 "bounds": list(info.GetBounds())}
print("READ " + json.dumps(out))
'''


def _gmsh_part(path, kind):
    """A coarse gmsh part: a sphere, a box with an inner void, or a box whose only
    physical group is one face, saved with ``-save_all`` (gmsh 4.1)."""
    import gmsh

    gmsh.initialize(["-noenv"])
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        if kind == "sphere":
            gmsh.model.occ.addSphere(0, 0, 0, 20.0)
            size = 10.0
        else:
            box = gmsh.model.occ.addBox(0, 0, 0, 40, 30, 20)
            if kind == "void":
                ball = gmsh.model.occ.addSphere(20, 15, 10, 6)
                gmsh.model.occ.cut([(3, box)], [(3, ball)])
            size = 6.0
        gmsh.model.occ.synchronize()
        if kind == "save_all":
            gmsh.model.addPhysicalGroup(2, [1], name="x0")
            gmsh.option.setNumber("Mesh.SaveAll", 1)
        gmsh.option.setNumber("Mesh.MeshSizeMax", size)
        gmsh.option.setNumber("Mesh.MeshSizeMin", size)
        gmsh.model.mesh.generate(3)
        gmsh.option.setNumber("Mesh.MshFileVersion", 4.1)
        gmsh.write(str(path))
    finally:
        gmsh.finalize()
    return path


def first_table_files(folder):
    """The files of issue 10's first table, made the way their writers make them."""
    import meshio

    g = [np.linspace(0, s, 5) for s in (40.0, 20.0, 10.0)]
    pts = np.stack(np.meshgrid(*g, indexing="ij"), -1).reshape(-1, 3)
    idx = np.arange(len(pts)).reshape(5, 5, 5)
    c = np.stack([idx[:-1, :-1, :-1], idx[1:, :-1, :-1], idx[1:, 1:, :-1], idx[:-1, 1:, :-1],
                  idx[:-1, :-1, 1:], idx[1:, :-1, 1:], idx[1:, 1:, 1:], idx[:-1, 1:, 1:]],
                 -1).reshape(-1, 8)
    tets = np.concatenate([c[:, [0, 1, 2, 6]], c[:, [0, 2, 3, 6]], c[:, [0, 3, 7, 6]],
                           c[:, [0, 7, 4, 6]], c[:, [0, 4, 5, 6]], c[:, [0, 5, 1, 6]]])
    u = np.column_stack([np.zeros(len(pts)), np.zeros(len(pts)), 1e-3 * pts[:, 0] ** 2])
    files = {}
    # Abaqus: nodes on z = 0 written with x, y only.
    lines = [f"{i + 1}, {x:g}, {y:g}" if z == 0 else f"{i + 1}, {x:g}, {y:g}, {z:g}"
             for i, (x, y, z) in enumerate(pts)]
    elems = [f"{i + 1}, " + ", ".join(str(k + 1) for k in t) for i, t in enumerate(tets)]
    files["abaqus_2d_nodes"] = folder / "nodes2d.inp"
    files["abaqus_2d_nodes"].write_text("*NODE\n" + "\n".join(lines) +
                                        "\n*ELEMENT, TYPE=C3D4, ELSET=ALL\n" +
                                        "\n".join(elems) + "\n")
    files["rmed"] = folder / "box.rmed"
    meshio.med.write(str(files["rmed"]), meshio.Mesh(pts, [("tetra", tets)],
                                                     point_data={"resu____DEPL": u}))
    files["code_aster_field"] = folder / "aster.vtu"
    meshio.write(files["code_aster_field"], meshio.Mesh(pts, [("tetra", tets)],
                                                        point_data={"resu____DEPL": u}))
    files["metres"] = folder / "beam_m.vtu"
    meshio.write(files["metres"], meshio.Mesh(pts * [0.075, 0.01, 0.01], [("tetra", tets)]))
    for kind in ("sphere", "void", "save_all"):
        files[kind] = _gmsh_part(folder / f"{kind}.msh", kind)
    return files


def test_the_first_tables_files_open_through_the_plugins_reader(pv_prefix, tmp_path):
    """Issue 10's real-file kinds read in pvpython as read_fe reads them: the same
    nodes and cells, the displacement applied (the bounds are the deformed ones)."""
    from meshcad_vtk.io import read_fe

    files = first_table_files(tmp_path)
    script = tmp_path / "read.py"
    script.write_text(READ_PROBE)
    res, _ = run_in_env(pv_prefix, ["pvpython", script,
                                    pv_prefix / "plugins" / "meshcad_plugin.py",
                                    *files.values()])
    assert res.returncode == 0, res.stderr[-4000:]
    line = [ln for ln in res.stdout.splitlines() if ln.startswith("READ ")]
    assert line, res.stdout[-2000:] + res.stderr[-2000:]
    got = json.loads(line[-1][len("READ "):])
    assert "ERROR" not in res.stderr, res.stderr[-4000:]
    for name, path in files.items():
        import warnings

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            mesh = read_fe(path)
        g = got[str(path)]
        assert g["points"] == len(mesh.points), name
        assert g["cells"] == sum(len(c) for c in mesh.cells.values()), name
        lo, hi = mesh.points.min(axis=0), mesh.points.max(axis=0)
        assert np.allclose(g["bounds"][0::2], lo, rtol=1e-6, atol=1e-9), name
        assert np.allclose(g["bounds"][1::2], hi, rtol=1e-6, atol=1e-9), name
