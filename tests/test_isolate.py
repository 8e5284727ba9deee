"""run_isolated: results come back, crashes / timeouts / errors become one-line TexprepErrors."""

from __future__ import annotations

import ctypes
import os
import subprocess
import sys
import time

import numpy as np
import pytest

from texprep.errors import InputError, MissingExtra, NativeCrash, TexprepError
from texprep.isolate import run_isolated


def _scaled(arr: np.ndarray, factor: float = 2.0) -> dict:
    return {"arr": arr * factor, "pid": os.getpid()}


def _segfault() -> None:
    ctypes.string_at(0)  # reads address 0: a real SIGSEGV in native code


def _abort() -> None:
    os.abort()


def _exit_quietly() -> None:
    os._exit(7)


def _sleep(seconds: float) -> str:
    time.sleep(seconds)
    return "woke"


def _raise_input_error() -> None:
    raise InputError("mesh has no faces", path="x.obj")


def _raise_missing_extra() -> None:
    raise MissingExtra("matplotlib", "report")


def _raise_value_error() -> None:
    raise ValueError("bad\nthing")


def _unpicklable_result():
    return lambda: None


def test_result_and_kwargs_come_back_from_another_process():
    arr = np.arange(300_000, dtype=np.float64).reshape(-1, 3)
    out = run_isolated(_scaled, arr, label="scale", factor=3.0)
    assert out["pid"] != os.getpid()
    np.testing.assert_array_equal(out["arr"], arr * 3.0)


@pytest.mark.parametrize(("func", "signame"), [(_segfault, "SIGSEGV"), (_abort, "SIGABRT")])
def test_native_crash_becomes_one_line_error_and_parent_lives(func, signame):
    with pytest.raises(NativeCrash) as info:
        run_isolated(func, label="xatlas on crash.obj")
    msg = str(info.value)
    assert msg == f"xatlas on crash.obj: native crash (signal {signame})"
    assert "\n" not in msg and info.value.exit_code == 3
    assert run_isolated(_sleep, 0.0, label="after crash") == "woke"  # parent still works


def test_exit_without_result_is_a_crash_naming_the_code():
    with pytest.raises(NativeCrash, match=r"^job: child process exited with code 7"):
        run_isolated(_exit_quietly, label="job")


@pytest.mark.slow
def test_timeout_kills_the_child():
    start = time.monotonic()
    with pytest.raises(NativeCrash, match=r"^slow job: timed out after 1.5 s$"):
        run_isolated(_sleep, 60.0, label="slow job", timeout=1.5)
    assert time.monotonic() - start < 10.0


def test_timeout_must_be_positive():
    with pytest.raises(ValueError, match="timeout"):
        run_isolated(_sleep, 0.0, label="x", timeout=0)


def test_texprep_errors_keep_their_type_message_and_path():
    with pytest.raises(InputError) as info:
        run_isolated(_raise_input_error, label="job")
    assert str(info.value) == "x.obj: mesh has no faces"
    assert info.value.path == "x.obj" and info.value.exit_code == 2
    with pytest.raises(MissingExtra, match="texprep\\[report\\]"):
        run_isolated(_raise_missing_extra, label="job")


def test_other_exceptions_become_texprep_error_with_the_message():
    with pytest.raises(TexprepError) as info:
        run_isolated(_raise_value_error, label="job")
    assert type(info.value) is TexprepError
    assert str(info.value) == "job: ValueError: bad thing"
    assert "Traceback" in info.value.child_traceback


def test_unpicklable_result_is_an_error_not_a_crash():
    with pytest.raises(TexprepError, match="cannot send the result back") as info:
        run_isolated(_unpicklable_result, label="job")
    assert not isinstance(info.value, NativeCrash)


def _chatty() -> int:
    print("native chatter")
    return 1


def test_child_prints_go_to_stderr_not_stdout(capfd):
    assert run_isolated(_chatty, label="job") == 1
    out, err = capfd.readouterr()
    assert "native chatter" not in out and "native chatter" in err


def test_works_from_a_script_without_main_guard(tmp_path):
    # multiprocessing's spawn would re-run this script in the child and fail
    script = tmp_path / "no_guard.py"
    script.write_text(
        "import operator\n"
        "from texprep.isolate import run_isolated\n"
        "print(run_isolated(operator.add, 2, 3, label='add'))\n"
    )
    done = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "5"


def _modules_loaded(names: list[str]) -> dict:
    return {n: n in sys.modules for n in names}


def test_a_child_started_ahead_has_imported_its_module_before_the_call():
    from texprep.isolate import Child

    with Child("xml.dom.minidom") as child:  # a module nothing else in the child imports
        got = child.call(_modules_loaded, ["xml.dom.minidom", "wave"], label="ahead")
    assert got == {"xml.dom.minidom": True, "wave": False}
    assert run_isolated(_modules_loaded, ["xml.dom.minidom"], label="plain") == {"xml.dom.minidom": False}


def test_a_child_never_called_is_killed_and_its_folder_removed():
    from texprep.isolate import Child

    child = Child(__name__)
    pid, tmp = child.proc.pid, child.tmp
    assert os.path.isdir(tmp)
    with child:
        pass
    assert not os.path.exists(tmp)
    with pytest.raises(ProcessLookupError):
        os.kill(pid, 0)  # reaped: the guard and its worker are gone
    with pytest.raises(RuntimeError, match="one call"):
        child.call(_sleep, 0.0, label="late")


@pytest.mark.slow
def test_a_child_started_ahead_times_out_from_its_start():
    from texprep.isolate import Child

    with Child(__name__, timeout=1.0) as child:
        time.sleep(1.2)  # the caller's work used the whole budget
        with pytest.raises(NativeCrash, match="timed out after 1 s"):
            child.call(_sleep, 5.0, label="late job")
