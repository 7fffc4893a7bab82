"""Collisions checked on every logged sample of a run: reported (``warn``), ending it (``stop``)
or reported while the plant resolves them (``resolve``).

The plant calls ``sample(k, t, q, v)`` after logging sample k (``armlaws.sim.loop``). Every
``stride``-th sample is checked against the pairs of a ``CollisionModel``. ``warn`` records the
first contact of the run (time, the two links, the penetration depth) and the first contact of
every other pair; the trajectory goes on contact-free (contact forces are not modelled).
``stop`` records the same and ends the run at the first contact by raising ``RunStopped``.
``resolve`` records as ``warn`` does (the first touches), while the plant's contact step
(``armlaws.sim.contact``) keeps the arm on the table's top and out of itself with contact forces.
"""

from __future__ import annotations

from armlaws.core.errors import ConfigError, RunStopped

MODES = ("stop", "warn", "resolve", "off")
RECORDING = ("stop", "warn", "resolve")  # the modes with a monitor


class CollisionMonitor:
    """First contacts of a run (module docstring).

    Parameters
    ----------
    collisions : armlaws.sim.model.collision.CollisionModel
    mode : {"stop", "warn", "resolve"}
    stride : int
        [samples] check every stride-th logged sample (1: at the control period).
    """

    def __init__(self, collisions, mode: str = "warn", stride: int = 1):
        if mode not in RECORDING:
            raise ConfigError(f"collisions={mode!r}; expected one of {', '.join(RECORDING)} (off: no monitor)")
        self.collisions = collisions
        self.mode = mode
        self.stride = int(stride)
        self.checks = 0
        self.contact = None  # under resolve: the plant's ArmContact (armlaws.sim.contact.arm_contact)
        self.reset()

    def reset(self) -> None:
        self.first = {}  # pair index -> (time [s], depth [m])
        self.order = []  # pair indices in the order of their first contact
        self.checks = 0
        self.collisions.activate_all()

    def sample(self, k: int, t: float, q, v) -> None:
        if k % self.stride:
            return
        self.checks += 1
        hit = self.collisions.touching(q)
        if not hit:
            return
        for i in hit:
            self.first[i] = (float(t), self.collisions.depth(i))
            self.order.append(i)
            # only first contacts are recorded: a pair that touched is not checked again, so
            # the checks stay at the contact-free cost while links rest against each other
            self.collisions.deactivate(i)
        if self.mode == "stop":
            raise RunStopped(float(t), self.first_event_line(with_time=False))

    def first_contact(self):
        """``(time [s], (link_a, link_b), depth [m])`` of the run's first contact, or None; among
        pairs first touching at the same sample, the deepest."""
        if not self.order:
            return None
        t0 = self.first[self.order[0]][0]
        same = [i for i in self.order if self.first[i][0] == t0]
        i = max(same, key=lambda j: self.first[j][1])
        return t0, self.collisions.pairs[i], self.first[i][1]

    def summary(self) -> dict:
        """JSON-ready: mode, the first contact, every pair's first contact, and the pairs checked."""
        first = self.first_contact()
        return {
            "mode": self.mode, "stride_samples": self.stride, "checks": self.checks,
            "first_contact": None if first is None else {"time_s": first[0], "links": list(first[1]),
                                                         "depth_m": first[2]},
            "contacts": [{"links": list(self.collisions.pairs[i]), "first_time_s": self.first[i][0],
                          "depth_m": self.first[i][1]} for i in self.order],
            **self.collisions.describe(),
            **({} if self.contact is None else {"resolved": self.contact.summary()}),
        }

    def first_event_line(self, with_time: bool = True) -> str | None:
        """One line on the first contact, for stderr; None if there was none."""
        first = self.first_contact()
        if first is None:
            return None
        t, (a, b), depth = first
        when = f" at t={t:.3f} s" if with_time else ""
        more = len(self.order) - 1
        tail = f"; {more} more pair{'s' if more != 1 else ''} later" if more and with_time else ""
        return f"first contact{when}: {a} and {b} (depth {depth * 1e3:.1f} mm){tail}"
