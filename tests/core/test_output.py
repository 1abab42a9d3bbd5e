"""Output folders never lose anything: whole or not at all, never over a user's files or through a link.

Faults are real: a forked child is SIGKILLed, or sent SIGINT, at each file-system call of a
build in turn; a full disk is an os.write that fails with ENOSPC; the command line is
interrupted with real SIGINTs while it imports, generates and writes.
"""

from __future__ import annotations

import errno
import fcntl
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from cfgen import generate
from cfgen.app import cli
from cfgen.core import interrupt, output
from cfgen.core.errors import SpecError

A = {"c.h": b"old header\n", "c.c": b"old code\n", "example/main.c": b"old main\n", "old_only.txt": b"gone\n"}
B = {"c.h": b"new header\n", "c.c": b"new code\n" * 100, "example/main.c": b"new main\n", "spec.json": b"{}\n"}
MUTATING = ("mkdir", "write", "fsync", "rename", "unlink", "rmdir")  # the os calls a build makes


def tree(d: Path) -> dict[str, object]:
    """Everything under d: file -> bytes, link -> ('link', target), folder -> 'dir'."""
    out: dict[str, object] = {}
    for p in sorted(d.rglob("*")):
        rel = p.relative_to(d).as_posix()
        out[rel] = ("link", os.readlink(p)) if p.is_symlink() else "dir" if p.is_dir() else p.read_bytes()
    return out


def as_built(files: dict[str, bytes]) -> dict[str, object]:
    want: dict[str, object] = {k: v for k, v in files.items()}
    want.update({k.rsplit("/", 1)[0]: "dir" for k in files if "/" in k})
    want[output.MANIFEST] = output.manifest(files)
    return want


def beside(target: Path) -> list[str]:
    return sorted(n for n in os.listdir(target.parent) if n != target.name)


@pytest.fixture
def built(tmp_path) -> Path:
    """A folder cfgen wrote (content A), alone in its parent."""
    target = tmp_path / "work" / "ctl"
    output.write_folder(A, target)
    assert tree(target) == as_built(A) and beside(target) == []
    return target


def user_folder(path: Path) -> dict[str, object]:
    """A user's own folder with the names cfgen writes."""
    (path / "example").mkdir(parents=True)
    for name in ("CMakeLists.txt", "README.md", "example/main.c"):
        (path / name).write_text(f"the user's own {name}\n")
    return tree(path)


# ---------------------------------------------------------------- rules

def test_rebuild_replaces_its_own_folder_whole(built):
    written = output.write_folder(B, built)
    assert tree(built) == as_built(B) and beside(built) == []  # old_only.txt is gone, nothing left over
    assert sorted(p.relative_to(built).as_posix() for p in written.files) == sorted(B)


@pytest.mark.parametrize("mask", [0o022, 0o077, 0o002])
def test_modes_follow_the_umask(tmp_path, mask):
    old = os.umask(mask)
    try:
        output.write_folder(B, tmp_path / "ctl")
    finally:
        os.umask(old)
    for p in [tmp_path / "ctl", *(tmp_path / "ctl").rglob("*")]:
        want = (0o777 if p.is_dir() else 0o666) & ~mask
        assert p.stat().st_mode & 0o777 == want, (p, oct(p.stat().st_mode))


def test_a_users_folder_is_refused_and_kept_aside_with_force(tmp_path):
    target = tmp_path / "mine"
    before = user_folder(target)
    with pytest.raises(SpecError, match="is not a folder cfgen made.*--force moves this one aside"):
        output.write_folder(B, target)
    assert tree(target) == before and beside(target) == []
    written = output.write_folder(B, target, force=True)
    assert tree(target) == as_built(B)
    assert tree(tmp_path / "mine.cfgen-kept-1") == before and beside(target) == ["mine.cfgen-kept-1"]
    assert "mine.cfgen-kept-1" in written.notes[0]


@pytest.mark.parametrize("change,reason", [
    (lambda d: (d / "notes.txt").write_text("mine"), "notes.txt is not a file cfgen wrote"),
    (lambda d: (d / "example" / "main.c").write_text("edited"), "example/main.c was changed after"),
    (lambda d: (d / "build").mkdir(), "build/ is not cfgen's"),
    (lambda d: (d / output.MANIFEST).write_text("{}"), "no valid .cfgen-manifest.json"),
])
def test_a_changed_cfgen_folder_is_refused(built, change, reason):
    change(built)
    before = tree(built)
    with pytest.raises(SpecError, match=reason):
        output.write_folder(B, built)
    assert tree(built) == before and beside(built) == []


def test_links_are_never_followed(tmp_path):
    victim = tmp_path / "victim"
    victim.mkdir()
    (victim / "main.c").write_text("victim's main\n")
    target = tmp_path / "ctl"
    output.write_folder(A, target)
    (target / "example" / "main.c").unlink()
    (target / "example").rmdir()
    (target / "example").symlink_to("../victim")  # DIR/example -> ../victim
    with pytest.raises(SpecError, match="example is a symbolic link"):
        output.write_folder(B, target)
    output.write_folder(B, target, force=True)
    assert (victim / "main.c").read_text() == "victim's main\n" and tree(target) == as_built(B)
    assert (tmp_path / "ctl.cfgen-kept-1" / "example").is_symlink()
    # a target that is a link, and a link planted where cfgen keeps its temporary folder
    (tmp_path / "link").symlink_to("victim")
    with pytest.raises(SpecError, match="is a symbolic link; cfgen never writes through one"):
        output.write_folder(B, tmp_path / "link", force=True)
    (tmp_path / ".ctl.cfgen-new-0000").symlink_to("victim")
    with pytest.raises(SpecError, match="not a folder cfgen can use"):
        output.write_folder(B, target)
    assert sorted(os.listdir(victim)) == ["main.c"] and (victim / "main.c").read_text() == "victim's main\n"


def test_special_targets_are_refused(tmp_path, monkeypatch):
    (tmp_path / "file").write_text("a file\n")
    with pytest.raises(SpecError, match="exists and is not a folder"):
        output.write_folder(B, tmp_path / "file", force=True)
    assert (tmp_path / "file").read_text() == "a file\n"
    home = tmp_path / "home"
    before = user_folder(home)
    monkeypatch.setenv("HOME", str(home))
    with pytest.raises(SpecError, match="is the home folder"):
        output.write_folder(B, home, force=True)
    monkeypatch.chdir(home / "example")
    for target in (home / "example", home, Path(".")):
        with pytest.raises(SpecError, match="is the current folder or holds it"):
            output.write_folder(B, target, force=True)
    assert tree(home) == before


def test_leftovers_of_a_killed_build_are_put_back_or_removed(built):
    parent = built.parent
    os.rename(built, parent / ".ctl.cfgen-old-1234abcd")  # killed between the two renames
    (parent / ".ctl.cfgen-new-5678abcd" / "example").mkdir(parents=True)
    (parent / ".ctl.cfgen-new-5678abcd" / output.PARTIAL).write_text("")  # killed while writing
    (parent / ".ctl.cfgen-new-5678abcd" / "c.h").write_text("half")
    (parent / ".ctl.cfgen-new-9abcdef0").mkdir()  # killed before the first file
    notes = output.prepare(built)
    assert tree(built) == as_built(A) and beside(built) == []
    assert [n.split()[0] for n in notes] == ["put", "removed", "removed"]
    # a leftover that a running build holds stops another build
    (parent / ".ctl.cfgen-new-0000").mkdir()
    fd = os.open(parent / ".ctl.cfgen-new-0000", os.O_RDONLY | os.O_DIRECTORY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        with pytest.raises(SpecError, match="another cfgen build is writing this folder now"):
            output.write_folder(B, built)
    finally:
        os.close(fd)
    assert tree(built) == as_built(A)


def test_leftover_names_that_are_not_cfgens_are_left_alone(built):
    """Issue #18: folders named like cfgen's temporary ones were removed, or renamed into the
    target's place, whoever they belonged to, and even by a build that was then refused."""
    parent = built.parent
    shutil.rmtree(built)
    users = {name: user_folder(parent / name) for name in (".ctl.cfgen-old-1234abcd", ".ctl.cfgen-new-5678abcd")}
    edited = parent / ".ctl.cfgen-old-00000000"  # cfgen's once, edited since
    output.write_folder(A, edited)
    (edited / "c.h").write_bytes(b"the user's edit\n")
    users[edited.name] = tree(edited)
    notes = output.prepare(built)
    assert not built.exists() and {n: tree(parent / n) for n in users} == users
    assert len(notes) == 3 and all(n.startswith("left ") and "not cfgen's to remove" in n for n in notes), notes
    assert any("c.h was changed after cfgen wrote it" in n for n in notes), notes
    output.write_folder(B, built)
    assert tree(built) == as_built(B) and {n: tree(parent / n) for n in users} == users


def test_notes_are_one_line_whatever_the_path(tmp_path):
    target = tmp_path / "a\nb"
    output.write_folder(A, target)
    (tmp_path / ".a\nb.cfgen-new-5678abcd").mkdir()
    notes = output.write_folder(B, target, force=True).notes + output.write_folder(B, target, force=True).notes
    (tmp_path / ".a\nb.cfgen-new-9abcdef0").mkdir()
    (target / "mine.txt").write_text("mine\n")
    notes += output.write_folder(A, target, force=True).notes
    assert len(notes) == 3 and all("\n" not in n and "a\\nb" in n for n in notes), notes


def test_a_refused_build_cleans_up_nothing(tmp_path):
    target = tmp_path / "ctl"
    before = user_folder(target)
    leftover = tmp_path / ".ctl.cfgen-new-5678abcd"
    output.write_folder(A, leftover)  # cfgen's own: a build that is not refused removes it
    with pytest.raises(SpecError, match="is not a folder cfgen made"):
        output.prepare(target)
    assert tree(target) == before and tree(leftover) == as_built(A)
    assert output.prepare(target, force=True) == [f"removed {leftover}, left by a build that was killed"]


# ---------------------------------------------------------------- faults

def test_a_full_disk_leaves_the_previous_build(built, monkeypatch):
    real_write = os.write
    for allowed in range(len(B) + 1):  # fail the 1st, 2nd, ... write, and the manifest's
        calls = []

        def write(fd, data, calls=calls, allowed=allowed):
            calls.append(fd)
            if len(calls) > allowed:
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
            return real_write(fd, data)

        monkeypatch.setattr(os, "write", write)
        with pytest.raises(SpecError, match="No space left on device.*left as it was"):
            output.write_folder(B, built)
        monkeypatch.setattr(os, "write", real_write)
        assert tree(built) == as_built(A) and beside(built) == [], allowed


def test_a_sigint_swallowed_by_a_library_still_stops_the_build(built, monkeypatch):
    monkeypatch.setattr(interrupt, "_installed", True)  # as in the command line
    monkeypatch.setattr(interrupt, "_seen", True)
    with pytest.raises(KeyboardInterrupt):
        output.write_folder(B, built)
    assert tree(built) == as_built(A) and beside(built) == []


def _in_child(target: Path, stop_at: int, how: signal.Signals) -> int:
    """Fork; the child builds B over `target` and sends itself `how` at its stop_at-th file-system
    call, as the command line does. The exit status: 0 built, 130 interrupted, -9 killed."""
    pid = os.fork()
    if pid == 0:  # the child: never returns into pytest
        code = 1
        try:
            interrupt.install()
            interrupt.start()
            count = [0]
            for name in MUTATING:
                real = getattr(os, name)

                def hooked(*args, real=real, **kwargs):
                    count[0] += 1
                    if count[0] == stop_at:
                        os.kill(os.getpid(), how)
                    return real(*args, **kwargs)

                setattr(os, name, hooked)
            try:
                output.write_folder(B, target)
                code = 0
            except KeyboardInterrupt:
                code = 130
        finally:
            os._exit(code)
    _, status = os.waitpid(pid, 0)
    return -os.WTERMSIG(status) if os.WIFSIGNALED(status) else os.WEXITSTATUS(status)


@pytest.mark.slow
def test_a_kill_at_any_point_leaves_one_build_whole(built):
    outcomes = []
    for stop_at in range(1, 200):
        rc = _in_child(built, stop_at, signal.SIGKILL)
        outcomes.append(rc)
        if rc == 0:
            break
        assert rc == -signal.SIGKILL
        state = tree(built) if built.exists() else None
        if state is None:  # killed between the renames: the previous build is whole, aside
            (old,) = [n for n in beside(built) if n.startswith(".ctl.cfgen-old-")]
            assert tree(built.parent / old) == as_built(A), stop_at
        else:
            assert state in (as_built(A), as_built(B)), stop_at
        notes = output.prepare(built)  # the next build cleans up
        assert tree(built) in (as_built(A), as_built(B)) and beside(built) == [], (stop_at, notes)
        output.write_folder(A, built)  # back to A for the next point
    assert outcomes[-1] == 0 and len(outcomes) > 20  # every call of a build was a kill point


@pytest.fixture
def sigint_deliverable():
    """These tests send real SIGINTs. A run that ignores SIGINT (a background job, `pytest &`) passes
    the ignoring on to every child, and cfgen rightly keeps it ignored (cfgen.core.interrupt.install):
    meanwhile this process takes Python's own handler, so its children start with SIGINT deliverable."""
    old = signal.getsignal(signal.SIGINT)
    if old is signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, old)


@pytest.mark.slow
def test_a_sigint_at_any_point_stops_cleanly(built, sigint_deliverable):
    seen = set()
    for stop_at in range(1, 200):
        rc = _in_child(built, stop_at, signal.SIGINT)
        seen.add(rc)
        want = as_built(A) if rc == 130 else as_built(B)
        assert rc in (0, 130) and tree(built) == want and beside(built) == [], (stop_at, rc)
        if rc != 130:
            output.write_folder(A, built)
        if rc == 0:
            break
    assert seen == {0, 130}


# ---------------------------------------------------------------- the command line

def cfgen(*args, cwd, **kw) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "cfgen", *map(str, args)], capture_output=True, text=True,
                          cwd=cwd, **kw)


@pytest.mark.slow
def test_cli_refuses_a_users_folder_then_force_keeps_it(tmp_path):
    target = tmp_path / "mine"
    before = user_folder(target)
    res = cfgen("build", "--order", 1, "--out", target, cwd=tmp_path)
    assert res.returncode == 2 and res.stdout == "" and len(res.stderr.splitlines()) == 1, res.stderr
    assert "is not a folder cfgen made" in res.stderr and tree(target) == before
    res = cfgen("build", "--order", 1, "--out", "mine", "--force", cwd=tmp_path,
                preexec_fn=lambda: os.umask(0o027))
    assert res.returncode == 0, res.stderr
    assert "cfgen: note: moved the folder that was at" in res.stderr and "wrote mine/order1.c" in res.stdout
    assert tree(tmp_path / "mine.cfgen-kept-1") == before
    assert (target / "order1.c").stat().st_mode & 0o777 == 0o640 and target.stat().st_mode & 0o777 == 0o750


def test_readme_python_example_refuses_a_users_folder(tmp_path, paper_spec):
    before = user_folder(tmp_path / "paper")
    with pytest.raises(SpecError):
        generate.build(paper_spec, tmp_path / "paper")
    assert tree(tmp_path / "paper") == before


def test_internal_errors_exit_1_in_one_line(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(generate, "generate", lambda *a, **k: 1 / 0)
    assert cli.main(["build", "--order", "1", "--out", str(tmp_path / "x")]) == 1
    err = capsys.readouterr().err
    assert err == ("cfgen: internal error (a bug in cfgen): ZeroDivisionError: division by zero "
                   "(rerun with CFGEN_DEBUG=1 for the traceback)\n")
    monkeypatch.setenv("CFGEN_DEBUG", "1")
    assert cli.main(["build", "--order", "1", "--out", str(tmp_path / "x")]) == 1
    err = capsys.readouterr().err
    assert "Traceback" in err and err.endswith("ZeroDivisionError: division by zero\n")
    assert not (tmp_path / "x").exists()


def test_a_missing_template_is_an_internal_error(tmp_path, monkeypatch, capsys):
    from cfgen.codegen import render

    monkeypatch.setitem(render.TEMPLATES, "extra.h", "no_such_template.j2")
    assert cli.main(["build", "--order", "1", "--out", str(tmp_path / "x")]) == 1
    assert "internal error (a bug in cfgen): TemplateNotFound: no_such_template.j2" in capsys.readouterr().err


def _numpy_loaded(pid: int) -> bool:
    try:
        return "numpy" in Path(f"/proc/{pid}/maps").read_text()
    except OSError:
        return False


@pytest.mark.slow
def test_sigint_during_imports_generation_and_writing(tmp_path, sigint_deliverable):
    """Eight real Ctrl-Cs, from the heavy imports (NumPy, CasADi) to the end of the build."""
    first = tmp_path / "first"
    assert cfgen("build", "--order", 1, "--dt", 0.002, "--out", first, cwd=tmp_path).returncode == 0
    old = tree(first)
    delays = [0.0, 0.1, 0.2, 0.3, 0.45, 0.6, 0.8, 1.2]  # after NumPy starts loading

    def one(i: int) -> tuple[int, str, dict]:
        target = tmp_path / f"t{i}"
        shutil.copytree(first, target, symlinks=True)  # not os.system: system() ignores SIGINT meanwhile
        p = subprocess.Popen([sys.executable, "-m", "cfgen", "build", "--order", "1", "--out", target],
                             cwd=tmp_path, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        while p.poll() is None and not _numpy_loaded(p.pid):
            time.sleep(0.002)
        time.sleep(delays[i])
        p.send_signal(signal.SIGINT)
        _, err = p.communicate()
        return p.returncode, err, tree(target)

    results: list = [None] * len(delays)
    threads = [threading.Thread(target=lambda i=i: results.__setitem__(i, one(i))) for i in range(len(delays))]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    new = cfgen("build", "--order", 1, "--out", tmp_path / "fresh", cwd=tmp_path)
    assert new.returncode == 0
    fresh = tree(tmp_path / "fresh")
    for i, (rc, err, state) in enumerate(results):
        assert rc in (0, 130), (delays[i], rc, err)
        if rc == 130:
            assert len(err.splitlines()) == 1 and err.startswith("cfgen: interrupted"), err
            assert state == old, (delays[i], err)
        else:
            assert state == fresh, delays[i]
    assert results[0][0] == 130  # a Ctrl-C as NumPy loads is caught: one line, no traceback
    assert not [n for n in os.listdir(tmp_path) if ".cfgen-" in n]


def _env_blocks_signals() -> bool:
    """GNU env (coreutils 8.31+) can start a program with a signal blocked, and /proc shows masks."""
    try:
        ok = subprocess.run(["env", "--block-signal=INT", "true"], capture_output=True).returncode == 0
    except OSError:
        return False
    return ok and Path("/proc/self/status").is_file()


@pytest.mark.slow
@pytest.mark.skipif(not _env_blocks_signals(), reason="needs GNU env --block-signal and /proc")
def test_sigint_from_the_first_instant_under_a_launcher_that_blocks_it(tmp_path, sigint_deliverable):
    """Issue #18: a SIGINT in the first 100 ms gave a traceback or killed cfgen. Before any of cfgen's
    code runs, SIGINT is the interpreter's; `env --block-signal=INT cfgen ...` (docs/output.md)
    blocks it before Python starts, and cfgen unblocks it once its handler is in: every SIGINT from
    0 to 200 ms after the block ends in one line and 130 (before, it stayed pending and the build
    finished with 0). The runs are benchmarks/sigint_start.py's."""
    import importlib.util

    from conftest import ROOT

    loader = importlib.util.spec_from_file_location("sigint_start", ROOT / "benchmarks" / "sigint_start.py")
    bench = importlib.util.module_from_spec(loader)
    loader.loader.exec_module(bench)
    command = ["env", "--block-signal=INT", sys.executable, "-m", "cfgen"]
    delays = [0.0, 0.0, 0.0, 0.002, 0.005, 0.01, 0.02, 0.04, 0.07, 0.1, 0.15, 0.2]
    ends: list = [None] * len(delays)
    for start in range(0, len(delays), 6):  # six at a time on a machine of two cores
        batch = [threading.Thread(target=lambda i=i: ends.__setitem__(i, bench.one(command, tmp_path / f"t{i}",
                                                                                  delays[i], blocked=True)))
                 for i in range(start, min(start + 6, len(delays)))]
        for t in batch:
            t.start()
        for t in batch:
            t.join()
    assert ends == ["interrupted"] * len(delays), list(zip(delays, ends, strict=True))
    assert not [n for n in os.listdir(tmp_path) if n.startswith("t") or ".cfgen-" in n]
