"""What FreeCAD sees in STEP files: run by ``freecadcmd``, never imported by pytest.

FreeCAD's own Python cannot import flatpack (or the venv's numpy), so this
script is standalone.  ``freecadcmd`` takes every extra argument as a file to
open, so the input comes through the environment::

    FLATPACK_PROBE_IN=request.json freecadcmd tests/freecad_probe.py

request.json: ``{"files": ["a.step", ...], "out": "result.json"}``.  The
result (also printed on one line starting with ``FLATPACK_PROBE_JSON``, after
FreeCAD's banner) is ``{"files": {path: report}}`` with, per file::

    {"ok": true, "valid": true, "solids": 11,
     "shape": {"volume": ..., "bbox": [xmin, ymin, zmin, xmax, ymax, zmax]},
     "objects": [{"label": "A1-side-left", "solids": 1, "valid": true,
                  "volume": ..., "bbox": [...]}],
     "error": ""}

``shape`` comes from ``Part.read`` (geometry only, no names); ``objects`` from
``Import.insert(path, doc, merge=False, useLinkGroup=False)`` into a fresh
document, which keeps the STEP product names as object labels: one entry per
object that holds solids (assembly containers, whose shape is the union of
their children's, are skipped).  Without a GUI, FreeCAD 0.20 segfaults in
``Import.open`` always and in ``Import.insert`` with its default options on any
STEP assembly; neither is used that way.
"""

import json
import os
import sys
import traceback

import FreeCAD
import Import
import Part

MARK = "FLATPACK_PROBE_JSON"


def _bbox(shape):
    b = shape.BoundBox
    return [b.XMin, b.YMin, b.ZMin, b.XMax, b.YMax, b.ZMax]


def probe(path):
    report = {"ok": False, "valid": False, "solids": 0, "shape": {}, "objects": [], "error": ""}
    try:
        shape = Part.read(path)
        report["valid"] = bool(shape.isValid())
        report["solids"] = len(shape.Solids)
        report["shape"] = {"volume": shape.Volume, "bbox": _bbox(shape)}
        doc = FreeCAD.newDocument("probe")
        try:
            # the default (merge=True, useLinkGroup=True) segfaults FreeCAD 0.20
            # headless on any STEP assembly; these keep one object per solid
            Import.insert(path, doc.Name, merge=False, useLinkGroup=False)
            for obj in doc.Objects:
                s = getattr(obj, "Shape", None)
                if s is None or s.isNull() or not s.Solids:
                    continue
                # an assembly node (App::Part, or a compound of children) repeats its
                # children's solids; keep the leaves, the objects with no solid children
                if obj.TypeId == "App::Part" or any(
                        getattr(c, "Shape", None) is not None and c.Shape.Solids
                        for c in getattr(obj, "OutList", [])):
                    continue
                report["objects"].append({"label": obj.Label, "solids": len(s.Solids),
                                          "valid": bool(s.isValid()), "volume": s.Volume,
                                          "bbox": _bbox(s)})
        finally:
            FreeCAD.closeDocument(doc.Name)
        report["ok"] = True
    except Exception:  # noqa: BLE001 - every failure is reported, not raised
        report["error"] = traceback.format_exc(limit=3)
    return report


def main():
    request_path = os.environ.get("FLATPACK_PROBE_IN", "")
    with open(request_path, encoding="utf-8") as fh:
        request = json.load(fh)
    result = {"files": {p: probe(p) for p in request["files"]}}
    text = json.dumps(result, sort_keys=True)
    if request.get("out"):
        with open(request["out"], "w", encoding="utf-8") as fh:
            fh.write(text)
    sys.stdout.write(MARK + " " + text + "\n")
    sys.stdout.flush()


main()
