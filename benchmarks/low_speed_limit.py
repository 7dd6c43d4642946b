"""How fast can the boat make 100 ft at 3 kn with its planes on the schedule?  A search
over bang-bang depth changes on the non-linear plant (issue 16 item 2):

    python benchmarks/low_speed_limit.py [--speed-kn 3] [--change-ft 100]

The bow plane is commanded to the full schedule (0.015 rad/ft x LIM(u), 34.4 deg at
3 kn) to dive and reversed to the full schedule once the depth reaches a switching
depth; the stern plane holds the pitch at a bow-up target (pitch + is bow up; a bow-up
pitch adds depth rate at this speed) by a PD law, clamped at the schedule too; the
actuators are the shipped, physical ones (lag, schedule, command limit, slew limit:
subpilot.actuator.PHYSICAL_ACTUATOR).  For each pitch target and switching
depth it prints the time to reach the ordered depth, the overshoot and the largest
pitch.  Not a proof over every strategy: the fastest of this family that keeps the
overshoot within 5 ft and the pitch within 2 deg.
"""
from __future__ import annotations

import argparse

from subpilot.actuator import PHYSICAL_ACTUATOR, PlaneActuators
from subpilot.plant import SixDofPlant


def bang_bang(speed_kn: float, change_ft: float, pitch_target_deg: float, switch_ft: float,
              step_s: float = 0.05, stop_s: float = 500.0) -> tuple[float | None, float, float]:
    """(time to reach the change s or None, overshoot ft, largest |pitch| deg)."""
    plant, act = SixDofPlant(command_speed_kn=speed_kn), PlaneActuators(**PHYSICAL_ACTUATOR)
    plant.initialize(0.0, [0.0, 0.0, 0.0])
    y = dict(zip(SixDofPlant.OUTPUTS, plant.outputs(0.0, [0.0, 0.0, 0.0])))
    act.initialize(0.0, [0.0, 0.0, 0.0, y["u_fps"]])
    t, reached, deepest, pitch, switched = 0.0, None, 0.0, 0.0, False
    while t < stop_s:
        limit = act.channels[1].angle_limit_deg(t, y["u_fps"])
        switched = switched or y["depth_ft"] >= switch_ft
        bow = limit if switched else -limit
        stern = max(-limit, min(limit, 40.0 * (y["pitch_deg"] - pitch_target_deg) + 120.0 * y["q_deg_s"]))
        commands = [stern, bow, 0.0, y["u_fps"]]
        planes = act.outputs(t, commands)
        plant.advance(t, step_s, planes)
        act.advance(t, step_s, commands)
        t += step_s
        y = dict(zip(SixDofPlant.OUTPUTS, plant.outputs(t, planes)))
        pitch, deepest = max(pitch, abs(y["pitch_deg"])), max(deepest, y["depth_ft"])
        if reached is None and y["depth_ft"] >= change_ft:
            reached = t
        if switched and y["z_dot_fps"] < 0.0:
            break
    return reached, max(0.0, deepest - change_ft), pitch


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--speed-kn", type=float, default=3.0)
    p.add_argument("--change-ft", type=float, default=100.0)
    a = p.parse_args(argv)
    best = None
    for target in (1.0, 1.5, 1.7):
        for switch in range(int(0.76 * a.change_ft), int(0.9 * a.change_ft) + 1, 2):
            reached, over, pitch = bang_bang(a.speed_kn, a.change_ft, target, float(switch))
            ok = reached is not None and over <= 5.0 and pitch < 2.0
            print(f"pitch target {target:3.1f} deg, switch at {switch:3d} ft: reached "
                  f"{'never' if reached is None else f'{reached:6.1f} s'}, overshoot {over:5.2f} ft, "
                  f"pitch {pitch:4.2f} deg{'' if ok else '  (outside the specifications)'}")
            if ok and (best is None or reached < best[0]):
                best = (reached, target, switch)
    if best:
        print(f"fastest within 5 ft overshoot and 2 deg pitch: {best[0]:.1f} s "
              f"(pitch target {best[1]:g} deg, switch at {best[2]} ft)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
