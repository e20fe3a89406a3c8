"""What ``mavplan fly`` flies: a scenario (planned here), or an existing mission file with
``--threats-from FILE`` (flown as it is, replanned as ``mavplan improve`` would re-plan it:
:mod:`mavplan.replan.mission_plan`; ``docs/existing-missions.md``)."""

from __future__ import annotations

from pathlib import Path

from ..errors import InputError


def load_flight(args):
    """(scenario, mission_plan): mission_plan is None for a scenario file."""
    from ..missionfiles import SUFFIXES

    path = Path(args.scenario)
    if path.suffix.lower() not in SUFFIXES:
        from ..planning.scenario import load_scenario

        if args.threats_from is not None:
            raise InputError("--threats-from", args.threats_from, "is for a mission file; a scenario has its threats")
        return load_scenario(path), None
    if args.threats_from is None:
        raise InputError("--threats-from", None, f"is required to fly a mission file ({path.name})")
    from dataclasses import replace

    import numpy as np

    from ..missionfiles import read_mission_file
    from ..replan.improve import positions_km
    from ..replan.mission_plan import ExistingPlan
    from ..replan.score import area_for, scenario_for
    from .threats_from import load_threats, mission_origin

    mf = read_mission_file(path)
    ts = load_threats(args, mission_origin(mf.mission))
    plan = ExistingPlan(mf.mission, ts.origin)
    pos = positions_km(mf.mission, ts.origin)
    start = pos.get(0, plan.start_goal_km()[0])  # the vehicle starts at home
    goal = plan.start_goal_km()[1]
    sc = scenario_for(ts, start, goal, name=path.stem, speed_m_s=mf.cruise_speed_m_s)
    sc = replace(sc, area=area_for(ts, np.array(list(pos.values()))))
    return sc, plan
