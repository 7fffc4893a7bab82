"""The paper's experiment on the physical arm: Table III's step with joint stops, collisions and motors.

The paper's Simulink plant has no joint stops, no contacts and ideal torque sources. This study
runs Table III's step (1 rad on every joint, the paper's MPC for 8 s and H-infinity for 15 s)
on the ED7220C with each part of the physical arm alone and all together:

- ``stops``: the URDF position limits as hard stops (``joint_limits = "enforce"``);
- ``collisions``: self- and table contacts checked at every sample (``collisions = "warn"``:
  reported; the trajectory after a contact is the contact-free one, as no contact forces are
  modelled);
- ``torque``: each joint's torque clipped at its URDF effort limit (``saturation = true``, the
  default physical plant's torque limit where no motors are modelled);
- ``motors``: the parameter file's geared DC motors (``actuators = "robot"``), eq. (10) aware
  of their armature (their envelope replaces the effort-limit clip);
- ``all``: stops, collisions and motors together.

For each run: Table III's four figures per joint where they exist, and the first event (a joint
at its stop, a contact, a torque at its effort limit, a motor at its envelope): which, when, where. Then the step is
*feasible on the ED7220C as modelled* when the ``all`` run has no event at all; if the paper's
step is not, ``largest_step`` searches (bisection) the largest step on all joints at once that is,
and reports the event that limits it.
"""

from __future__ import annotations

from dataclasses import dataclass

from armlaws.lab.experiment import Experiment, run
from armlaws.lab.studies.paper import DEFINITIONS
from armlaws.sim.perturbations import PlantSettings

LAWS = {"mpc": 8.0, "hinf": 15.0}  # [s] simulated, as Table III's runs
STEP = 1.0  # [rad] the paper's step, on every joint
# name -> (plant settings, Experiment fields)
CONFIGS = {
    "paper": (PlantSettings.idealized(), {}),
    "stops": (PlantSettings.idealized(joint_limits="enforce"), {}),
    "collisions": (PlantSettings.idealized(collisions="warn"), {}),
    "torque": (PlantSettings.idealized(saturation=True), {}),
    "motors": (PlantSettings.idealized(), {"actuators": "robot", "armature_in_controller": True}),
    "all": (PlantSettings(joint_limits="enforce", collisions="warn"),
            {"actuators": "robot", "armature_in_controller": True}),
}
SEARCH_ITERATIONS = 7  # [1] bisection steps: the largest feasible step to 1 / 128 rad (0.45 deg)
FIGURES = tuple(DEFINITIONS)  # rise, peak, settling, overshoot (Table III's reading)


@dataclass(frozen=True)
class Event:
    """The first thing the physical arm did that the paper's plant does not."""

    kind: str  # "stop", "contact", "torque" or "motor"
    time: float  # [s]
    where: str  # the joint, or the two links

    def text(self) -> str:
        what = {"stop": "joint at its stop", "contact": "contact", "torque": "torque at its effort limit",
                "motor": "motor at its torque envelope"}[self.kind]
        return f"{what}: {self.where} at t = {self.time:.3f} s"


def first_event(metrics: dict) -> Event | None:
    """The earliest of the first joint-stop event, the first contact, the first torque at its
    effort limit and the first motor limit."""
    events = []
    stops = (metrics.get("joint_limits") or {}).get("first_event")
    if stops:
        events.append(Event("stop", stops["time_s"], f"{stops['joint']} ({stops['side']} limit)"))
    contact = (metrics.get("collisions") or {}).get("first_contact")
    if contact:
        events.append(Event("contact", contact["time_s"], " and ".join(contact["links"])))
    motor = (metrics.get("actuators") or {}).get("first_event")
    if motor:
        events.append(Event("motor", motor["time_s"], motor["joint"]))
    torque = (metrics.get("torque_limits") or {}).get("first_event")
    if torque:
        events.append(Event("torque", torque["time_s"], torque["joint"]))
    return min(events, key=lambda e: e.time) if events else None


def experiment(law: str, config: str, amplitude: float = STEP) -> Experiment:
    plant, fields = CONFIGS[config]
    return Experiment(law=law, reference="step", amplitude=amplitude, duration=LAWS[law], plant=plant, **fields)


def rows_of(law: str, config: str, result) -> list:
    """One row per joint: Table III's figures and the run's first event."""
    event = first_event(result.metrics)
    out = []
    for joint, m in result.metrics["joints"].items():
        row = {"law": law, "config": config, "joint": joint}
        row.update({key: m[DEFINITIONS[key]] for key in FIGURES})
        row["first_event"] = None if event is None else event.text()
        out.append(row)
    return out


def feasible(law: str, amplitude: float, cache: dict | None = None) -> tuple:
    """(whether the step runs with no event on the whole physical arm, the first event); ``cache``:
    ``armlaws.lab.experiment.run``'s."""
    event = first_event(run(experiment(law, "all", amplitude), cache=cache).metrics)
    return event is None, event


def largest_step(law: str, hi: float = STEP, iterations: int = SEARCH_ITERATIONS, cache: dict | None = None,
                 at_hi: tuple | None = None) -> dict:
    """The largest step [rad] on all joints at once with no event, by bisection on (0, hi]
    (``cache``: ``armlaws.lab.experiment.run``'s, shared by its runs; ``at_hi``: ``feasible(law,
    hi)`` when a run of that step has been made already).

    Returns ``{"feasible_rad", "infeasible_rad", "limiting_event"}``: the last feasible and the
    first infeasible amplitude found, and the event at the infeasible one.
    """
    ok, event = feasible(law, hi, cache) if at_hi is None else at_hi
    if ok:
        return {"feasible_rad": hi, "infeasible_rad": None, "limiting_event": None}
    lo, bad, limit = 0.0, hi, event
    for _ in range(iterations):
        mid = 0.5 * (lo + bad)
        ok, event = feasible(law, mid, cache)
        if ok:
            lo = mid
        else:
            bad, limit = mid, event
    return {"feasible_rad": lo, "infeasible_rad": bad, "limiting_event": limit.text()}


def study(cache: dict | None = None) -> dict:
    """Every law under every configuration, and the largest feasible step per law; ``cache``
    (``armlaws.lab.experiment.run``'s) is shared by the runs (default: a new one).

    Returns ``{"rows": [...], "events": {(law, config): Event or None}, "results": {...},
    "search": {law: largest_step(law)}, "paper_step_feasible": {law: bool}}``.
    """
    cache = {} if cache is None else cache
    rows, events, results = [], {}, {}
    for law in LAWS:
        for config in CONFIGS:
            result = run(experiment(law, config), cache=cache)
            results[(law, config)] = result
            rows += rows_of(law, config, result)
            events[(law, config)] = first_event(result.metrics)
    # the search starts at the paper's step, whose run on the whole arm ("all") was just made
    search = {law: largest_step(law, cache=cache, at_hi=(events[(law, "all")] is None, events[(law, "all")]))
              for law in LAWS}
    return {"rows": rows, "events": events, "results": results, "search": search,
            "paper_step_feasible": {law: events[(law, "all")] is None for law in LAWS}}
