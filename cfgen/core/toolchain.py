"""Running the C tools: find one on PATH, run it, time it; and the one policy for the host C compiler.

    cc = host_cc()                       # $CC if set, else cc, else gcc; ToolError if none is found
    out = run([cc, "--version"])         # stdout; ToolError with the command and its output on failure
    out, seconds = run_timed([exe], 60, "host program")

Every tool failure (missing, non-zero exit, timeout) raises `ToolError`, whose message holds
the command line and the tool's output. Cross toolchains are named by the targets
(cfgen.targets); the host compiler is chosen here only, for the binding, the harnesses, the
host build of the firmware main and the tests.
"""

from __future__ import annotations

import hashlib
import os
import re
import shutil
import signal
import subprocess
import tempfile
import time
from pathlib import Path

from cfgen.core.errors import Missing, SpecError

CC_ENV = "CC"
HOST_CANDIDATES = ("cc", "gcc")
INSTALL_HINT = "Debian: apt-get install gcc gcc-arm-none-eabi libnewlib-arm-none-eabi qemu-system-arm"


class ToolError(RuntimeError):
    """A compiler, binary utility or emulator is missing, failed or did not finish."""


class ToolMissing(ToolError, Missing):
    """The tool is not installed (or not on PATH): the command line says so as a user error."""


def tool(name: str) -> str:
    """The path of `name` on PATH, or ToolError."""
    path = shutil.which(name)
    if path is None:
        raise ToolMissing(f"{name} not found on PATH ({INSTALL_HINT})")
    return path


def host_cc() -> str:
    """The host C compiler: $CC when set (it must be found), else cc, else gcc; its path."""
    wanted = os.environ.get(CC_ENV)
    if wanted:
        path = shutil.which(wanted)
        if path is None:
            raise ToolMissing(f"C compiler '{wanted}' not found (set {CC_ENV})")
        return path
    for name in HOST_CANDIDATES:
        path = shutil.which(name)
        if path is not None:
            return path
    raise ToolMissing(f"no C compiler on PATH (tried {', '.join(HOST_CANDIDATES)}; set {CC_ENV}; {INSTALL_HINT})")


# Seconds a C compiler call of verify (binding.compile_library) may take. The generation budget keeps a
# build's C within about a minute of gcc -O2 (docs/limits.md); a compiler still running after this
# is ended (with the processes it started) and the command refused in one line.
COMPILE_TIMEOUT = 600.0


def compile_c(cmd: list[str], what: str, timeout: float | None = None,
              cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    """Run a C compiler call to completion and return its result (the caller judges the exit status).

    One that does not finish within `timeout` (default COMPILE_TIMEOUT) is killed with every process it
    started (cc1, as), and SpecError names `what`: one line, never a compiler left running."""
    limit = COMPILE_TIMEOUT if timeout is None else timeout
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
                            cwd=cwd)
    try:
        out, err = proc.communicate(timeout=limit)
    except subprocess.TimeoutExpired:
        _kill_group(proc)
        raise SpecError(what, f"the C compiler did not finish within {limit:g} s ({Path(cmd[0]).name}): the "
                              "generated C is too large to compile; lower plant.order or rbf.nodes "
                              "(docs/limits.md)") from None
    except BaseException:  # Ctrl-C: the compiler is in its own session and would keep running
        _kill_group(proc)
        raise
    return subprocess.CompletedProcess(cmd, proc.returncode, out, err)


def _kill_group(proc: subprocess.Popen[str]) -> None:
    """End the process group `proc` leads (started with start_new_session) and reap `proc`."""
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    proc.communicate()


def run(cmd: list[str], cwd: Path | None = None, timeout: float = 120) -> str:
    """Run a tool to completion; its stdout, or ToolError with the command and all its output."""
    try:
        res = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired as e:
        raise ToolError(f"timed out after {timeout} s: {' '.join(cmd)}") from e
    if res.returncode != 0:
        raise ToolError(f"failed (exit {res.returncode}): {' '.join(cmd)}\n{res.stdout}{res.stderr}")
    return res.stdout


def run_timed(cmd: list[str], timeout: float, what: str) -> tuple[str, float]:
    """Run a program (an emulator, a test executable); (stdout + stderr, wall-clock seconds).

    A non-zero exit raises ToolError with the last 20 lines of the output."""
    t0 = time.monotonic()
    try:
        res = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired as e:
        raise ToolError(f"{what} did not finish within {timeout} s: {' '.join(cmd)}") from e
    seconds = time.monotonic() - t0
    out = res.stdout + res.stderr    # semihosting output may arrive on either
    if res.returncode != 0:
        tail = "\n".join(out.splitlines()[-20:])
        raise ToolError(f"{what} exited with status {res.returncode}: {' '.join(cmd)}\n{tail}")
    return out, seconds


def version(name: str) -> str:
    """The first line of `NAME --version`, made safe for Markdown and <!-- -->."""
    line = run([tool(name), "--version"]).splitlines()[0]
    return re.sub(r"-{2,}", "-", re.sub(r"[^\w .,()+:~/-]", "", line)).strip()


# -- shared libraries --------------------------------------------------------------------------
CACHE_ENV = "CFGEN_CACHE"  # the folder of compile_shared's libraries (the tests share one per run)
_CACHE: tempfile.TemporaryDirectory[str] | None = None


def cache_dir() -> Path:
    """Where compile_shared keeps its libraries: $CFGEN_CACHE (created if need be), else one temporary
    folder for this process (removed at its exit)."""
    global _CACHE
    wanted = os.environ.get(CACHE_ENV)
    if wanted:
        path = Path(wanted)
        path.mkdir(parents=True, exist_ok=True)
        return path
    if _CACHE is None:
        _CACHE = tempfile.TemporaryDirectory(prefix="cfgen-libs-")
    return Path(_CACHE.name)


def compile_shared(sources: list[Path], flags: list[str], out_dir: Path | None = None, timeout: float | None = None,
                   headers: tuple[Path, ...] = (), cwd: Path | None = None, what: str = "") -> Path:
    """The one place cfgen compiles a shared library: C `sources` (relative to `cwd` when given, so that no
    path of this machine is in the binary) with `flags`, into `out_dir` (default `cache_dir()`), named by the
    hash of the compiler, the flags but their -I folders, and the content of the sources and of the
    `headers` they include: the same inputs give the same file, compiled once. The library is written
    under a temporary name and renamed, so a concurrent build never sees a half-written file.
    ToolError (with the compiler's output) when it fails; SpecError naming `what` when it does not finish
    within `timeout` (default COMPILE_TIMEOUT), the compiler killed."""
    cc = host_cc()
    base = Path(cwd) if cwd is not None else Path()
    h = hashlib.sha256("\0".join([cc, *(f for f in flags if not f.startswith("-I"))]).encode())
    for src in (*sources, *headers):
        h.update(b"\0" + (base / src).read_bytes())
    lib = Path(out_dir or cache_dir()).resolve() / f"libcfgen_{h.hexdigest()[:20]}.so"
    if lib.exists():
        return lib
    tmp = lib.with_name(f".{lib.name}.{os.getpid()}.tmp")
    cmd = [cc, *flags, "-o", str(tmp), *map(str, sources), "-lm"]
    res = compile_c(cmd, what or str(sources[0]), timeout, cwd=cwd)
    if res.returncode != 0:
        tmp.unlink(missing_ok=True)
        raise ToolError(f"failed (exit {res.returncode}): {' '.join(cmd)}\n{res.stdout}{res.stderr}")
    os.replace(tmp, lib)
    return lib
