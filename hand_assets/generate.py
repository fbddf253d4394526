"""Write ``hand_arm.xml``, every ``scene_*.xml`` and the built-in hands' MJCF (``hands/``).

Run ``python -m hand_assets.generate`` after changing the generator (or the joint table
in ``synergies.hand``); ``--check`` exits 1 if a written file would change, which is
what the test of the committed files uses.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from hand_assets import five_finger, four_finger
from hand_assets.hand_arm import hand_arm_xml
from hand_assets.scene import build_scene
from hand_assets.scenes import SCENE_SPECS

ASSET_DIR = Path(__file__).resolve().parent


def generated_files() -> dict[str, str]:
    """File name -> text of every generated file."""
    files = {"hand_arm.xml": hand_arm_xml()}
    for spec in SCENE_SPECS:
        files[f"scene_{spec.name}.xml"] = build_scene(spec, files)
    # The other built-in hands, each on a fixed mount with its bare scene.
    files.update(four_finger.files())
    files.update(five_finger.files())
    return files


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m hand_assets.generate", description=__doc__)
    parser.add_argument("--check", action="store_true", help="only report files that would change")
    parser.add_argument("--out", type=Path, default=ASSET_DIR, help="output directory")
    args = parser.parse_args(argv)
    stale = []
    for name, text in generated_files().items():
        path = args.out / name
        path.parent.mkdir(parents=True, exist_ok=True)
        if path.exists() and path.read_text() == text:
            continue
        stale.append(name)
        if not args.check:
            path.write_text(text)
    if args.check and stale:
        print("stale generated files: " + ", ".join(stale), file=sys.stderr)
        return 1
    for name in stale:
        print(f"wrote {args.out / name}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
