"""Run by ParaView's own ``pvpython`` (not by pytest): open each file given on the command line with the
reader ParaView picks for it and print, as JSON, its time values and, per time step, the number of points,
the point arrays (components and values), the points and the image geometry. The test compares that with
the HDF5 files the export was made from. ``--glyph=FILE.vtp`` instead applies the glyph recipes of
``docs/export.md`` to one frame and reports each rod's segment (Line glyph oriented by ``axis``, scaled by
``length``) and each sphere glyph's extent (Sphere glyph scaled by ``diameter``)."""

import json
import sys

from paraview import servermanager
from paraview.simple import Glyph, OpenDataFile
from vtkmodules.util.numpy_support import vtk_to_numpy


def leaves(d):
    """The datasets of a (possibly nested) composite dataset, in order."""
    if not d.IsA("vtkCompositeDataSet"):
        return [d]
    it = d.NewIterator()
    it.InitTraversal()
    out = []
    while not it.IsDoneWithTraversal():
        out.append(it.GetCurrentDataObject())
        it.GoToNextItem()
    return out


def describe(d):
    pd = d.GetPointData()
    arrays = {pd.GetArrayName(i): vtk_to_numpy(pd.GetArray(i)).tolist() for i in range(pd.GetNumberOfArrays())}
    comps = {pd.GetArrayName(i): pd.GetArray(i).GetNumberOfComponents() for i in range(pd.GetNumberOfArrays())}
    fd = d.GetFieldData()
    field = {fd.GetArrayName(i): vtk_to_numpy(fd.GetArray(i)).tolist() for i in range(fd.GetNumberOfArrays())
             if fd.GetArray(i) is not None}  # numeric field data (e.g. TimeValue)
    out = {"class": d.GetClassName(), "n_points": d.GetNumberOfPoints(), "arrays": comps, "values": arrays,
           "field": field}
    if d.IsA("vtkImageData"):
        out.update(dims=list(d.GetDimensions()), origin=list(d.GetOrigin()), spacing=list(d.GetSpacing()))
    elif d.GetNumberOfPoints():
        out["points"] = vtk_to_numpy(d.GetPoints().GetData()).tolist()
    return out


def glyphs(path):
    """The recipes' output: per rod glyph its two end points [m]; per sphere glyph its extent [m]."""
    reader = OpenDataFile(path)
    n = servermanager.Fetch(reader).GetNumberOfPoints()
    rods = Glyph(Input=reader, GlyphType="Line", GlyphMode="All Points")
    rods.OrientationArray, rods.ScaleArray = ["POINTS", "axis"], ["POINTS", "length"]
    rods.ScaleFactor = 1.0  # after the array: choosing a scale array resets the factor
    lines = servermanager.Fetch(rods)
    pts = vtk_to_numpy(lines.GetPoints().GetData())
    ends = []
    for c in range(lines.GetNumberOfCells()):
        cell = lines.GetCell(c)
        ends.append([pts[cell.GetPointId(0)].tolist(), pts[cell.GetPointId(cell.GetNumberOfPoints() - 1)].tolist()])
    spheres = Glyph(Input=reader, GlyphType="Sphere", GlyphMode="All Points")
    spheres.OrientationArray, spheres.ScaleArray = ["POINTS", "No orientation array"], ["POINTS", "diameter"]
    spheres.ScaleFactor = 1.0
    sp = vtk_to_numpy(servermanager.Fetch(spheres).GetPoints().GetData()).reshape(n, -1, 3)
    return {"segments": ends, "sphere_extent": (sp.max(axis=1) - sp.min(axis=1)).tolist()}


report = {}
for path in sys.argv[1:]:
    if path.startswith("--glyph="):
        report[path] = glyphs(path.removeprefix("--glyph="))
        continue
    reader = OpenDataFile(path)
    ts = reader.TimestepValues  # a list, one float for a single step, or empty
    times = list(ts) if hasattr(ts, "__len__") else [ts]
    steps = []
    for t in times:
        reader.UpdatePipeline(t)
        steps.append({"time": t, "blocks": [describe(b) for b in leaves(servermanager.Fetch(reader))]})
    report[path] = {"reader": reader.GetXMLName(), "times": times, "steps": steps}
print("PVPROBE " + json.dumps(report))
