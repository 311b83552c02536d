"""Make the lens designs that ship with the package (``lenticad/data/lens_designs``).

    python scripts/ship_lens_designs.py

For every shipped print profile, every lens width it offers, upright, with the default lens model and image
surface: designed afresh by this checkout's code (no cache read), written as ``<key>.json`` (the cache's own
format and key), and any file there that no current spec names removed. Run it after a change to the lens
design code or to a shipped profile; ``tests/solver/test_shipped_designs.py`` fails until then.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from lenticad.profiles import available_profiles, load_profile  # noqa: E402
from lenticad.solver.lenses import SHIPPED_DESIGNS_DIR, _design_normalised, shipped_path, shipped_specs  # noqa: E402


def main() -> None:
    SHIPPED_DESIGNS_DIR.mkdir(parents=True, exist_ok=True)
    wanted = set()
    for name in available_profiles():
        for spec in shipped_specs(load_profile(name)):
            path = shipped_path(spec)
            wanted.add(path.name)
            design = _design_normalised(spec)
            path.write_text(json.dumps(design.to_dict(), indent=1) + "\n")
            print(f"{name}: {spec.views} px -> {path.name}")
    for stale in SHIPPED_DESIGNS_DIR.glob("*.json"):
        if stale.name not in wanted:
            stale.unlink()
            print(f"removed {stale.name} (no shipped profile needs it)")


if __name__ == "__main__":
    main()
