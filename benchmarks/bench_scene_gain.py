"""Every shipped example scene: the print solved for the scene's viewer (every scanline checked under it), the
default print (the default viewing zone) and one solved for a viewer at 600 mm, each against the best regular
lenticular, all seen through the scene (its effects as shipped; ``auto`` traces any print with depth steps).

    python benchmarks/bench_scene_gain.py            # both samples x every scene in samples/scenes
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(Path(__file__).resolve().parent))
from _results import bench_args, machine_line, update_section  # noqa: E402
from _results import mean_psnr as _mean  # noqa: E402

from lenticad import load_lightfield, load_profile  # noqa: E402
from lenticad.pipeline import optimize  # noqa: E402
from lenticad.simulation.report import run_scene  # noqa: E402
from lenticad.simulation.scene import load_scene  # noqa: E402
from lenticad.solver.optics_model import DEFAULT_VIEWING_ZONE_MM, DEFAULT_ZONE_PATH_MM  # noqa: E402

#: The default viewer before 2026-12-21 (one viewer; now the default scene's, inside the default zone).
ONE_VIEWER = dict(viewer_distance_mm=600.0, viewer_path_mm=(-120.0, 120.0))


def main() -> None:
    args = bench_args(__doc__, quick=False)
    profile = load_profile()
    lines = [
        machine_line(),
        "",
        "Command: `python benchmarks/bench_scene_gain.py`. Each sample printed 100 mm wide; *solved for the scene*: "
        "`lenticad optimize --scene SCENE.toml` (the scene's viewer; the crossing charge for a gray print, none "
        "under an opaque image plane; every scanline checked under the scene against the regular lenticulars and "
        "taken from whichever it shows best, as `--scene` does by default; *scanlines from* says how many came from "
        "where); *default print*: the default solve (the default viewing zone, 400-2000 mm away on -300..300 mm, "
        "crossing charged; *in zone*: whether the scene's viewer is inside it); *one viewer at 600 mm*: "
        "`--viewer-distance-mm 600 --viewer-path-mm -120,120`, the default before 2026-12-21. Each is simulated as "
        "`lenticad simulate --scene SCENE.toml` does (the scene's effects as shipped; the effects the adaptive "
        "print ran are used for every regular lenticular, whose pixels are solved with the same model and viewer). "
        "Mean PSNR (dB) against the input light field; *ahead* counts strictly.",
        "",
        "| scene | sample | effects run (solved for the scene) | solved for the scene | scanlines from | "
        "best regular | default print | in zone | best regular (default's viewer) | one viewer at 600 mm | "
        "best regular (600 mm) |",
        "|---|---|---|---:|---|---:|---:|---|---:|---:|---:|",
    ]
    wins = [0, 0, 0, 0]
    zone_wins = [0, 0]
    with tempfile.TemporaryDirectory() as tmp:
        for scene_path in sorted((ROOT / "samples" / "scenes").glob("*.toml")):
            scene = load_scene(scene_path)
            for sample in ("layered_planes", "wall_and_discs"):
                lf = load_lightfield(ROOT / "samples" / sample)
                # as `optimize --scene` does: no crossing charge under an opaque image plane (nothing to cross)
                crossing = scene.appearance == "printed"
                told = dict(
                    viewer_distance_mm=scene.viewer_distance_mm,
                    viewer_path_mm=scene.path_mm,
                    crossing=crossing,
                    check_scene=scene,
                )
                cells = []
                effects = ""
                (near, far), (za, zb) = DEFAULT_VIEWING_ZONE_MM, DEFAULT_ZONE_PATH_MM
                inside = (
                    near <= scene.viewer_distance_mm <= far and za <= min(scene.path_mm) <= max(scene.path_mm) <= zb
                )
                for kw in (told, {}, ONE_VIEWER):
                    layout, grid = optimize(lf, profile, width_mm=100.0, progress=False, **kw)
                    if kw is told:
                        taken = ", ".join(f"{k}: {n}" for k, n in layout.scanline_check["scanlines_from"].items())
                    res = run_scene(layout, profile, scene, Path(tmp) / f"{scene_path.stem}_{sample}", grid)
                    m = res["metrics"]
                    cells.append((_mean(m["adaptive"]["psnr_db"]), _mean(m["regular"]["psnr_db"]), m["regular_width"]))
                    if not effects:
                        effects = ", ".join(d["effect"] for d in res["effects"] if d["on"])
                (a, g, gw), (d, dg, dgw), (z, zg, zgw) = cells
                line = (
                    f"| {scene_path.name} | {sample} | {effects} | {a:.2f} | {taken} | {g:.2f} ({gw} px) | {d:.2f} | "
                    f"{'yes' if inside else 'no'} | {dg:.2f} ({dgw} px) | {z:.2f} | {zg:.2f} ({zgw} px) |"
                )
                print(line, flush=True)
                lines.append(line)
                wins[0] += 1
                wins[1] += a > g
                wins[2] += d > dg
                wins[3] += z > zg
                zone_wins[0] += inside
                zone_wins[1] += inside and d > dg
    lines += [
        "",
        f"- solved for the scene's viewer: ahead of the best regular lenticular on {wins[1]} of {wins[0]}; "
        f"the default print: on {wins[2]} of {wins[0]} ({zone_wins[1]} of the {zone_wins[0]} whose viewer is inside "
        f"the default zone); one viewer at 600 mm: on {wins[3]} of {wins[0]}.",
    ]
    print(lines[-1])
    if not args.no_write:
        update_section("Example scenes: solved for the scene's viewer vs regular", "\n".join(lines))


if __name__ == "__main__":
    main()
