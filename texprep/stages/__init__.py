"""Every registered stage: importing this package registers them (see texprep.registry).

One module per kind of step; each stage is a module-level ``fn(asset, options, ctx)`` with a
frozen options dataclass that checks its values (naming the parameter) before any I/O.
"""

from texprep.stages import (  # noqa: F401  (registers)
    ao,
    bake,
    export,
    load,
    material,
    metrics,
    optimize,
    render,
    report,
    tangents,
    transfer,
    uv,
    web,
)

__all__ = ["ao", "bake", "export", "load", "material", "metrics", "optimize", "render", "report", "tangents", "transfer", "uv", "web"]
