#!/usr/bin/env python3
"""Maps of where a split ITS specimen carries its load, from the link dumps of
`cargo run --release --example split_anatomy -- CONFIG SEED DISC_MM STEP_MM DUMP_DIR`.

    scripts/anatomy_map.py OUT.png DUMP_DIR/state-A.csv [DUMP_DIR/state-B.csv ...]

One panel per dump, in mm: broken links black, links past 90 % damage red, links pushed
together by more than 0.15 N blue (line width growing with the force). Needs matplotlib.
"""
import csv
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.collections import LineCollection  # noqa: E402

COMPRESSION_SHOWN_N = 0.15


def style(row):
    """(colour, line width) of a link as the map draws it, or None for a link left out."""
    normal = float(row["normal_n"])
    if row["broken"] == "1":
        return "black", 1.5
    if float(row["damage"]) > 0.9:
        return "red", 1.0
    if normal < -COMPRESSION_SHOWN_N:
        return "blue", min(3.0, -3.0 * normal)
    return None


def panel(ax, path):
    """Draws one dump; returns the largest coordinate of any link end (mm)."""
    segments, styles, reach = [], [], 0.0
    with open(path, newline="") as f:
        for row in csv.DictReader(f):
            ends = (float(row["xi"]), float(row["yi"])), (float(row["xj"]), float(row["yj"]))
            reach = max(reach, *(abs(c) for end in ends for c in end))
            shown = style(row)
            if shown:
                segments.append(ends)
                styles.append(shown)
    colours, widths = zip(*styles) if styles else ((), ())
    ax.add_collection(LineCollection(segments, colors=colours, linewidths=widths))
    ax.set_aspect("equal")
    travel = path.rsplit("state-", 1)[-1].removesuffix(".csv")
    ax.set_title(f"travel {travel} mm")
    return reach


def main():
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    out, dumps = sys.argv[1], sys.argv[2:]
    fig, axes = plt.subplots(1, len(dumps), figsize=(4.2 * len(dumps), 4.4), squeeze=False)
    reach = max(panel(ax, path) for ax, path in zip(axes[0], dumps)) + 1.0
    for ax in axes[0]:
        ax.set_xlim(-reach, reach)
        ax.set_ylim(-reach, reach)
    fig.savefig(out, dpi=60, bbox_inches="tight")


if __name__ == "__main__":
    main()
