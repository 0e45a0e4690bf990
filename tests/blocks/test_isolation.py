"""Blocks in a child process (``isolate: true``): an FMU built here from C, or a python block,
that segfaults, aborts, exits or hangs is a located block failure (exit 2, the block named, the
samples before the failing instant written), and the child's temporary folder (the FMU's
extraction) is removed on every way out."""
from __future__ import annotations

import csv
import json
import os
import re
import shutil
import subprocess
import sys
import textwrap
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

# An FMI 2 co-simulation FMU: y = x, dx/dt = u (explicit Euler per doStep). At the first doStep
# that starts at t >= crash_at it fails the way `how` says: 0 segfault, 1 abort(), 2 exit(3),
# 3 hang, 4 fmi2Error with a log line.
CRASHER = r"""
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>
#include "fmi2Functions.h"
#define GUID "{0f6d1c1e-9a1b-4c1e-8e0e-5a7c0ffee001}"
typedef struct { double x, u, crash_at, how; fmi2CallbackFunctions cb; } M;
const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }
fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[]) {
    (void)c; (void)on; (void)n; (void)cat; return fmi2OK; }
fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String res,
                              const fmi2CallbackFunctions *cb, fmi2Boolean visible, fmi2Boolean logging) {
    M *m; (void)name; (void)res; (void)visible; (void)logging;
    if (type != fmi2CoSimulation || strcmp(guid, GUID) != 0) return NULL;
    m = (M *)calloc(1, sizeof(M)); m->cb = *cb; m->crash_at = 1e300; return m; }
void fmi2FreeInstance(fmi2Component c) { free(c); }
fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean a, fmi2Real b, fmi2Real t0, fmi2Boolean d, fmi2Real e) {
    (void)c; (void)a; (void)b; (void)t0; (void)d; (void)e; return fmi2OK; }
fmi2Status fmi2EnterInitializationMode(fmi2Component c) { (void)c; return fmi2OK; }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) { (void)c; return fmi2OK; }
fmi2Status fmi2Terminate(fmi2Component c) { (void)c; return fmi2OK; }
fmi2Status fmi2Reset(fmi2Component c) { (void)c; return fmi2OK; }
fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
    M *m = (M *)c; size_t i;
    for (i = 0; i < n; i++) { if (vr[i] != 1) return fmi2Error; v[i] = m->x; }
    return fmi2OK; }
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]) {
    M *m = (M *)c; size_t i;
    for (i = 0; i < n; i++) {
        if (vr[i] == 0) m->u = v[i]; else if (vr[i] == 2) m->crash_at = v[i]; else if (vr[i] == 3) m->how = v[i];
        else return fmi2Error; }
    return fmi2OK; }
fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSet) {
    M *m = (M *)c; (void)noSet;
    if (t >= m->crash_at - 1e-9) {
        if (m->how == 0) { volatile int *p = NULL; *p = 1; }
        if (m->how == 1) abort();
        if (m->how == 2) exit(3);
        if (m->how == 3) { fputs("crasher: hanging\n", stderr); fflush(stderr); for (;;) sleep(1); }
        if (m->how == 4) {
            m->cb.logger(m->cb.componentEnvironment, "crasher", fmi2Error, "logError", "the pump is on fire");
            return fmi2Error; }
    }
    m->x += h * m->u; return fmi2OK; }
"""

DESCRIPTION = """<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="crasher" guid="{0f6d1c1e-9a1b-4c1e-8e0e-5a7c0ffee001}">
<CoSimulation modelIdentifier="crasher" canHandleVariableCommunicationStepSize="true"/>
<DefaultExperiment startTime="0" stopTime="2" stepSize="0.1"/>
<ModelVariables>
<ScalarVariable name="u" valueReference="0" causality="input" variability="continuous"><Real start="0"/></ScalarVariable>
<ScalarVariable name="y" valueReference="1" causality="output" variability="continuous" initial="calculated"><Real/></ScalarVariable>
<ScalarVariable name="crash_at" valueReference="2" causality="parameter" variability="fixed" initial="exact"><Real start="1e300"/></ScalarVariable>
<ScalarVariable name="how" valueReference="3" causality="parameter" variability="fixed" initial="exact"><Real start="0"/></ScalarVariable>
</ModelVariables>
<ModelStructure><Outputs><Unknown index="2" dependencies=""/></Outputs>
<InitialUnknowns><Unknown index="2" dependencies=""/></InitialUnknowns></ModelStructure>
</fmiModelDescription>
"""

HOW = {"segfault": 0, "abort": 1, "exit": 2, "hang": 3, "error": 4}


def _stubs(header: Path, implemented: str) -> str:
    """Every FMI 2 function of the header that ``implemented`` lacks, returning fmi2Error."""
    names = re.findall(r"FMI2_Export\s+fmi2(\w+)TYPE\s+fmi2\w+;", header.read_text())
    have = set(re.findall(r"\b(fmi2\w+)\s*\(", implemented))
    return "".join(f'__attribute__((visibility("default"))) int fmi2{n}(void) {{ return 3; }}\n'
                   for n in names if f"fmi2{n}" not in have)


@pytest.fixture(scope="module")
def crasher(tmp_path_factory) -> Path:
    """The crasher FMU, compiled here from the C above with fmpy's FMI 2 headers."""
    import fmpy

    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        pytest.skip("no C compiler")
    d = tmp_path_factory.mktemp("crasher")
    headers = Path(fmpy.__file__).parent / "c-code"
    (d / "crasher.c").write_text(CRASHER)
    (d / "stubs.c").write_text(_stubs(headers / "fmi2Functions.h", CRASHER))  # apart: no header, other types
    so = d / "crasher.so"
    subprocess.run([cc, "-shared", "-fPIC", "-O1", "-I", str(headers), str(d / "crasher.c"), str(d / "stubs.c"),
                    "-o", str(so)], check=True, capture_output=True)
    fmu = d / "crasher.fmu"
    with zipfile.ZipFile(fmu, "w") as zf:
        zf.writestr("modelDescription.xml", DESCRIPTION)
        zf.write(so, "binaries/linux64/crasher.so")
    return fmu


def _diagram(folder: Path, fmu: Path, how: str, *, isolate: bool = True, crash_at: float = 1.0,
             timeout: float = 3.0, chunk: int = 3) -> Path:
    text = f"""
        name: crash
        simulation: {{duration: 2.0, chunk: {chunk}}}
        blocks:
          one: {{type: constant, value: 1.0}}
          pump: {{type: fmu, path: {fmu}, sample_time: 0.1, isolate: {str(isolate).lower()}, timeout: {timeout},
                  start_values: {{crash_at: {crash_at}, how: {HOW[how]}}}}}
        connections: [one.y -> pump.u]
        log: [pump.y]
    """
    path = folder / f"{how}.yaml"
    path.write_text(textwrap.dedent(text))
    return path


def _run(folder: Path, diagram: Path, out: str = "res", tmp: Path | None = None):
    env = dict(os.environ)
    if tmp is not None:  # the compile cache stays where it was: only the extractions go to tmp
        import tempfile

        env["TMPDIR"] = str(tmp)
        env.setdefault("COORDSIM_CACHE_DIR", str(Path(tempfile.gettempdir()) / f"coordsim-native-{os.getuid()}"))
    return subprocess.run([sys.executable, str(ROOT / "cli.py"), "run", str(diagram), "-o", out, "--no-plot"],
                          capture_output=True, text=True, cwd=folder, env=env, timeout=120)


def _times(folder: Path) -> list[float]:
    with open(folder / "signals.csv") as f:
        rows = list(csv.reader(f))
    return [float(r[0]) for r in rows[1:]]


@pytest.mark.parametrize("how", ["segfault", "abort", "exit", "hang"])
def test_crashing_fmu_is_a_located_block_failure(crasher, tmp_path, how):
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    proc = _run(tmp_path, _diagram(tmp_path, crasher, how, timeout=2.0), tmp=tmp)
    assert proc.returncode == 2, proc.stderr
    err = proc.stderr
    assert "block 'pump' at t = 1 s" in err, err
    expect = {"segfault": "killed by signal SIGSEGV (segmentation fault)", "abort": "killed by signal SIGABRT",
              "exit": "exited with status 3", "hang": "did not return within 2 s"}[how]
    assert expect in err, err
    assert "Traceback" not in err
    run = json.loads((tmp_path / "res" / "run.json").read_text())
    assert run["status"] == "failed" and "block 'pump'" in run["error"]
    # the samples before the failing instant t = 1 s are written: t = 0, 0.1, ..., 0.9 s (the doStep from
    # t = 1 s crashed, so the sample at t = 1 s whose update never completed is not among them)
    h = 0.1
    want = [round(k * h, 12) for k in range(int(round(1.0 / h)))]
    assert [round(t, 12) for t in _times(tmp_path / "res")] == want
    with open(tmp_path / "res" / "signals.csv") as f:
        ys = [float(r[1]) for r in list(csv.reader(f))[1:]]
    assert ys == pytest.approx([t * 1.0 for t in want], abs=1e-12)  # y = integral of u = 1: y(t) = t
    assert list(tmp.iterdir()) == [], "the child's temporary folder (the FMU's extraction) is left behind"


def test_isolated_fmu_equals_the_in_process_fmu(crasher, tmp_path):
    """Without a crash the isolated FMU gives exactly the samples of the FMU in this process."""
    a = _run(tmp_path, _diagram(tmp_path, crasher, "segfault", crash_at=1e9, isolate=True), "iso")
    assert a.returncode == 0, a.stderr
    b = _run(tmp_path, _diagram(tmp_path, crasher, "segfault", crash_at=1e9, isolate=False), "inproc")
    assert b.returncode == 0, b.stderr
    assert (tmp_path / "iso" / "signals.csv").read_text() == (tmp_path / "inproc" / "signals.csv").read_text()
    assert json.loads((tmp_path / "iso" / "run.json").read_text())["path"] == "interpreted"
    assert "isolate: true" in a.stdout


def test_fmi_error_names_block_function_status_and_log(crasher, tmp_path):
    for isolate in (True, False):
        tmp = tmp_path / f"tmp{isolate}"
        tmp.mkdir()
        proc = _run(tmp_path, _diagram(tmp_path, crasher, "error", isolate=isolate), f"r{isolate}", tmp=tmp)
        assert proc.returncode == 2, proc.stderr
        err = proc.stderr
        for part in ("block 'pump'", "fmi2DoStep", "fmi2Error", "the pump is on fire", "t = 1 s"):
            assert part in err, (isolate, err)
        assert len(_times(tmp_path / f"r{isolate}")) == 10
        assert list(tmp.iterdir()) == [], "an FMU extraction is left behind after an FMI error"


PY = """
import ctypes, os, sys, time

def segv(t, z, u):
    if t > 0.45:
        ctypes.string_at(0)
    return {"y": u["u"]}

def hang(t, z, u):
    if t > 0.45:
        time.sleep(100)
    return {"y": u["u"]}

def quit(t, z, u):
    if t > 0.45:
        os._exit(4)
    return {"y": u["u"]}

def interrupt(t, z, u):
    if t > 0.45:
        raise KeyboardInterrupt("raised by the block")
    return {"y": u["u"]}
"""


@pytest.mark.parametrize("fn,isolate,expect", [
    ("segv", True, "killed by signal SIGSEGV"),
    ("hang", True, "did not return within 1 s"),
    ("quit", True, "exited with status 4"),
    ("interrupt", True, "raised KeyboardInterrupt: raised by the block"),
    ("interrupt", False, "raised KeyboardInterrupt: raised by the block"),
])
def test_crashing_python_block_is_a_located_block_failure(tmp_path, fn, isolate, expect):
    (tmp_path / "user.py").write_text(PY)
    (tmp_path / "d.yaml").write_text(textwrap.dedent(f"""
        simulation: {{duration: 1.0}}
        blocks:
          ref: {{type: constant, value: 1.0, sample_time: 0.1}}
          p: {{type: python, sample_time: 0.1, module: user.py, outputs_fn: {fn}, inputs: {{u: 1}},
               outputs: {{y: 1}}, isolate: {str(isolate).lower()}, timeout: 1}}
        connections: [ref.y -> p.u]
    """))
    proc = _run(tmp_path, tmp_path / "d.yaml")
    assert proc.returncode == 2, proc.stderr  # a KeyboardInterrupt of user code is no Ctrl-C (exit 130)
    assert "block 'p'" in proc.stderr and "t = 0.5 s" in proc.stderr and expect in proc.stderr, proc.stderr
    assert [round(t, 12) for t in _times(tmp_path / "res")] == [round(0.1 * k, 12) for k in range(5)]


def _interrupt_when_running(cmd, folder: Path, env, after: float = 0.3, marker: str = "running "):
    """Start ``cmd``, send SIGINT ``after`` s after the line of its output that starts with
    ``marker``: (exit code, output, seconds from the signal to the exit)."""
    import signal
    import time

    import threading

    proc = subprocess.Popen(cmd, cwd=folder, env=env, text=True, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    watchdog = threading.Timer(90, proc.kill)  # a run that never shows the marker fails the test, not hangs it
    watchdog.daemon = True
    watchdog.start()
    out = []
    for line in proc.stdout:
        out.append(line)
        if marker in line:
            break
    time.sleep(after)
    sent = time.monotonic()
    proc.send_signal(signal.SIGINT)
    rest = proc.stdout.read()
    code = proc.wait(timeout=60)
    return code, "".join(out) + rest, time.monotonic() - sent


def _env(tmp: Path) -> dict:
    import tempfile

    env = dict(os.environ, TMPDIR=str(tmp))
    env.setdefault("COORDSIM_CACHE_DIR", str(Path(tempfile.gettempdir()) / f"coordsim-native-{os.getuid()}"))
    return env


def test_ctrl_c_ends_an_isolated_fmu_call_that_hangs(crasher, tmp_path):
    """No timeout: the FMU's doStep from t = 1 s never returns; Ctrl-C still ends the run at
    once (exit 130), the samples before t = 1 s written, the child killed, its folder removed."""
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    d = _diagram(tmp_path, crasher, "hang", timeout=0)
    code, out, took = _interrupt_when_running(
        [sys.executable, str(ROOT / "cli.py"), "run", str(d), "-o", "res", "--no-plot", "--progress"],
        tmp_path, _env(tmp), after=0.2, marker="crasher: hanging")
    assert code == 130, out
    assert took < 3.0, took  # the signal, the samples written, the process gone
    run = json.loads((tmp_path / "res" / "run.json").read_text())
    assert run["status"] == "interrupted"
    assert [round(t, 12) for t in _times(tmp_path / "res")] == [round(0.1 * k, 12) for k in range(10)]
    assert list(tmp.iterdir()) == []


def test_extraction_removed_after_ctrl_c_and_after_a_crash_in_process(crasher, tmp_path):
    """In this process (no isolation) the FMU's extraction is removed on Ctrl-C; after a crash
    nothing can run in the dead process, so the next run removes the folder it left."""
    from coordsim.fmus.importer import remove_stale_extractions

    tmp = tmp_path / "tmp"
    tmp.mkdir()
    long = tmp_path / "long.yaml"
    long.write_text(_diagram(tmp_path, crasher, "segfault", isolate=False, crash_at=1e9).read_text()
                    .replace("duration: 2.0", "duration: 1.0e5"))
    code, out, _ = _interrupt_when_running(
        [sys.executable, str(ROOT / "cli.py"), "run", str(long), "-o", "res", "--no-plot", "--progress"],
        tmp_path, _env(tmp))
    assert code == 130, out
    assert json.loads((tmp_path / "res" / "run.json").read_text())["status"] == "interrupted"
    assert list(tmp.iterdir()) == [], "Ctrl-C left an FMU extraction behind"
    proc = _run(tmp_path, _diagram(tmp_path, crasher, "segfault", isolate=False), "crashed", tmp=tmp)
    assert proc.returncode == -11  # the segfault ends this process: what isolate: true is for
    # ... and says where it died and what to do (engine/isolation.py crash_report)
    assert "Fatal Python error: Segmentation fault" in proc.stderr, proc.stderr
    advice = proc.stderr[proc.stderr.index("error: the run crashed"):]
    assert "'pump'" in advice and "isolate: true" in advice, advice
    left = list(tmp.glob("coordsim-fmu-*"))
    assert len(left) == 1 and (left[0] / "modelDescription.xml").exists()
    assert remove_stale_extractions(tmp) == left and list(tmp.glob("coordsim-fmu-*")) == []


@pytest.mark.parametrize("native", [True, False])
def test_ctrl_c_ends_an_in_process_fmu_call_that_hangs(crasher, tmp_path, native):
    """Without isolation the FMU's doStep from t = 1 s loops in C for ever, so Python never runs
    its Ctrl-C handler; the run's watchdog sees the signal unanswered while the main thread is in
    the compiled tick that calls the FMU (or in the block's method, on the interpreted path) and
    ends the process within about two seconds (one): exit 130,
    the block named, the advice to isolate it, no results written (the folder keeps the earlier
    run)."""
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    d = _diagram(tmp_path, crasher, "hang", isolate=False, timeout=0)
    if not native:  # the FMU called through fmpy from the block's Python method: the interpreted path
        d.write_text(d.read_text().replace("isolate: false", "isolate: false, native: false"))
    earlier = _run(tmp_path, _diagram(tmp_path, crasher, "segfault", isolate=False, crash_at=1e9), "res", tmp=tmp)
    assert earlier.returncode == 0, earlier.stderr
    before = (tmp_path / "res" / "run.json").read_text()
    code, out, took = _interrupt_when_running(
        [sys.executable, str(ROOT / "cli.py"), "run", str(d), "-o", "res", "--no-plot", "--progress"],
        tmp_path, _env(tmp), after=0.2, marker="crasher: hanging")
    assert code == 130, out
    assert took < 6.0, took  # the watchdog's grace in the compiled tick is 2 s; the rest is a loaded machine
    if native:  # the FMU is called from the compiled C tick: the watchdog names it as the suspect
        assert "block 'pump'" in out and "may be stuck in native code" in out, out
    else:  # the main thread is in the block's method
        assert "block 'pump' has not returned from a call into its code" in out, out
    assert "isolate: true" in out and "Traceback" not in out, out
    assert (tmp_path / "res" / "run.json").read_text() == before  # nothing half-written
