"""What accuracy costs in time, for both presets: CSV, the log-log plot of
error against run time with the Pareto front, the headline, and scaling.

    python scripts/accuracy_cost.py [--quick] [--repeats 3] [--out cost] [--quiet]

The same as ``jaxsph cost``; writes OUT/cost.csv, OUT/cost_<preset>.png,
OUT/scaling.csv and OUT/cost.md (atomically).
"""
import sys

from jaxsph.cli import main

if __name__ == "__main__":
    sys.exit(main(["cost", *sys.argv[1:]]))
