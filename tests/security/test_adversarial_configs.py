"""Issue 14, input validation: every adversarial site file, and every bad output path, makes
``wim site run --config F --fast --duration 5`` exit 2 with exactly one line on stderr, and
starts nothing: no child process and no output file.

Each case runs the command through ``wim.cli.main`` in this process (what ``python -m wim``
runs: ``raise SystemExit(main())``), with every process it would start logged and refused, its
stderr and stdout captured at the file descriptors and every warning it raises recorded.  The
real interpreter is checked too: a refusal that comes late (after the whole site validated) and
the bad arguments run as ``python -m wim``, a ``sitecustomize`` hook in the child interpreter
logging every process it would start.

The site files are in ``adversarial_sites/`` (each a one-line mutation of ``base.toml``, its
header names the finding); the non-UTF-8, 5,000-deep and oversized ones are generated here.
"""
from __future__ import annotations

import multiprocessing.process
import os
import subprocess
import sys
import warnings
from pathlib import Path

import pytest

from wim.cli import main
from wim.commands.common import preflight

ROOT = Path(__file__).resolve().parents[2]
SITES = Path(__file__).resolve().parent / "adversarial_sites"
FILES = sorted(SITES.glob("[0-9]*.toml"))

HOOK = '''
import os
_log = os.environ.get("WIM_TEST_SPAWN_LOG")
if _log:
    import multiprocessing.process
    import subprocess

    def _note(what):
        with open(_log, "a") as f:
            f.write(what + "\\n")

    _popen_init = subprocess.Popen.__init__
    def _popen(self, *args, **kwargs):
        _note("subprocess " + repr(args[:1] or kwargs.get("args")))
        _popen_init(self, *args, **kwargs)
    subprocess.Popen.__init__ = _popen

    _start = multiprocessing.process.BaseProcess.start
    def _mp_start(self):
        _note("multiprocessing " + repr(self))
        _start(self)
    multiprocessing.process.BaseProcess.start = _mp_start
'''

#: what each file's one line must name (the key or the value at fault)
NEEDLES = {
    "01": "diagnostics_period_s", "02": "trigger_on_n", "03": "reorder_blocks", "04": "queue_blocks",
    "05": "start_time", "06": "station.classification", "07": "station.limits", "08": "sample_rate_hz",
    "09": "sample_rate_hz", "10": "sample_rate_hz", "11": "adc_bits", "12": "position_m",
    "13": "zenoh.endpoint", "14": "zenoh.endpoint", "15": "trigger_onn_n", "16": "flow_veh_per_h",
    "17": "traffic.fleet", "18": "sim.gain_eror", "19": "sim.road.roughness_c", "20": "seed",
    "21": "missing-calibration.toml", "22": "faults[0].start_s",
}


@pytest.fixture(scope="module")
def hook_dir(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("spawn-hook")
    (d / "sitecustomize.py").write_text(HOOK)
    return d


def run_site(config: Path, out: Path, hook_dir: Path, spawn_log: Path, *extra: str) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(hook_dir), str(ROOT)]), WIM_TEST_SPAWN_LOG=str(spawn_log))
    return subprocess.run([sys.executable, "-m", "wim", "site", "run", "--config", str(config), "--fast",
                           "--duration", "5", "--out", str(out), *extra],
                          cwd=ROOT, env=env, capture_output=True, text=True, timeout=180)


#: what Python's default warning filters print on stderr (the others it ignores)
SHOWN = (UserWarning, RuntimeWarning, SyntaxWarning, BytesWarning, FutureWarning, EncodingWarning)


def run_site_here(config: Path, out: Path, spawn_log: Path, capfd, monkeypatch, *extra: str
                  ) -> subprocess.CompletedProcess[str]:
    """``wim site run`` as :func:`run_site` runs it, through ``wim.cli.main`` in this process:
    every process it would start is logged to ``spawn_log`` and refused (so a regression fails
    here instead of starting a site), and each warning it raises that Python would print is
    written to the captured stderr as the interpreter would."""
    def note(what: str) -> None:
        with open(spawn_log, "a") as f:
            f.write(what + "\n")
        raise RuntimeError(f"started a process: {what}")

    monkeypatch.setattr(subprocess.Popen, "__init__", lambda self, *a, **k: note("subprocess " + repr(a[:1])))
    monkeypatch.setattr(multiprocessing.process.BaseProcess, "start", lambda self: note("multiprocessing " + repr(self)))
    argv = ["site", "run", "--config", str(config), "--fast", "--duration", "5", "--out", str(out), *extra]
    capfd.readouterr()
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        try:
            rc = main(argv)
        except SystemExit as exc:                      # argparse's own errors
            rc = exc.code if isinstance(exc.code, int) else 1
    captured = capfd.readouterr()
    err = captured.err + "".join(f"{w.filename}:{w.lineno}: {w.category.__name__}: {w.message}\n"
                                 for w in seen if issubclass(w.category, SHOWN))
    return subprocess.CompletedProcess(argv, rc, captured.out, err)


def assert_refused(p: subprocess.CompletedProcess[str], spawn_log: Path, needle: str) -> str:
    lines = [ln for ln in p.stderr.splitlines() if ln.strip()]
    assert p.returncode == 2, (p.returncode, p.stderr[-2000:])
    assert len(lines) == 1, p.stderr
    assert lines[0].startswith("wim: error: ") and "Traceback" not in p.stderr
    assert needle in lines[0], lines[0]
    assert p.stdout == ""
    assert not spawn_log.exists(), spawn_log.read_text()
    return lines[0]


def test_the_spawn_hook_sees_a_child_process(tmp_path, hook_dir) -> None:
    """Control: the hook that proves "no child process" does record one."""
    log = tmp_path / "spawned.log"
    env = dict(os.environ, PYTHONPATH=str(hook_dir), WIM_TEST_SPAWN_LOG=str(log))
    subprocess.run([sys.executable, "-c", "import subprocess, sys; subprocess.run([sys.executable, '-c', 'pass'])"],
                   env=env, check=True, timeout=60)
    assert "subprocess" in log.read_text()


def test_the_base_site_passes_preflight(tmp_path) -> None:
    """Control: every adversarial file is a mutation of a site that is fine as it is."""
    site = preflight(str(SITES / "base.toml"), out=str(tmp_path / "ok.mcap"), duration_s=5.0,
                     station=True, emulator=True)
    assert site.config.site_id == "adversarial"
    assert not (tmp_path / "ok.mcap").exists()


def test_there_are_22_adversarial_site_files() -> None:
    assert len(FILES) == 22 and {f.name[:2] for f in FILES} == set(NEEDLES)


def _generated(kind: str, folder: Path) -> tuple[Path, str]:
    base = (SITES / "base.toml").read_text()
    f = folder / f"{kind}.toml"
    if kind == "not-utf8":
        f.write_bytes(base.encode().replace(b'"adversarial"', b'"adversari\xe9l\xff"'))
        return f, "not UTF-8"
    if kind == "nested-5000":
        f.write_text(base + "\n[" + ".".join(["deep"] * 5000) + "]\nx = 1\n")
        return f, "nested too deeply"
    if kind == "nested-inline-5000":
        f.write_text("deep = " + "{ a = " * 5000 + "1" + " }" * 5000 + "\n" + base)
        return f, "nested too deeply"
    f.write_text(base + "#" + "x" * (5 * 1024 * 1024) + "\n")
    return f, "larger than"


@pytest.mark.parametrize("config", FILES + ["not-utf8", "nested-5000", "nested-inline-5000", "oversized"],
                         ids=lambda c: c.stem if isinstance(c, Path) else c)
def test_adversarial_site_exits_2_with_one_line_and_starts_nothing(tmp_path, capfd, monkeypatch, config) -> None:
    if isinstance(config, Path):
        path, needle = config, NEEDLES[config.name[:2]]
    else:
        path, needle = _generated(config, tmp_path)
    out = tmp_path / "out" / "run.mcap"
    spawn_log = tmp_path / "spawned.log"
    assert_refused(run_site_here(path, out, spawn_log, capfd, monkeypatch), spawn_log, needle)
    assert not out.exists() and not out.parent.exists()


def _out_case(kind: str, tmp: Path) -> tuple[Path, str]:
    if kind == "directory":
        (tmp / "dir.mcap").mkdir()
        return tmp / "dir.mcap", "is a directory"
    if kind == "parent-is-a-file":
        (tmp / "file").write_text("x")
        return tmp / "file" / "run.mcap", "not a directory"
    if kind == "read-only":
        f = tmp / "ro.mcap"
        f.write_bytes(b"keep")
        f.chmod(0o444)
        return f, "read-only"
    if kind == "unwritable-folder":
        return Path("/proc/wim-run.mcap"), "cannot write in /proc"
    return tmp / "run.txt", "must end in .mcap"


@pytest.mark.parametrize("kind, here", [("directory", True), ("parent-is-a-file", True), ("read-only", False),
                                        ("unwritable-folder", True), ("suffix", True)])
def test_bad_out_exits_2_before_anything_starts(tmp_path, hook_dir, capfd, monkeypatch, kind, here) -> None:
    """``here``: through ``wim.cli.main`` in this process; else ``python -m wim`` (the out path
    is checked last, after the whole site: the latest refusal, in a real interpreter)."""
    out, needle = _out_case(kind, tmp_path)
    spawn_log = tmp_path / "spawned.log"
    p = (run_site_here(SITES / "base.toml", out, spawn_log, capfd, monkeypatch) if here
         else run_site(SITES / "base.toml", out, hook_dir, spawn_log))
    line = assert_refused(p, spawn_log, needle)
    assert "--out" in line
    if kind == "read-only":
        assert out.read_bytes() == b"keep"                  # untouched
    elif kind != "directory":
        assert not out.exists()
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".wim-preflight-")] == []


@pytest.mark.parametrize("extra, needle", [
    (("--endpoint", "tcp/0.0.0.0:7447"), "--endpoint"),
    (("--duration", "1e300"), "--duration"),
])
def test_bad_arguments_exit_2_before_anything_starts(tmp_path, hook_dir, extra, needle) -> None:
    spawn_log = tmp_path / "spawned.log"
    out = tmp_path / "run.mcap"
    assert_refused(run_site(SITES / "base.toml", out, hook_dir, spawn_log, *extra), spawn_log, needle)
    assert not out.exists()
