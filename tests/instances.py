"""Named instances shared by the solver, solution and verifier tests (as dicts)."""

from __future__ import annotations

import json
import math

import numpy as np

from conftest import ROOT, instance_dict


def demo() -> dict:
    """The shipped demo: 48×48 hills, two outposts, three UAVs."""
    return json.loads((ROOT / "instances" / "demo.json").read_text())


def small_hills() -> dict:
    """16×20 hills with non-square cells, one outpost, two UAVs."""
    return instance_dict(name="small-hills")


def cones() -> dict:
    """14×14 undulations with viewing cones and a sensor range, two UAVs."""
    return instance_dict(
        name="cones",
        terrain={"generator": {"family": "undulations", "seed": 4, "rows": 14, "cols": 14,
                               "relief": 40}, "cell_size": [8, 6]},
        outposts=[{"x": 10, "y": 10, "mast": 3}],
        sensor={"range": 120, "cones": {"theta0_deg": 35, "theta_max_deg": 75}})


def two_shadows(uavs: int = 1) -> dict:
    """Paper Fig. 2: two hidden regions behind two hills; one UAV leaves one unflown."""
    y, x = np.mgrid[0:20, 0:40].astype(float)
    hills = (40 * np.exp(-((x - 9) ** 2 + (y - 10) ** 2) / 18.0)
             + 40 * np.exp(-((x - 31) ** 2 + (y - 10) ** 2) / 18.0))
    return instance_dict(name="two-shadows",
                         terrain={"heights": hills.round(3).tolist(), "cell_size": 10},
                         outposts=[{"x": 200, "y": 100, "mast": 3}], uavs=uavs,
                         flight={"clearance": 2, "max_agl": 60, "margin": 1})


def exposed() -> dict:
    """Flat open ground under a tall mast: nothing is flyable, nothing coverable."""
    return instance_dict(name="exposed", terrain={"heights": np.zeros((8, 8)).tolist(),
                                                  "cell_size": 10},
                         outposts=[{"x": 35, "y": 35, "mast": 30}])


def with_starts() -> dict:
    """small_hills with the UAVs' start positions given."""
    return instance_dict(name="with-starts", starts=[[150, 170], [180, 0]])


def robust_hills() -> dict:
    """small_hills with every error stated: its outpost within 12 m and its mast ±1 m, the DEM
    ±1 m, the UAVs within 2 m horizontally and 1 m vertically (docs/design.md §18)."""
    data = small_hills()
    data["name"] = "robust-hills"
    data["outposts"] = [dict(o, position_error=12, mast_error=1) for o in data["outposts"]]
    data["terrain"] = dict(data["terrain"], vertical_error=1)
    data["flight"] = dict(data["flight"], navigation_error={"horizontal": 2, "vertical": 1})
    return data


def capped(make, most: int = 40):
    """A variant of a named instance with at most ``most`` candidates (for exact solvers)."""

    def variant() -> dict:
        data = make()
        data["name"] = f"{data['name']}-{most}"
        data["candidates"] = {"max": most}
        return data

    return variant


def small_suite(name: str):
    """An instance of instances/small/ (certified optimum)."""

    def load() -> dict:
        return json.loads((ROOT / "instances" / "small" / f"{name}.json").read_text())

    return load


NAMED = {"demo": demo, "small-hills": small_hills, "cones": cones, "two-shadows": two_shadows,
         "exposed": exposed, "with-starts": with_starts,
         "small-hills-25": capped(small_hills, 25), "with-starts-25": capped(with_starts, 25),
         "cones-25": capped(cones, 25), "two-shadows-25": capped(two_shadows, 25),
         "small-21-cones-starts": small_suite("small-21-undulations"),
         "robust-hills": robust_hills, "robust-hills-25": capped(robust_hills, 25)}


#: Speeds of the hand-made cases: 10 m/s, climb and descent 2 m/s, 10 s per photo.
SPEED = {"cruise": 10, "climb": 2, "descent": 2, "capture": 10}
#: The flight graph's diagonal step on the line's 10 m grid: a (2, 1) move.
KNIGHT = 10 * math.sqrt(5)
#: Take-off climb plus landing descent: the line is flown 5 m above flat ground.
UP_DOWN = 5 / 2 + 5 / 2


def line(fleet: dict, uavs: int = 1) -> dict:
    """Flat ground 300 m × 20 m (3 × 31 nodes, 10 m apart), no outposts, flown 5 m up.

    The candidates are four viewpoints on a line, at x = 0, 100, 200, 300 m (candidates 0–3,
    y = 0); with a 55 m sensor range each sees targets no other sees (the five columns at its
    end of the line are seen only by viewpoint 0 or 3: 15 targets each), so a plan that sees
    everything visits all four.  Legs are flown level: a leg's time is its length / 10 m/s.
    """
    return instance_dict(name="line", terrain={"heights": [[0.0] * 31] * 3, "cell_size": 10},
                         outposts=[], uavs=uavs, candidates={"stride": 10},
                         sensor={"range": 55.0},
                         flight={"clearance": 2, "max_agl": 6, "margin": 1, "levels": 1},
                         fleet=dict(fleet, speed=SPEED))
