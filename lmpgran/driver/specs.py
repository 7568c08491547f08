"""Sweep specs: a TOML file (or a shipped preset) → a validated :class:`SweepSpec` → StatePoints.

A spec is a base StatePoint plus a grid::

    name = "quickstart"
    [base]
    n_particles = 100
    [grid]
    gamma = [1.2, 1.5, 2.0]

Every combination of the grid's values (outer product, in the order written) is one
StatePoint.  A ``[zip]`` table holds lists of one length that change together (row i of
each, like Python's ``zip``), crossed with the grid: for parameters that are not
independent, such as the damping that keeps the restitution fixed as the stiffness
changes.  A top-level ``replicas = K`` runs every point K times.  The whole spec is
validated — every StatePoint made — before any run starts.
"""

from __future__ import annotations

import dataclasses
import itertools
import re
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

from lmpgran import engines
from lmpgran.model.params import ParameterError, StatePoint
from lmpgran.model.validation import is_integer

BUILTIN = "quickstart"
#: A sweep's name names its folder under the root: nothing that could climb out of it.
_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,99}")
_SPEC_KEYS = {"name", "base", "grid", "zip", "replicas", "dump_every"}


@dataclass(frozen=True)
class SweepSpec:
    """A named base StatePoint and a grid of values.

    Attributes
    ----------
    name : str
        Sweep name; results go to ``<root>/<name>/``.
    base : dict
        Parameters shared by every point.
    grid : dict of str → list
        Values per swept parameter; every combination is a point.
    zipped : dict of str → list
        Lists of one length varied together (the spec's ``[zip]`` table): row i of every
        list is one set of values, crossed with the grid (the innermost loop).
    replicas : int
        Independent realizations of every point (the spec's top-level ``replicas``, default 1):
        replica indices 0 … replicas − 1, each its own run (see ``StatePoint.replica``).
    dump_every : int or None
        Steps between the frames of the dump every run writes (the spec's top-level ``dump_every``);
        None: no dump.  Not part of the run ids: a point that finished without a dump is reused as it is.
    """

    name: str
    base: dict = field(default_factory=dict)
    grid: dict = field(default_factory=dict)
    zipped: dict = field(default_factory=dict)
    replicas: int = 1
    dump_every: int | None = None

    def statepoints(self):
        """All StatePoints of the grid times the zipped rows times the replicas (validated), in grid order.

        The replicas of one point are consecutive.
        """
        keys = list(self.grid)
        rows = [dict(zip(self.zipped, row)) for row in zip(*self.zipped.values())] or [{}]
        points = []
        for combo in itertools.product(*(self.grid[k] for k in keys)):
            for row in rows:
                values = {**self.base, **dict(zip(keys, combo)), **row}
                point = StatePoint.from_dict(values)
                points.append(point)
                points.extend(point.replace(replica=point.replica + r) for r in range(1, self.replicas))
        for point in points:
            engines.check(point)  # what the point's engine needs of it
        return points

    def with_replicas(self, replicas):
        """The same spec with ``replicas`` realizations per point (validated)."""
        check_replicas(replicas, "--replicas")
        return dataclasses.replace(self, replicas=replicas)


def check_replicas(value, key="replicas") -> None:
    """Refuse a replica count that is not an integer ≥ 1, naming ``key``."""
    if not is_integer(value) or value < 1:
        raise ParameterError(key, value, "must be an integer ≥ 1 (independent runs per state point)")


def parse_spec(data, source="spec"):
    """Validate a parsed TOML mapping and make a SweepSpec.

    Raises
    ------
    ParameterError
        Naming the offending key: unknown top-level key, missing name, a grid entry
        that is not a non-empty list, or any StatePoint parameter error.
    """
    unknown = sorted(set(data) - _SPEC_KEYS)
    if unknown:
        raise ParameterError(unknown[0], data[unknown[0]],
                             f"unknown key in {source}; allowed: name, base, grid, zip, replicas, dump_every")
    name = data.get("name")
    if not isinstance(name, str) or not _NAME.fullmatch(name):
        raise ParameterError("name", name, f"{source} needs a sweep name: letters, digits, '_', '-', '.', "
                                           "not starting with '.' (it names the sweep's folder)")
    base, grid, zipped = data.get("base", {}), data.get("grid", {}), data.get("zip", {})
    if not isinstance(base, dict):
        raise ParameterError("base", base, "must be a table of parameters")
    if not isinstance(grid, dict):
        raise ParameterError("grid", grid, "must be a table of lists")
    if not isinstance(zipped, dict):
        raise ParameterError("zip", zipped, "must be a table of lists of one length")
    for table, entries in (("grid", grid), ("zip", zipped)):
        for key, values in entries.items():
            if not isinstance(values, list) or not values:
                raise ParameterError(f"{table}.{key}", values, "must be a non-empty list of values")
    lengths = {len(v) for v in zipped.values()}
    if len(lengths) > 1:
        key = next(k for k, v in zipped.items() if len(v) != len(next(iter(zipped.values()))))
        raise ParameterError(f"zip.{key}", zipped[key], f"every zip list needs the same length; got lengths {sorted(lengths)}")
    both = sorted(set(grid) & set(zipped))
    if both:
        raise ParameterError(f"zip.{both[0]}", zipped[both[0]], "is also in the grid; a parameter goes in one of them")
    replicas = data.get("replicas", 1)
    check_replicas(replicas)
    dump_every = data.get("dump_every")
    if dump_every is not None and (not is_integer(dump_every) or dump_every < 1):
        raise ParameterError("dump_every", dump_every, "must be an integer ≥ 1 (steps between dump frames)")
    spec = SweepSpec(name, dict(base), dict(grid), dict(zipped), replicas, dump_every)
    spec.statepoints()  # validate every point before anything runs
    return spec


def load_spec(path):
    """Read and validate a sweep spec from a TOML file."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as err:
        raise ParameterError("spec", str(path), f"not valid TOML: {err}") from None
    return parse_spec(data, source=str(path))


def preset_names():
    """Names of the sweep specs shipped with lmpgran (``runs/*.toml``)."""
    return sorted(f.name[:-5] for f in resources.files("lmpgran.presets").iterdir() if f.name.endswith(".toml"))


def find_spec(name_or_path):
    """A spec from a TOML file, or a shipped preset by name (``paper_fig1_quick``)."""
    if name_or_path is None:
        return builtin_spec()
    if Path(name_or_path).exists() or name_or_path.endswith(".toml"):
        if not Path(name_or_path).exists():
            raise ParameterError("spec", name_or_path, "no such file")
        return load_spec(name_or_path)
    if name_or_path in preset_names():
        return builtin_spec(name_or_path)
    raise ParameterError("spec", name_or_path, f"neither a file nor a preset; presets: {', '.join(preset_names())}")


def builtin_spec(name=BUILTIN):
    """A spec shipped with lmpgran (``runs/<name>.toml`` of the source tree)."""
    text = (resources.files("lmpgran.presets") / f"{name}.toml").read_text()
    return parse_spec(tomllib.loads(text), source=f"built-in {name}")
