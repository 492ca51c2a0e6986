"""The time-optimal duration along the path of a trajectory hrc wrote, by the toppra package.

An independent reference for hrc's blended timing (`hrc plan --trajectory-csv`, tests/tests/plan.rs):
the path is the trajectory's configurations, parametrised by their joint-space arc length and
interpolated by a cubic spline; toppra (TOPP-RA, Pham and Pham 2018) times it under the same
per-joint velocity and acceleration limits, from rest to rest.

    python toppra_duration.py TRAJECTORY.csv PLAN.json

TRAJECTORY.csv has the columns t_s, q_1..q_n, qd_1..qd_n, qdd_1..qdd_n; PLAN.json is
`hrc plan --json`, whose limits {velocity, acceleration} are read. Prints one JSON object:
{"duration_s": ..., "gridpoints": ..., "path_points": ...}.
"""

import json
import sys

import numpy as np
import toppra as ta
import toppra.algorithm as algo
import toppra.constraint as constraint


def main(csv_path: str, plan_path: str) -> None:
    rows = np.loadtxt(csv_path, delimiter=",", skiprows=1, ndmin=2)
    n = (rows.shape[1] - 1) // 3
    q = rows[:, 1 : 1 + n]
    limits = json.load(open(plan_path))["limits"]
    v_max = np.asarray(limits["velocity"], dtype=float)
    a_max = np.asarray(limits["acceleration"], dtype=float)

    # Near rest the 500 Hz samples bunch up; a spline through points 1e-4 rad apart or more
    # keeps the path and stays well conditioned.
    keep = [0]
    for i in range(1, len(q)):
        if np.linalg.norm(q[i] - q[keep[-1]]) >= 1e-4:
            keep.append(i)
    if keep[-1] != len(q) - 1:
        keep[-1] = len(q) - 1
    points = q[keep]
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])

    path = ta.SplineInterpolator(s, points)
    velocity = constraint.JointVelocityConstraint(np.stack([-v_max, v_max], axis=1))
    acceleration = constraint.JointAccelerationConstraint(np.stack([-a_max, a_max], axis=1))
    gridpoints = np.linspace(0.0, s[-1], 4001)
    instance = algo.TOPPRA([velocity, acceleration], path, gridpoints=gridpoints, solver_wrapper="seidel")
    trajectory = instance.compute_trajectory(0.0, 0.0)
    if trajectory is None:
        sys.exit(f"{csv_path}: toppra found no parametrization")
    print(json.dumps({"duration_s": float(trajectory.duration), "gridpoints": len(gridpoints), "path_points": len(points)}))


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    main(sys.argv[1], sys.argv[2])
