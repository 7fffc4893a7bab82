"""The spec of a parameter sweep: a base experiment and its axes, and the points they make.

A spec (TOML) names a base experiment and the axes::

    experiment = "exp.toml"     # optional: an experiment file (armlaws.lab.experiment_file) as the base
    [base]                      # Experiment fields, as in an experiment file, on top
    law = "mpc"
    reference = "step"
    duration = 4.0
    [base.law_params]
    n_c = 20

    [grid]                      # every combination of these values
    "law_params.n_p" = [50, 100, 150]
    "law_params.r_w" = [0.1, 0.631, 2.0]

    [random]                    # draws, each combined with every grid point
    draws = 5
    seed = 0
    "plant.payload" = { uniform = [0.0, 1.0] }        # [kg]
    "plant.seed" = { integers = [0, 1000] }

A key is a dotted path into the experiment: a field (``law``, ``amplitude``,
``robot``, ...), ``law_params.NAME``, or a field of a nested settings class
(``loop.physics_dt``, ``plant.link_mass_scale``). Distributions:
``uniform = [low, high]``, ``loguniform = [low, high]``, ``normal = [mean,
std]``, ``integers = [low, high)`` and ``choice = [values]``. Draw ``d`` uses
the generator ``default_rng([seed, d])``, so a point's values depend on its
draw only, never on the executor or on the order points finish.
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from armlaws.core.caps import ENVIRONMENT, limit
from armlaws.core.errors import ConfigError
from armlaws.core.fields import Integer, Number, check_keys, require
from armlaws.core.io.input_file import check_name
from armlaws.core.io.toml_file import read_toml
from armlaws.ctrl.laws import LAWS, parameters
from armlaws.lab.experiment import Experiment
from armlaws.lab.experiment_file import experiment_from_dict, merge, read
from armlaws.sim.perturbations.settings import field_names_for
from armlaws.sim.plant_choice import PRESET_KEY

DISTRIBUTIONS = ("uniform", "loguniform", "normal", "integers", "choice")
SPEC_KEYS = ("name", "base", "grid", "random")  # and experiment = FILE in a spec file
TABLE_CONTENT = {"base": "experiment keys", "grid": "KEY = [values]",
                 "random": "draws = N and KEY = { distribution = [...] }"}


@dataclass(frozen=True)
class Point:
    """One experiment of a sweep."""

    index: int  # [1] position in the spec's enumeration (grid-major, then draw)
    params: dict  # axis key -> value (JSON-serialisable)
    base: dict  # the spec's [base] table

    @property
    def key(self) -> str:
        """Hash of base and params: a record is reused on resume only if it matches."""
        text = json.dumps([self.base, self.params], sort_keys=True, default=str)
        return hashlib.sha256(text.encode()).hexdigest()[:16]


@dataclass(frozen=True)
class Spec:
    """A parsed sweep spec."""

    base: dict  # Experiment fields (nested tables for law_params, loop, plant)
    grid: dict  # key -> list of values
    random: dict  # key -> {distribution: args}
    draws: int = 1  # [1] random draws per grid point (1 without [random])
    seed: int = 0  # [1] seed of the draws
    name: str = "sweep"

    @property
    def axes(self) -> list:
        return list(self.grid) + [k for k in self.random if k not in self.grid]

    def points(self) -> list:
        """Every point, grid-major then draw."""
        size = self.draws
        for values in self.grid.values():
            size *= len(values)
        cap = limit("max_sweep_points")
        if size > cap:  # refused before enumerating
            raise ConfigError(f"sweep {self.name!r} has {size:,} points; the limit is {cap:,} "
                              f"({ENVIRONMENT['max_sweep_points']} raises it)")
        keys = list(self.grid)
        combos = list(itertools.product(*(self.grid[k] for k in keys))) if keys else [()]
        draws = [self._draw(d) for d in range(self.draws)]
        out = []
        for combo in combos:
            for drawn in draws:
                out.append(Point(len(out), {**dict(zip(keys, combo, strict=True)), **drawn}, self.base))
        return out

    def _draw(self, d: int) -> dict:
        rng = np.random.default_rng([self.seed, d])
        return {key: _sample(rng, key, dist) for key, dist in self.random.items()}


def _sample(rng, key, dist):
    (kind, args), = dist.items()
    if kind == "uniform":
        return float(rng.uniform(*args))
    if kind == "loguniform":
        return float(np.exp(rng.uniform(np.log(args[0]), np.log(args[1]))))
    if kind == "normal":
        return float(rng.normal(*args))
    if kind == "integers":
        return int(rng.integers(*args))
    return args[int(rng.integers(len(args)))]  # choice


def load_spec(path) -> Spec:
    """Read and check a spec file (TOML); ConfigError naming the bad key.

    ``experiment = "FILE.toml"`` (relative to the spec) starts the base from an
    experiment file (``armlaws simulate --config``); ``[base]`` goes on top.
    """
    path = Path(path)
    check_name(path, "sweep spec")
    if not os.path.lexists(path):  # a folder, a FIFO, /dev/zero: read_toml names what it is
        raise ConfigError(f"sweep spec {str(path)!r}: file not found")
    data = read_toml(path, "sweep spec")
    if "experiment" in data:
        file = Path(os.path.abspath(path.parent / str(data.pop("experiment"))))  # read_toml checks it
        data["base"] = merge(read(file), data.get("base", {}))
    return parse_spec(data, where=str(path))


def parse_spec(data: dict, where: str = "spec") -> Spec:
    """Check a spec given as a dict (the TOML's tables)."""
    check_keys(data, SPEC_KEYS, "", where)
    for table in ("base", "grid", "random"):
        if not isinstance(data.get(table, {}), dict):
            raise ConfigError(f"{where}: {table} = {data[table]!r} must be a table ([{table}] "
                              f"with {TABLE_CONTENT[table]})")
    base = dict(data.get("base", {}))
    for key in _flatten(base):
        check_key(key, where, "[base]")
    grid = dict(data.get("grid", {}))
    for key, values in grid.items():
        check_key(key, where, "[grid]")
        if not isinstance(values, list) or not values:
            raise ConfigError(f"{where}: [grid] {key!r} must be a non-empty list of values")
    random = dict(data.get("random", {}))
    both = [k for k in random if k in grid]
    if both:
        # Spec.points would let the draw overwrite the grid value: the grid axis would vanish.
        raise ConfigError(f"{where}: {both[0]!r} is an axis of both [grid] and [random]; "
                          "a point takes one value per key: keep it in one table")
    draws = random.pop("draws", 1 if not random else None)
    seed = random.pop("seed", 0)
    if random and draws is None:
        raise ConfigError(f"{where}: [random] needs draws = N (draws per grid point)")
    try:
        draws = require("draws", draws, Integer(lo=1))
        seed = require("seed", seed, Integer(lo=0))
    except ConfigError as exc:
        raise ConfigError(f"{where}: [random] {exc}") from None
    for key, dist in random.items():
        check_key(key, where, "[random]")
        _check_distribution(key, dist, where)
    return Spec(base, grid, random, draws, seed, str(data.get("name", "sweep")))


# What each distribution's two numbers must be (choice takes any non-empty list).
_ARGUMENTS = {
    "uniform": ("low", Number(), "high", Number()),
    "loguniform": ("low", Number(lo=0.0, lo_open=True), "high", Number(lo=0.0, lo_open=True)),
    "normal": ("mean", Number(), "std", Number(lo=0.0)),
    "integers": ("low", Integer(), "high", Integer()),
}


def _check_distribution(key, dist, where):
    if not isinstance(dist, dict) or len(dist) != 1 or next(iter(dist)) not in DISTRIBUTIONS:
        raise ConfigError(f"{where}: [random] {key!r} = {dist!r} must be one of "
                          + ", ".join(f"{{ {d} = [...] }}" for d in DISTRIBUTIONS))
    (kind, args), = dist.items()
    if not isinstance(args, list) or (kind != "choice" and len(args) != 2) or not args:
        raise ConfigError(f"{where}: [random] {key!r}: {kind} takes "
                          + ("a non-empty list" if kind == "choice" else "[a, b]"))
    if kind == "choice":
        return
    first, first_check, second, second_check = _ARGUMENTS[kind]
    try:
        a, b = require(first, args[0], first_check), require(second, args[1], second_check)
    except ConfigError as exc:
        raise ConfigError(f"{where}: [random] {key!r}: {kind} = {args!r}: {exc}") from None
    if kind != "normal" and not a < b:
        raise ConfigError(f"{where}: [random] {key!r}: {kind} needs low < high, got {args}")
    if kind == "integers" and not (-2**63 <= a and b <= 2**63):
        raise ConfigError(f"{where}: [random] {key!r}: integers = {args!r} must fit in 64 bits")
    if kind == "uniform" and not np.isfinite(b - a):
        raise ConfigError(f"{where}: [random] {key!r}: uniform = {args!r}: high - low overflows a float")


def _flatten(table: dict) -> dict:
    """{"law_params": {"n_p": 1}} -> {"law_params.n_p": 1}, one level, for the nested
    fields of ``_nested_fields``; other values (lists, tables) stay as they are."""
    nested = _nested_fields()
    out = {}
    for k, v in table.items():
        if isinstance(v, dict) and k in nested:
            out.update({f"{k}.{kk}": vv for kk, vv in v.items()})
        else:
            out[k] = v
    return out


def _nested_fields() -> dict:
    """Experiment fields holding a table: name -> settings dataclass (None: a free dict)."""
    out = {}
    for f in dataclasses.fields(Experiment):
        default = f.default_factory() if f.default_factory is not dataclasses.MISSING else f.default
        if isinstance(default, dict):
            out[f.name] = None
        elif dataclasses.is_dataclass(default):
            out[f.name] = type(default)
    return out


def check_key(key: str, where: str = "spec", table: str = "") -> None:
    """ConfigError unless ``key`` names an Experiment field (dotted for nested settings)."""
    fields = [f.name for f in dataclasses.fields(Experiment)]
    nested = _nested_fields()
    head, _, rest = key.partition(".")
    if head not in fields:
        raise ConfigError(f"{where}: {table} key {key!r}: {head!r} is not an experiment field; "
                          f"expected one of {', '.join(fields)}")
    if rest and head not in nested:
        raise ConfigError(f"{where}: {table} key {key!r}: {head!r} has no sub-keys")
    settings = nested.get(head)
    if rest and settings is not None:
        names = [f.name for f in dataclasses.fields(settings)]
        if head == "plant":  # plant.preset names the plant (armlaws.sim.plant_choice); a plug-in's key, the plug-in
            names = [PRESET_KEY, *field_names_for([rest])]
        if rest not in names:
            raise ConfigError(f"{where}: {table} key {key!r}: {settings.__name__} has no field "
                              f"{rest!r}; expected one of {', '.join(names)}")


def check_points(points, where: str = "spec") -> None:
    """ConfigError, before any point runs, for a key a point's experiment would refuse that
    ``parse_spec`` cannot check alone: its ``law_params`` keys against the settings of the
    point's own law (the law may be an axis), with "did you mean". A point naming an unknown law
    is left to fail as a point (its record names the laws)."""
    seen = set()
    for point in points:
        data = merge(point.base, _override(point))
        law, params = data.get("law", "pd"), data.get("law_params", {})
        if not isinstance(law, str) or law not in LAWS or not isinstance(params, dict):
            continue
        signature = (law, tuple(sorted(params)))
        if signature not in seen:
            seen.add(signature)
            check_keys(params, parameters(law), "law_params", f"{where}: point {point.index} (law {law!r})")


def _override(point: Point) -> dict:
    """A point's values as nested tables: ``{"law_params.n_p": 50}`` -> ``{"law_params": {"n_p": 50}}``."""
    override = {}
    for key, value in point.params.items():
        head, _, rest = key.partition(".")
        if rest:
            override.setdefault(head, {})[rest] = value
        else:
            override[head] = value
    return override


def experiment_of(point: Point):
    """The ``Experiment`` of a point: the point's values over the base, built as an
    experiment file is (``armlaws.lab.experiment_file.experiment_from_dict``)."""
    return experiment_from_dict(merge(point.base, _override(point)), source=f"sweep point {point.index}")
