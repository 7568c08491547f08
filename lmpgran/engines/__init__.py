"""The engines that run beds, as strategies behind one interface (:class:`lmpgran.engines.base.Engine`).

======== ====================================== =================================
name     module                                 what it is
======== ====================================== =================================
lammps   :mod:`lmpgran.engines.lammps`          LAMMPS's Python module, in-process
liggghts :mod:`lmpgran.engines.liggghts`        the LIGGGHTS 3.8 command, a child
======== ====================================== =================================

``get(sp.engine)`` is the only way the rest of lmpgran reaches an engine; the modules are
imported when first asked for, so ``import lmpgran`` never loads LAMMPS.  A third engine is
a new module with an :class:`~lmpgran.engines.base.Engine` subclass and a line here.

A :class:`~lmpgran.model.params.StatePoint` checks only what holds for every engine.  What one
engine needs of it (a seed it can take, a contact model it has, stopping when converged) is
checked by :func:`check` where the engine is chosen: spec parsing, ``run`` and ``generate``.
"""

from __future__ import annotations

import importlib
from functools import cache
from typing import TYPE_CHECKING

from lmpgran.errors import ParameterError

if TYPE_CHECKING:
    from lmpgran.engines.base import Engine
    from lmpgran.model.params import StatePoint

#: Engine name → (module, class).  The first is the default.
REGISTRY = {
    "lammps": ("lmpgran.engines.lammps", "LammpsEngine"),
    "liggghts": ("lmpgran.engines.liggghts", "LiggghtsEngine"),
}
#: The engine names, in the registry's order.
NAMES = tuple(REGISTRY)
DEFAULT = NAMES[0]


def get(name: str) -> Engine:
    """The engine called ``name`` (one instance per process).

    Raises
    ------
    lmpgran.errors.ParameterError
        For a name not in :data:`REGISTRY` (``engine = 'x': must be one of lammps, liggghts``).
    """
    if name not in REGISTRY:
        raise ParameterError("engine", name, f"must be one of {', '.join(NAMES)}")
    return _instance(name)


@cache
def _instance(name: str) -> Engine:
    module, cls = REGISTRY[name]
    return getattr(importlib.import_module(module), cls)()


def check(sp: StatePoint) -> Engine:
    """The engine of ``sp``, once it has checked what it needs of ``sp`` (:meth:`Engine.validate
    <lmpgran.engines.base.Engine.validate>`).

    Call it where a StatePoint meets its engine (a spec's points, ``run``, ``generate``), before anything
    is written.  Messages are built only when a check fails.

    Raises
    ------
    lmpgran.errors.ParameterError
        Naming the parameter the engine cannot take: an unknown ``engine``, a ``target_error`` for an engine
        that cannot stop after any block, or what the engine's own ``validate`` refuses.
    """
    engine = get(sp.engine)
    if sp.converges and not engine.supports_convergence:
        able = ", ".join(n for n in NAMES if _instance(n).supports_convergence)
        raise ParameterError("target_error", sp.target_error,
                             f"runs that stop when converged need an engine that can stop after any block ({able}; "
                             f"{engine.label} runs its input to the end)")
    engine.validate(sp)
    return engine


def render_input(sp: StatePoint, **options) -> str:
    """The input of a StatePoint for its engine (see :meth:`Engine.render <lmpgran.engines.base.Engine.render>`)."""
    return check(sp).render(sp, **options)
