"""inspect.png: the model beside its primitives, coloured by kind (matplotlib, headless)."""

from __future__ import annotations

import io

import numpy as np

KIND_COLOURS = {
    "h": "#4e79a7", "v": "#e15759", "f": "#59a14f", "leg": "#f28e2b", "pole": "#b07aa1",
    "wheel": "#9c755f", "disc": "#76b7b2", "block": "#bab0ac", "handle": "#222222",
}


def box_faces(lo, hi):
    x0, y0, z0 = lo
    x1, y1, z1 = hi
    p = np.array([[x0, y0, z0], [x1, y0, z0], [x1, y1, z0], [x0, y1, z0],
                  [x0, y0, z1], [x1, y0, z1], [x1, y1, z1], [x0, y1, z1]])
    quads = [[0, 1, 2, 3], [4, 5, 6, 7], [0, 1, 5, 4], [2, 3, 7, 6], [1, 2, 6, 5], [0, 3, 7, 4]]
    return [p[q] for q in quads]


def _axes_equal(ax, v):
    c = (v.min(0) + v.max(0)) / 2
    r = (v.max(0) - v.min(0)).max() / 2 * 1.05
    ax.set_xlim(c[0] - r, c[0] + r)
    ax.set_ylim(c[1] - r, c[1] + r)
    ax.set_zlim(c[2] - r, c[2] + r)
    ax.set_axis_off()
    ax.view_init(elev=20, azim=-65)


def inspect_png(a, dpi: int = 90) -> bytes:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    v = np.asarray(a.placed.vertices_mm)
    faces = np.asarray(a.placed.faces)
    if len(faces) > 30000:  # draw a sample of a big mesh
        faces = faces[np.linspace(0, len(faces) - 1, 30000).astype(int)]
    fig = plt.figure(figsize=(11, 5.5))
    ax1 = fig.add_subplot(1, 2, 1, projection="3d")
    ax1.add_collection3d(Poly3DCollection(v[faces], facecolor="#d9c8a9", edgecolor="#8a7a5c",
                                          linewidths=0.05, alpha=0.5))
    _axes_equal(ax1, v)
    ax1.set_title("input (kit frame)", fontsize=10)
    ax2 = fig.add_subplot(1, 2, 2, projection="3d")
    kinds = set()
    for p in a.primitives.items:
        kinds.add(p.kind)
        faces3d = [f for lo, hi in a.primitives.shape_boxes_mm(p) for f in box_faces(lo, hi)]
        ax2.add_collection3d(Poly3DCollection(faces3d, facecolor=KIND_COLOURS.get(
            p.kind, "#edc948"), edgecolor="#333333", linewidths=0.3, alpha=0.45))
    _axes_equal(ax2, v)
    title = f"{len(a.primitives.items)} primitives"
    if a.parse is not None:
        title += f" - {a.parse.summary()}"
    ax2.set_title(title, fontsize=10)
    ax2.legend(handles=[Patch(color=KIND_COLOURS.get(k, "#edc948"), label=k)
                        for k in sorted(kinds)], loc="lower right", fontsize=8)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, metadata={"Software": None})
    plt.close(fig)
    return buf.getvalue()
