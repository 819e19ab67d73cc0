"""Draw a model's primitives with their ids, and list them.

    .venv/bin/python scripts/view_primitives.py MODEL [--type T] [--units U] [-o PNG]
                                                [--graph N] [--parse]

Writes a PNG (default scripts/.cache/view-<stem>.png): the mesh in 3D, and the primitive boxes
seen from the front (x-z), the side (y-z), the top (x-y) and in 3D, each box labelled
with its id and coloured by kind.  Prints every primitive (kind, box in mm), the
contacts, and with --parse the parse result (labels, unmatched, reason).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from parse_rates import ROOT, analysis, model_path  # first: it puts src/ on sys.path
from flatpack.render import KIND_COLOURS, _axes_equal, box_faces


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("model")
    ap.add_argument("--type", default="auto")
    ap.add_argument("--units", default="auto")
    ap.add_argument("-o", default="")
    ap.add_argument("--graph", type=int, default=0)
    ap.add_argument("--up", default="auto")
    ap.add_argument("--parse", action="store_true")
    ap.add_argument("--no-png", action="store_true")
    args = ap.parse_args(argv)
    path = Path(args.model)
    if not path.exists():
        found, _ = model_path(args.model)
        if found.exists():
            path = found
    units = args.units
    if units == "auto" and path.parent.name == "examples":
        units = "mm"
    a = analysis({"path": str(path), "units": units, "up": args.up}, args.type)
    g = a.graphs.graphs[args.graph]
    prims = g.primitives
    print(f"{path.name}: size {np.round(a.placed.extents_mm).tolist()} mm, pitch "
          f"{a.grid.pitch_mm:.1f} mm, up {a.placed.up} front {a.placed.front}, "
          f"{len(a.graphs.graphs)} graph(s); variant {g.variant!r}")
    for n in a.placed.notes + a.primitives.notes:
        print("  note:", n)
    for p in prims.items:
        lo, hi = prims.box_mm(p)
        size = hi - lo
        print(f"  P{p.id:<3} {p.kind:<6} {p.shape:<8} lo {np.round(lo).astype(int).tolist()} "
              f"size {np.round(size).astype(int).tolist()} fill {p.fill:.2f} vox {p.voxels}"
              f" nb {sorted(g.neighbours(p.id))}")
    if args.parse:
        from flatpack import parse as parse_mod
        res = parse_mod.parse(a, args.type)
        print("parse:", res.ok, res.grammar, res.reason, "| nearest:", res.nearest)
        print("  steps", res.search_steps, f"{res.seconds:.3f}s", "graph", res.graph_index)
        if res.ok:
            print("  derivation", " ".join(res.derivation))
            for pid, lab in sorted(res.labels.items()):
                print(f"   P{pid}: {lab} ({res.roles[pid]})")
            for c in res.completed:
                print("   completed", c["label"], np.round(c["min_mm"]).tolist(),
                      np.round(c["max_mm"]).tolist())
        print("  tried", res.tried)
    if args.no_png:
        return 0
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    fig = plt.figure(figsize=(16, 11))
    v = np.asarray(a.placed.vertices_mm)
    f = np.asarray(a.placed.faces)
    ax = fig.add_subplot(2, 3, 1, projection="3d")
    sel = f if len(f) <= 20000 else f[np.linspace(0, len(f) - 1, 20000).astype(int)]
    ax.add_collection3d(Poly3DCollection(v[sel], facecolor="#cccccc", edgecolor="#555555",
                                         linewidths=0.1, alpha=0.6))
    _axes_equal(ax, v)
    ax.set_title("mesh")
    ax = fig.add_subplot(2, 3, 2, projection="3d")
    for p in prims.items:
        lo, hi = prims.box_mm(p)
        ax.add_collection3d(Poly3DCollection(box_faces(lo, hi), facecolor=KIND_COLOURS.get(p.kind, "#888"),
                                             edgecolor="k", linewidths=0.3, alpha=0.35))
        c = (lo + hi) / 2
        ax.text(c[0], c[1], c[2], str(p.id), fontsize=7)
    _axes_equal(ax, v)
    ax.set_title("primitives")
    for k, (i, j, name) in enumerate([(0, 2, "front x-z"), (1, 2, "side y-z"), (0, 1, "top x-y")]):
        ax = fig.add_subplot(2, 3, 4 + k)
        for p in sorted(prims.items, key=lambda p: -p.voxels):
            lo, hi = prims.box_mm(p)
            ax.add_patch(plt.Rectangle((lo[i], lo[j]), max(hi[i] - lo[i], 1), max(hi[j] - lo[j], 1),
                                       facecolor=KIND_COLOURS.get(p.kind, "#888"), alpha=0.3,
                                       edgecolor="k", linewidth=0.5))
            ax.text((lo[i] + hi[i]) / 2, (lo[j] + hi[j]) / 2, str(p.id), fontsize=7,
                    ha="center", va="center")
        ax.set_xlim(v[:, i].min() - 20, v[:, i].max() + 20)
        ax.set_ylim(v[:, j].min() - 20, v[:, j].max() + 20)
        ax.set_aspect("equal")
        ax.set_title(name)
    ax = fig.add_subplot(2, 3, 3, projection="3d")
    ax.add_collection3d(Poly3DCollection(v[sel], facecolor="#cccccc", edgecolor="#555555",
                                         linewidths=0.1, alpha=0.6))
    _axes_equal(ax, v)
    ax.view_init(elev=20, azim=-150)
    ax.set_title("mesh from the other side")
    out = Path(args.o) if args.o else ROOT / "scripts" / ".cache" / f"view-{path.stem}.png"
    fig.tight_layout()
    fig.savefig(out, dpi=70)
    print("wrote", out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
