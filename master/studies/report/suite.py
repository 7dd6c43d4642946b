"""The runs of the thesis report: every one a shipped scenario with overrides
(:class:`RunSpec`), grouped as the thesis's tables are (:func:`thesis_suite`).
Which scenario each group runs is here, and only here."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Iterable

from master.studies import thesis_tables as thesis


#: the communication step of ``--quick`` (the default is each scenario's, 0.01 s)
QUICK_STEP_S = 0.05

#: the groups of the report, in report order (``--only`` takes these names); ``roots``
#: (Tables 06-10) is computed from the linear model and runs nothing
ROOTS_GROUP = "roots"
GROUPS = (ROOTS_GROUP, "table11", "table12", "table13", "total_decoupling", "initial_pitch", "forced_planes",
          "depth_change", "turn", "turn_depth_change", "out_of_trim")
#: groups that exist in a thesis configuration (``<scenario>_thesis.toml``: actuator lag
#: only) and a ``_limited`` variant (the shipped ``<scenario>.toml``: the physical boat)
CLOSED_LOOP_GROUPS = ("table11", "table12", "table13", "total_decoupling", "depth_change", "turn",
                      "turn_depth_change", "out_of_trim")
#: recorded signals a worker sends back for the checks made here
KEPT_SIGNALS = ("plant.depth_ft", "compensator.ordered_depth_ft", "plant.pitch_deg",
                "compensator.ordered_pitch_deg", "actuators.bow_plane_deg", "actuators.stern_plane_deg",
                "plant.u_fps", "compensator.bow_plane_command_deg", "compensator.stern_plane_command_deg")


@dataclass(frozen=True)
class RunSpec:
    """One run: a shipped scenario and its overrides."""
    key: str                 #: unique, the figure's file stem
    group: str
    scenario: str
    overrides: tuple[tuple[str, Any], ...]
    label: str               #: the row's label in its table
    row: Any = None          #: the thesis table's row (run number or speed), if any
    limited: bool = False    #: the ``_limited`` variant (planes clamped)

    @property
    def closed_loop(self) -> bool:
        return self.group in CLOSED_LOOP_GROUPS

    @property
    def base_key(self) -> str:
        return self.key[:-len("_limited")] if self.limited else self.key


def _tag(x: float) -> str:
    return f"{x:g}".replace(".", "p").replace("-", "m")


def _with_limited(specs: list[RunSpec]) -> list[RunSpec]:
    """Each run in the thesis's configuration (``<scenario>_thesis``, compared with the
    printed tables) and as the physical boat (the shipped ``<scenario>``: planes clamped)."""
    out = []
    for s in specs:
        out.append(RunSpec(s.key, s.group, s.scenario + "_thesis", s.overrides, s.label, s.row))
        out.append(RunSpec(s.key + "_limited", s.group, s.scenario, s.overrides, s.label, s.row, True))
    return out


def thesis_suite(groups: Iterable[str] | None = None) -> list[RunSpec]:
    """The runs of the report, those of ``groups`` (default: all :data:`GROUPS`)."""
    wanted = list(GROUPS) if groups is None else list(groups)
    unknown = [g for g in wanted if g not in GROUPS]
    if unknown:
        raise ValueError(f"unknown group(s) {', '.join(unknown)}; known: {', '.join(GROUPS)}")
    specs: list[RunSpec] = []
    for group in wanted:
        g: list[RunSpec] = []
        if group == "table11":
            for run_no, (k1, k2, *_rest) in thesis.TABLE_11.items():
                g.append(RunSpec(f"table11_run{run_no}", group, "linear_depth_change",
                                 (("compensator.K1", k1), ("compensator.K2", k2)),
                                 f"run {run_no}: K1 = {k1:g}, K2 = {k2:g}", run_no))
        elif group == "table12":
            for kn in thesis.TABLE_12:
                g.append(RunSpec(f"table12_{kn}kn", group, "linear_depth_change",
                                 (("speed_kn", float(kn)),), f"{kn} kn", kn))
        elif group == "table13":
            for kn in thesis.TABLE_13:
                g.append(RunSpec(f"table13_{kn}kn", group, "linear_depth_change",
                                 (("speed_kn", float(kn)), ("depth_change_ft", 100.0)), f"{kn} kn", kn))
        elif group == "total_decoupling":
            for change, kn, limit in ((10, 9, False), (10, 9, True), (100, 9, False), (100, 9, True),
                                      (10, 7, False), (10, 11, False)):
                what = "error-limited" if limit else "unconstrained"
                g.append(RunSpec(f"td_{change}ft_{kn}kn_{what.replace('-', '_')}", group, "total_decoupling",
                                 (("speed_kn", float(kn)), ("depth_change_ft", float(change)),
                                  ("compensator.error_limit_on", limit)),
                                 f"{change} ft, {kn} kn, {what}", (change, kn, limit)))
        elif group == "initial_pitch":
            for pitch in (2.5, 45.0):
                for kn in (3, 5, 7, 9, 11, 13, 15):
                    specs.append(RunSpec(f"initial_pitch_{_tag(pitch)}deg_{kn}kn", group, "initial_pitch",
                                         (("speed_kn", float(kn)), ("initial_pitch_deg", pitch)),
                                         f"{pitch:g} deg, {kn} kn", (pitch, kn)))
        elif group == "forced_planes":
            for plane in ("stern", "bow"):
                for amp in (5.0, 15.0, 35.0):
                    for omega in (0.1, 0.05):
                        for kn in (3, 9, 15):
                            specs.append(RunSpec(
                                f"forced_{plane}_{_tag(amp)}deg_{_tag(omega)}rads_{kn}kn", group, "forced_planes",
                                (("speed_kn", float(kn)), ("plane", plane), ("amplitude_deg", amp),
                                 ("omega_rad_s", omega)),
                                f"{plane} {amp:g} deg sin({omega:g} t), {kn} kn", (plane, amp, omega, kn)))
        elif group == "depth_change":
            for kn in (7, 9, 11, 13, 15):
                g.append(RunSpec(f"depth_change_{kn}kn", group, "depth_change", (("speed_kn", float(kn)),),
                                 f"100 ft, {kn} kn", kn))
        elif group in ("turn", "turn_depth_change"):
            for rudder in (10.0, 20.0, 30.0):
                g.append(RunSpec(f"{group}_rudder{rudder:g}", group, group, (("rudder_deg", rudder),),
                                 f"rudder {rudder:g} deg, 11 kn", rudder))
        elif group == "out_of_trim":
            for weight in (1000.0, -1000.0, 2000.0, -2000.0):
                g.append(RunSpec(f"out_of_trim_weight{_tag(weight)}lb", group, "out_of_trim",
                                 (("weight_error_lb", weight), ("forward_trim_lb", 0.0)),
                                 f"weight {weight:+g} lb", ("weight", weight)))
            for trim in (400.0, -400.0, 800.0, -800.0):
                g.append(RunSpec(f"out_of_trim_trim{_tag(trim)}lb", group, "out_of_trim",
                                 (("weight_error_lb", 0.0), ("forward_trim_lb", trim)),
                                 f"forward trim {trim:+g} lb", ("trim", trim)))
        specs.extend(_with_limited(g))
    return specs
