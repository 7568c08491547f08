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
"""

from __future__ import annotations

import importlib
from functools import cache

#: Engine name → (module, class).  The first is the default.
REGISTRY = {
    "lammps": ("lmpgran.engines.lammps", "LammpsEngine"),
    "liggghts": ("lmpgran.engines.liggghts", "LiggghtsEngine"),
}
#: The engine names, in the registry's order.
NAMES = tuple(REGISTRY)
DEFAULT = NAMES[0]


@cache
def get(name: str):
    """The engine called ``name`` (one instance per process).

    Raises
    ------
    KeyError
        For a name not in :data:`REGISTRY` (StatePoint validation refuses those first).
    """
    module, cls = REGISTRY[name]
    return getattr(importlib.import_module(module), cls)()


def render_input(sp, **options) -> str:
    """The input of a StatePoint for its engine (see :meth:`Engine.render <lmpgran.engines.base.Engine.render>`)."""
    return get(sp.engine).render(sp, **options)
