"""Start-up stays light: the CLI and every command's --help import no heavy module (issue 12).

Checked on sys.modules in a fresh interpreter, not on time (the machine is shared): a heavy
import at module level anywhere on the CLI's import path makes these fail by name.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

# modules that cost tens to hundreds of ms to import; each is imported where it is used
HEAVY = (
    "trimesh", "scipy", "OpenImageIO", "matplotlib", "pymeshlab", "xatlas", "rich.progress",
    "dask", "distributed", "PIL", "imageio", "jinja2", "networkx", "pandas",
)

PROBE = """
import importlib, json, os, sys
heavy = json.loads(sys.argv[1])
for name in os.environ.get("PROBE_PRELOAD", "").split():
    importlib.import_module(name)
argv = sys.argv[2:]
if argv:
    sys.argv = ["texprep", *argv]
    from texprep.cli import main
    try:
        main()
    except SystemExit as exc:
        code = exc.code
    else:
        code = 0
else:
    import texprep, texprep.cli  # noqa: F401
    code = 0
print(json.dumps({"code": code, "loaded": [m for m in heavy if m in sys.modules]}))
"""


def _probe(*argv: str, preload: str = "") -> dict:
    got = subprocess.run(
        [sys.executable, "-c", PROBE, json.dumps(HEAVY), *argv],
        capture_output=True, text=True, timeout=120, check=True,
        env={**os.environ, "PROBE_PRELOAD": preload},
    )
    return json.loads(got.stdout.strip().splitlines()[-1])


def test_import_texprep_cli_is_light():
    assert _probe()["loaded"] == []


def test_probe_sees_a_heavy_import():
    # the probe itself must be able to fail: a module loaded on the way is reported by name
    assert "trimesh" in _probe("--help", preload="trimesh.exchange.obj")["loaded"]


def _commands() -> list[str]:
    import typer

    from texprep.cli import app

    return sorted(typer.main.get_command(app).commands)


def test_every_known_command_is_probed():
    assert {"unwrap", "ingest", "report", "run", "demo"} <= set(_commands())


@pytest.mark.parametrize("argv", [("--help",)] + [(c, "--help") for c in _commands()])
def test_help_is_light(argv):
    got = _probe(*argv)
    assert got["code"] == 0
    assert got["loaded"] == [], f"texprep {' '.join(argv)} imported {got['loaded']}"


UV_STAGE = """
import json, sys
import numpy as np
from texprep.types import Mesh
from texprep.unwrap_job import unwrap
# an octahedron with one normal per vertex: the uv stage alone, no tangents, no measure
pos = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], float)
faces = np.array([[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4], [2, 0, 5], [1, 2, 5], [3, 1, 5], [0, 3, 5]])
out = unwrap(Mesh(pos, faces, normals=pos.copy()), "spherical", tangents=False)
print(json.dumps({"seams": out.uv.seam_vertices, "scipy": "scipy" in sys.modules}))
"""


def test_the_uv_stage_imports_no_scipy():
    # scipy.sparse costs ~0.13 s: only the summary's chart count (uv_topology) needs it
    got = subprocess.run([sys.executable, "-c", UV_STAGE], capture_output=True, text=True, timeout=120, check=True)
    result = json.loads(got.stdout.strip().splitlines()[-1])
    assert result["seams"] > 0 and result["scipy"] is False


QUICK = """
import atexit, sys, threading
from texprep.cli import quick_exit
atexit.register(lambda: print("atexit ran", end=""))
print("out-", end="")
sys.stderr.write("err-")
if sys.argv[1] == "thread":
    stop = threading.Event()
    threading.Thread(target=stop.wait, args=(0.3,)).start()
quick_exit(int(sys.argv[2]) if sys.argv[2].isdigit() else sys.argv[2])
"""


@pytest.mark.parametrize("mode, code, rc", [("plain", "0", 0), ("plain", "3", 3), ("thread", "2", 2), ("plain", "oops", 1)])
def test_quick_exit_keeps_the_exit_code_the_streams_and_atexit(mode, code, rc):
    """The process entry's quick exit flushes both streams, runs atexit handlers and keeps the
    code; with another thread alive (or a message for a code) it is Python's normal exit."""
    got = subprocess.run([sys.executable, "-c", QUICK, mode, code], capture_output=True, text=True, timeout=60)
    assert got.returncode == rc
    assert got.stdout == "out-atexit ran"
    assert got.stderr.startswith("err-") and (code != "oops" or "oops" in got.stderr)


def test_the_console_script_and_python_m_use_the_quick_entry():
    from importlib.metadata import entry_points

    (script,) = [e for e in entry_points(group="console_scripts") if e.name == "texprep"]
    assert script.value == "texprep.process:entry"
    src = Path(__file__).resolve().parents[1] / "texprep" / "__main__.py"
    assert "from texprep.process import entry" in src.read_text() and "entry()" in src.read_text()


BLAS = """
import atexit, os, sys
def report():  # runs in the quick exit: the command's numpy is loaded by then
    tasks = len(os.listdir("/proc/self/task"))
    print("|", os.environ.get("OPENBLAS_NUM_THREADS"), "numpy" in sys.modules, tasks, end="")
atexit.register(report)
import texprep
assert "numpy" not in sys.modules  # import texprep loads no numpy: texprep.process runs first
sys.argv = ["texprep", "--help"]
from texprep.process import entry
entry()
"""


@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="counts threads in /proc")
def test_the_process_runs_openblas_on_one_thread_unless_the_user_chose():
    """texprep.process sets OPENBLAS_NUM_THREADS=1 before numpy loads (its pool only spins:
    docs/loading.md); a user's OPENBLAS_NUM_THREADS or OMP_NUM_THREADS is kept."""
    env = {k: v for k, v in os.environ.items() if k not in ("OPENBLAS_NUM_THREADS", "GOTO_NUM_THREADS", "OMP_NUM_THREADS")}

    def run(**extra: str) -> list[str]:
        out = subprocess.run([sys.executable, "-c", BLAS], capture_output=True, text=True, timeout=60, check=True,
                             env={**env, **extra})
        return out.stdout.rsplit("|", 1)[1].split()

    assert run() == ["1", "True", "1"]  # one thread: numpy's OpenBLAS started no pool
    assert run(OMP_NUM_THREADS="2")[0] == "None"
    user = run(OPENBLAS_NUM_THREADS="2")
    assert user[0] == "2" and (int(user[2]) == 2 or (os.cpu_count() or 1) < 2)


FAULTS = """
import sys, resource
import numpy as np
from texprep.cli import keep_freed_memory
if sys.argv[1] == "1":
    keep_freed_memory()
def work():  # temporaries of 16-32 MB, freed in another order than made, as a stage's are
    a = np.ones(3_000_000); b = np.ones(2_000_000); c = a[:2_000_000] * b; del a
    d = np.ones(4_000_000); del b, c, d
work()
f0 = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
for _ in range(5):
    work()
print(resource.getrusage(resource.RUSAGE_SELF).ru_minflt - f0)
"""


@pytest.mark.skipif(sys.platform != "linux", reason="glibc's mallopt")
def test_freed_memory_is_reused_without_new_page_faults():
    """keep_freed_memory: repeated big temporaries come from memory already faulted in (the
    default maps fresh pages each time); a user's MALLOC_MMAP_THRESHOLD_ is left alone."""
    env = {k: v for k, v in os.environ.items() if not k.startswith("MALLOC_")}

    def faults(on: str, **extra: str) -> int:
        out = subprocess.run([sys.executable, "-c", FAULTS, on], env={**env, **extra}, capture_output=True,
                             text=True, timeout=60, check=True)
        return int(out.stdout)

    default, kept = faults("0"), faults("1")
    assert default > 5000 and kept < default / 20
    assert faults("1", MALLOC_MMAP_THRESHOLD_="131072", MALLOC_TRIM_THRESHOLD_="131072") > 5000


DEFERRED = """
import atexit, importlib, json, sys
mode, model, preload = sys.argv[1], sys.argv[2], sys.argv[3:]
for name in preload:
    importlib.import_module(name)
from texprep.cli import UNUSED_NUMPY, entry, main

def report():  # after the command (in entry's quick exit, or after main returns)
    state = {n: type(sys.modules[n]).__name__ for n in UNUSED_NUMPY}
    import numpy as np
    from numpy.testing import assert_array_equal
    assert_array_equal(np.ma.masked_invalid(np.array([1.0, np.nan])).mask, [False, True])
    import numpy.f2py
    state_after = {n: type(sys.modules[n]).__name__ for n in UNUSED_NUMPY}
    print(json.dumps({"scipy": "scipy.sparse.csgraph" in sys.modules, "during": state, "after": state_after,
                      "f2py": hasattr(numpy.f2py, "run_main")}))

sys.argv = ["texprep", "unwrap", model, "--method", "spherical", "-o", model + ".glb"]
if mode == "entry":  # the texprep process
    atexit.register(report)
    entry()
try:  # the command line as a function, as an in-process caller runs it
    main()
except SystemExit as exc:
    assert exc.code == 0, exc.code
report()
"""


def test_numpy_modules_no_command_uses_load_on_first_use(tmp_path, data_dir):
    """defer_unused_numpy: the texprep process (entry), which imports scipy, leaves numpy.testing
    and f2py unrun; they work in full when used; one imported before is left as it is; main(),
    the command line run in a caller's process, defers nothing."""
    model = tmp_path / "gazebo.obj"
    model.write_bytes((data_dir / "models" / "gazebo.obj").read_bytes())

    def run(mode: str, *preload: str) -> dict:
        out = subprocess.run([sys.executable, "-c", DEFERRED, mode, str(model), *preload], capture_output=True,
                             text=True, timeout=120, check=True)
        (tmp_path / "gazebo.obj.glb").unlink()
        return json.loads(out.stdout.strip().splitlines()[-1])

    got = run("entry")
    assert got["scipy"] and got["f2py"]
    assert set(got["during"].values()) == {"_LazyModule"}
    assert set(got["after"].values()) == {"module"}
    kept = run("entry", "numpy.f2py")  # already imported: a real module all along
    assert kept["during"] == {"numpy.testing": "_LazyModule", "numpy.f2py": "module"}
    in_process = run("main")
    assert in_process["scipy"] and set(in_process["during"].values()) == {"module"}
