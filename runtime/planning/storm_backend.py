"""StormPlanner: solve the emitted PRISM model with Storm and read the scheduler back into a plan.

The only module that imports ``stormpy``. Storm runs in-process and cannot be interrupted; callers that need a
time bound (the benchmark) run it in a subprocess they can kill.
"""

from __future__ import annotations

import math
import tempfile
from dataclasses import replace
from pathlib import Path
from typing import Any

from arcus.runtime.errors import InputError
from arcus.runtime.planning.native import unreachable_reason
from arcus.runtime.planning.plan import Action, Charge, Move, Plan, Reconfigure, elapsed_s, evaluate, infeasible
from arcus.runtime.planning.prism import PROPERTY, emit_prism
from arcus.runtime.planning.problem import PlanningProblem
from arcus.runtime.planning.tables import Tables
from arcus.runtime.ports import Clock

__all__ = ["plan_storm"]


def plan_storm(problem: PlanningProblem, *, precision: float = 1e-9, clock: Clock | None = None) -> Plan:
    """Return Storm's optimal plan for ``problem`` on its battery quantum, or ``infeasible``.

    Args:
        problem: a problem with a battery quantum > 0.
        precision: the relative precision asked of Storm's sound value iteration.
        clock: measures ``planning_time_s`` and the build and check times; without one they are not measured (0).

    Raises:
        InputError: when the problem has no battery quantum.
    """
    import stormpy
    import stormpy.environments

    started = 0.0 if clock is None else clock.monotonic_s()
    if problem.quantum <= 0:
        raise InputError("problem", "quantum", "the Storm backend needs a battery quantum > 0 mWh")
    model = emit_prism(problem)
    tables = model.tables
    reason = unreachable_reason(problem, tables)
    if reason:
        return replace(infeasible(reason, "storm"), planning_time_s=elapsed_s(clock, started))
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "plan.prism"
        path.write_text(model.text)
        program = stormpy.parse_prism_program(str(path))
    props = stormpy.parse_properties(PROPERTY, program)
    options = stormpy.BuilderOptions(props)
    options.set_build_state_valuations()
    options.set_build_choice_labels()
    built = 0.0 if clock is None else clock.monotonic_s()
    mdp = stormpy.build_model(program, options=options)
    build_s = elapsed_s(clock, built)
    env = stormpy.environments.sound()
    env.solver().min_max().precision = stormpy.Rational(precision)
    checked = 0.0 if clock is None else clock.monotonic_s()
    result = stormpy.model_checking(mdp, props[0], only_initial_states=False, extract_scheduler=True, environment=env)
    check_s = elapsed_s(clock, checked)
    init = mdp.initial_states[0]
    value = float(result.get_value(init))
    stats: dict[str, float] = {
        "states": mdp.nr_states,
        "transitions": mdp.nr_transitions,
        "choices": mdp.nr_choices,
        "build_s": build_s,
        "check_s": check_s,
        "storm_value": value,
    }
    if not math.isfinite(value):
        plan = infeasible(
            f"Storm: no scheduler reaches the goal keeping the battery at or above the floor "
            f"{problem.floor:g} mWh (on a {model.unit:g} mWh grid)",
            "storm",
        )
        return replace(plan, planning_time_s=elapsed_s(clock, started), stats=stats)
    plan = evaluate(problem, _scheduled_actions(mdp, result, tables, model.unit), "storm")
    return replace(plan, optimal=plan.status == "ok", planning_time_s=elapsed_s(clock, started), stats=stats)


def _scheduled_actions(mdp: Any, result: Any, tables: Tables, unit: float) -> list[Action]:
    """Follow Storm's scheduler from the initial state to the goal and return its choices as actions (charges in a
    row merged into one, to the last level; ``unit`` mWh per battery level)."""
    scheduler = result.get_scheduler()
    valuations = mdp.state_valuations
    variables = {v.name: v for v in valuations.get_all_variables()}
    labels = mdp.choice_labeling

    def value_of(state: int, name: str) -> int:
        return int(valuations.get_value(state, variables[name]))

    actions: list[Action] = []
    state = mdp.initial_states[0]
    n_targets = len(tables.targets)
    for _ in range(mdp.nr_states + 1):
        if value_of(state, "t") == n_targets:
            break
        choice = scheduler.get_choice(state).get_deterministic_choice()
        row = mdp.get_choice_index(state, choice)
        (label,) = labels.get_labels_of_choice(row)
        (entry,) = list(mdp.transition_matrix.get_row(row))
        nxt = entry.column
        if label == "reconf":
            actions.append(Reconfigure(value_of(nxt, "c")))
        elif label == "charge":
            until = value_of(nxt, "b") * unit
            if actions and isinstance(actions[-1], Charge):
                actions[-1] = Charge(until)
            else:
                actions.append(Charge(until))
        else:
            _, a, b = label.split("_")
            actions.append(Move(tables.nodes[int(a)], tables.nodes[int(b)]))
        state = nxt
    return actions
