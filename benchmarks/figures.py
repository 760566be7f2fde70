"""The mission maps committed under ``reports/figures/`` (issue 15), made with tcover's own
commands.

Run from the repository root::

    python benchmarks/figures.py --overwrite

For each real DEM's fixed-wing mission variant (``instances/real/<dem>-fixedwing.json``: three
UAVs on jacksboro, two on rmnp, one shared launch site, sorties of up to 90 minutes that
return to it) it plans with ``pdv`` (seed 0), verifies the plan, and draws

- ``<dem>-fixedwing.png``: the 2D map with the seen ground coloured by the UAV that sees it
  (``tcover plot --coverage-by-uav``): who flies where, who sees what;
- ``<dem>-fixedwing-3d.png``: the 2D map (seen, unseen, uncoverable) beside the perspective
  view of the flights above the terrain (``--view 3d``).

Why these instances: the fixed-wing variants see (nearly) everything coverable from one launch
site in a few sorties per UAV, so a map shows all a planner asks -- who flies where, launch and
landing, what is no-fly, what is seen.  The multirotor variants' 25-minute batteries reach a
quarter of jacksboro's coverable ground and a tenth of rmnp's (the maps are mostly "coverable,
unseen"), and the base instances, without launch sites, give one UAV nearly all the work and
park the others in tiny hidden pockets.  The plans (1.6 MB and 0.6 MB) are not committed;
``--plans DIR`` keeps them (default: a temporary folder), to check them with ``tcover verify``
or export them.  About 4 minutes here (2 cores, busy).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
INSTANCES = ("jacksboro-fixedwing", "rmnp-fixedwing")


def _run(*args: str) -> None:
    command = [sys.executable, "-m", "tcover.cli", *args]
    print("$ tcover " + " ".join(args), file=sys.stderr, flush=True)
    start = time.monotonic()
    subprocess.run(command, cwd=ROOT, check=True, stdout=subprocess.DEVNULL)
    print(f"  {time.monotonic() - start:.0f} s", file=sys.stderr, flush=True)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("-o", "--output", default="reports/figures", help="folder for the PNGs")
    parser.add_argument("--overwrite", action="store_true", help="replace existing files")
    parser.add_argument("--only", default=None, help="one instance, e.g. rmnp-fixedwing")
    parser.add_argument("--plans", default=None, metavar="DIR",
                        help="keep the plans here (default: a temporary folder)")
    args = parser.parse_args(argv)
    out = Path(args.output)
    (ROOT / out).mkdir(parents=True, exist_ok=True)
    again = ["--overwrite"] if args.overwrite else []
    with tempfile.TemporaryDirectory() as scratch:
        plans = Path(args.plans or scratch).resolve()
        plans.mkdir(parents=True, exist_ok=True)
        for name in INSTANCES if args.only is None else (args.only,):
            instance = f"instances/real/{name}.json"
            plan = str(plans / f"{name}.solution.json")
            _run("solve", instance, "--solver", "pdv", "--seed", "0", "-o", plan, "--quiet",
                 "--overwrite")
            _run("verify", instance, plan)
            _run("plot", instance, plan, "-o", str(out / f"{name}.png"), "--coverage-by-uav",
                 *again)
            _run("plot", instance, plan, "-o", str(out / f"{name}-3d.png"), "--view", "3d",
                 *again)
    return 0


if __name__ == "__main__":
    sys.exit(main())
