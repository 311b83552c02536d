"""Every shipped example scene: the print solved for the scene's viewer, and the default print, against the best
regular lenticular, all seen through the scene (its effects as shipped; ``auto`` traces any print with depth steps).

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
from lenticad.simulate.report import run_scene  # noqa: E402
from lenticad.simulate.scene import load_scene  # noqa: E402

ZONE_MM = (400.0, 2000.0)
ZONE_PATH_MM = (-300.0, 300.0)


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
        "where); *default*: the default solve (600 mm, -120..120 mm, crossing charged). Each "
        "is simulated as `lenticad simulate --scene SCENE.toml` does (the scene's effects as shipped; the effects "
        "the adaptive print ran are used for every regular lenticular, whose pixels are solved with the same model "
        "and viewer). *solved for the zone*: `--viewing-zone-mm 400-2000 --viewer-path-mm -300,300` (a wall "
        "print's passers-by; crossing as for the scene). Mean PSNR (dB) against the input light field.",
        "",
        "| scene | sample | effects run (solved for the scene) | solved for the scene | scanlines from | "
        "best regular | default print | best regular (default's viewer) | solved for the zone | best regular (zone) |",
        "|---|---|---|---:|---|---:|---:|---:|---:|---:|",
    ]
    wins = [0, 0, 0, 0]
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
                zone = dict(viewing_zone_mm=ZONE_MM, viewer_path_mm=ZONE_PATH_MM, crossing=crossing)
                for kw in (told, {}, zone):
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
                    f"{dg:.2f} ({dgw} px) | {z:.2f} | {zg:.2f} ({zgw} px) |"
                )
                print(line, flush=True)
                lines.append(line)
                wins[0] += 1
                wins[1] += a > g
                wins[2] += d > dg
                wins[3] += z > zg
    lines += [
        "",
        f"- solved for the scene's viewer: ahead of the best regular lenticular on {wins[1]} of {wins[0]}; "
        f"the default print: on {wins[2]} of {wins[0]}; solved for the zone: on {wins[3]} of {wins[0]}.",
    ]
    print(lines[-1])
    if not args.no_write:
        update_section("Example scenes: solved for the scene's viewer vs regular", "\n".join(lines))


if __name__ == "__main__":
    main()
