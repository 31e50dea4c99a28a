"""Copy an SB3 archive without its optimizer state (``policy.optimizer.pth``): what ``models/*.zip`` ship
(the evaluator loads the policy weights only; the optimizer's Adam moments double the file and serve
only ``--resume``).  Entries are written in the archive's order with a fixed timestamp, so the same model
gives the same bytes.

    python scripts/strip_optimizer.py runs/jobppo-s0/final_model.zip models/job_ppo_s0.zip
"""
from __future__ import annotations

import argparse
import zipfile
from pathlib import Path

DROP = ("policy.optimizer.pth",)


def strip(src: Path, dst: Path) -> list[str]:
    """Write ``dst`` = ``src`` less :data:`DROP`; returns the entries kept."""
    with zipfile.ZipFile(src) as zin:
        names = zin.namelist()
        if "data" not in names or "policy.pth" not in names:
            raise SystemExit(f"{src}: not an SB3 archive (no 'data' / 'policy.pth')")
        kept = [n for n in names if n not in DROP]
        dst.parent.mkdir(parents=True, exist_ok=True)
        with zipfile.ZipFile(dst, "w", zipfile.ZIP_DEFLATED) as zout:
            for n in kept:
                zout.writestr(zipfile.ZipInfo(n, date_time=(1980, 1, 1, 0, 0, 0)), zin.read(n),
                              compress_type=zipfile.ZIP_DEFLATED)
    return kept


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("src", type=Path)
    ap.add_argument("dst", type=Path)
    a = ap.parse_args()
    kept = strip(a.src, a.dst)
    print(f"wrote {a.dst} ({a.dst.stat().st_size} bytes): {kept}")


if __name__ == "__main__":
    main()
