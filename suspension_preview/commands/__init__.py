"""The commands: the scenarios known by name (:mod:`.catalog`), ``run``, ``run --system``, ``reproduce`` and the
command line (:mod:`.cli`). Nothing imports them but the package's console script."""
