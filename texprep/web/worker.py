"""What an isolated web-output child imports ahead of its call (texprep.web.run.worker): the
optimizing steps and their native libraries, loaded while the parent reads or gathers."""

from texprep.web import geometry, layout, lod, meshopt, run, textures  # noqa: F401
from texprep.web.deps import meshoptimizer

meshoptimizer()  # the package and its ctypes library
