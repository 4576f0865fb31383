#!/usr/bin/env python3
"""Log-log plot of relMSE against time from a convergence CSV (strategy,seconds,spp,rays,relmse,...)."""
import csv
import sys
from collections import defaultdict

try:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
except ImportError:
    sys.exit("plot_convergence.py: matplotlib missing (apt-get install python3-matplotlib)")


def main(path, out, title):
    curves = defaultdict(lambda: ([], []))
    with open(path) as f:
        for row in csv.DictReader(f):
            t, e = float(row["seconds"]), float(row["relmse"])
            if t > 0 and e > 0:
                curves[row["strategy"]][0].append(t)
                curves[row["strategy"]][1].append(e)
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for name, (t, e) in curves.items():
        ax.loglog(t, e, marker="o", markersize=3, label=name)
    ax.set_xlabel("render time (s, 2 threads)")
    ax.set_ylabel("relMSE")
    ax.set_title(title)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out, dpi=110)


if __name__ == "__main__":
    if len(sys.argv) < 3:
        sys.exit("usage: plot_convergence.py CSV OUT.png [TITLE]")
    main(sys.argv[1], sys.argv[2], sys.argv[3] if len(sys.argv) > 3 else sys.argv[1])
