"""How far lib3mf's 3MF text puts a float32 vertex coordinate from its value, in float32 steps, per decimal
precision; the reason mesh vertices lie on a grid 4 float32 steps wide (lenticad.cad.sweep.mesh_grid_mm).

    python benchmarks/lib3mf_text_error.py      # prints only (the export writes lib3mf's default, 6)
"""

from __future__ import annotations

import re
import sys
import tempfile
import zipfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))


def text_error_steps(scale_mm: float, precision: int, n: int = 30000, seed: int = 0) -> float:
    """Largest |written - value| over ``n`` random float32 coordinates in [0, scale_mm), in float32 steps
    at ``scale_mm``."""
    import lib3mf

    from lenticad.cad.threemf import set_mesh  # the export's own way of handing lib3mf a mesh

    v = (np.random.default_rng(seed).random((n, 3)) * scale_mm).astype(np.float32)
    w = lib3mf.get_wrapper()
    model = w.CreateModel()
    obj = model.AddMeshObject()
    set_mesh(w, obj, v, np.arange(n, dtype=np.uint32).reshape(-1, 3))
    model.AddBuildItem(obj, w.GetIdentityTransform())
    writer = model.QueryWriter("3mf")
    writer.SetDecimalPrecision(precision)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "t.3mf"
        writer.WriteToFile(str(path))
        text = zipfile.ZipFile(path).read("3D/3dmodel.model").decode()
    got = np.array(re.findall(r'<vertex x="([^"]+)" y="([^"]+)" z="([^"]+)"', text), dtype=np.float64)
    return float(np.abs(got - v.astype(np.float64)).max() / np.spacing(np.float32(scale_mm)))


def main() -> None:
    print("| coordinates up to (mm) | decimals | largest error (float32 steps) |")
    print("|---:|---:|---:|")
    for scale in (500.0, 40.0, 2.0):
        for precision in (6, 7, 8, 9):
            print(f"| {scale:g} | {precision} | {text_error_steps(scale, precision):.2f} |")


if __name__ == "__main__":
    main()
