"""Writing a generated folder: whole or not at all, and never over anything that is not cfgen's.

The rules (user documentation: docs/output.md):
- The new folder is written in full into `.NAME.cfgen-new-XXXXXXXX` beside the target (same
  file system), then swapped in by renames: target -> `.NAME.cfgen-old-XXXXXXXX`, new ->
  target, then the old one is removed. A kill at any point leaves the previous output whole
  (at the target, or at the -old name until the next build puts it back) or the new one.
- Leftovers of a killed build are found at the start of the next one that is not refused: an
  -old folder is put back if the target is missing, the rest are removed, each with a note.
  Only cfgen's own are touched, by the test a target passes (`inspect`: empty, or cfgen's and
  unchanged) or as a folder a build was still writing (it holds `PARTIAL`, which the build
  removes before the swap); any other is left alone, with a note. A leftover that a running
  build holds (flock) stops the build with an error.
- `.cfgen-manifest.json` (the SHA-256 of every file) marks a folder as cfgen's. Only an
  absent folder, an empty one, or one of cfgen's whose files are all unchanged is replaced.
  Anything else (no manifest, an extra or edited file, a symbolic link) is refused; with
  force=True the folder is moved aside whole to `NAME.cfgen-kept-N` and kept.
- Nothing is ever followed or overwritten: files are created new (O_EXCL | O_NOFOLLOW) inside
  the fresh folder, with mode 0666 & ~umask (folders 0777 & ~umask). A target that is a
  symbolic link or not a folder, the home folder, the current folder (or one holding it) and
  a mount point are refused, force or not.
- SIGINT is held during the swap and handed on after it (the command line ignores it from the
  commit point on: the build is done); one that came earlier but was swallowed by a library
  stops the build at the swap (cfgen.core.interrupt).
"""

from __future__ import annotations

import fcntl
import hashlib
import json
import os
import secrets
import shutil
import signal
import stat
import threading
from collections.abc import Iterator, Mapping
from contextlib import contextmanager, suppress
from dataclasses import dataclass, field
from pathlib import Path

from cfgen.core import interrupt
from cfgen.core.errors import SpecError, one_line

MANIFEST = ".cfgen-manifest.json"
PARTIAL = ".cfgen-partial"  # an empty file: this temporary folder is one cfgen is still writing
GENERATOR = "cfgen"
_MANIFEST_MAX = 1 << 20  # bytes; a bigger file is not a manifest cfgen wrote


@dataclass
class Written:
    folder: Path
    files: list[Path]
    notes: list[str] = field(default_factory=list)  # leftovers cleaned, a folder moved aside


def manifest(files: Mapping[str, bytes]) -> bytes:
    digest = {name: hashlib.sha256(data).hexdigest() for name, data in files.items()}
    return (json.dumps({"generator": GENERATOR, "files": digest}, indent=1, sort_keys=True) + "\n").encode()


def write_files(files: Mapping[str, bytes], folder: Path) -> list[Path]:
    """Create each file (a relative name, '/' for subfolders) new in `folder`; never follows a link."""
    written = []
    for name, data in files.items():
        parts = name.split("/")
        if not name or any(p in ("", ".", "..") for p in parts):
            raise ValueError(f"not a plain relative file name: {name!r}")
        path = Path(folder)
        for part in parts[:-1]:
            path = path / part
            try:
                os.mkdir(path, 0o777)
            except FileExistsError:
                if not stat.S_ISDIR(os.lstat(path).st_mode):
                    raise
        path = path / parts[-1]
        _create(path, data)
        written.append(path)
    return written


def _create(path: Path, data: bytes) -> None:
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW | os.O_CLOEXEC, 0o666)
    try:
        view = memoryview(data)
        while view:
            view = view[os.write(fd, view):]
        os.fsync(fd)
    finally:
        os.close(fd)


def _fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY | os.O_DIRECTORY | os.O_CLOEXEC)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _lock(path: Path, target: Path) -> int:
    """Open the folder `path` (never through a link) and lock it, or say who holds it."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_DIRECTORY | os.O_NOFOLLOW | os.O_CLOEXEC)
    except OSError as exc:
        raise SpecError(str(path), f"is not a folder cfgen can use ({exc.strerror}); remove it") from None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        raise SpecError(str(target), "another cfgen build is writing this folder now") from None
    return fd


# ---------------------------------------------------------------- what is at the target

def inspect(target: Path) -> tuple[str, str]:
    """('absent' | 'empty' | 'cfgen' | 'foreign', why it is foreign); SpecError for a link or a file."""
    try:
        st = os.lstat(target)
    except FileNotFoundError:
        return "absent", ""
    if stat.S_ISLNK(st.st_mode):
        raise SpecError(str(target), "is a symbolic link; cfgen never writes through one (give the real path)")
    if not stat.S_ISDIR(st.st_mode):
        raise SpecError(str(target), "exists and is not a folder")
    with os.scandir(target) as it:
        if next(it, None) is None:
            return "empty", ""
    files = _read_manifest(target)
    if files is None:
        return "foreign", f"is not a folder cfgen made (no valid {MANIFEST})"
    reason = _changed(target, files)
    return ("foreign", reason) if reason else ("cfgen", "")


def missing(folder: Path) -> str | None:
    """The first file the folder's manifest lists that is not there (None: all there, or no manifest)."""
    files = _read_manifest(folder) or {}
    return next((name for name in sorted(files) if not (folder / name).is_file()), None)


def _read_manifest(folder: Path) -> dict[str, str] | None:
    try:
        fd = os.open(folder / MANIFEST, os.O_RDONLY | os.O_NOFOLLOW | os.O_CLOEXEC)
    except OSError:
        return None
    with os.fdopen(fd, "rb") as fh:
        raw = fh.read(_MANIFEST_MAX + 1)
    try:
        data = json.loads(raw) if len(raw) <= _MANIFEST_MAX else None
    except ValueError:
        return None
    if not isinstance(data, dict) or data.get("generator") != GENERATOR or not isinstance(data.get("files"), dict):
        return None
    files = data["files"]
    if not all(isinstance(k, str) and isinstance(v, str) for k, v in files.items()):
        return None
    return files


def _changed(root: Path, files: dict[str, str]) -> str | None:
    """The first entry of the folder that is not one of `files` as cfgen wrote it, or None."""
    dirs = {"/".join(name.split("/")[:i]) for name in files for i in range(1, name.count("/") + 1)}
    stack = [("", root)]
    while stack:
        rel, path = stack.pop()
        with os.scandir(path) as it:
            entries = sorted(it, key=lambda e: e.name)
        for e in entries:
            name = rel + e.name
            if e.is_symlink():
                return f"{name} is a symbolic link"
            if e.is_dir(follow_symlinks=False):
                if name not in dirs:
                    return f"{name}/ is not cfgen's"
                stack.append((name + "/", Path(e.path)))
            elif name == MANIFEST:
                continue
            elif name not in files or not e.is_file(follow_symlinks=False):
                return f"{name} is not a file cfgen wrote"
            elif _sha256(Path(e.path)) != files[name]:
                return f"{name} was changed after cfgen wrote it"
    return None


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW | os.O_CLOEXEC)
    with os.fdopen(fd, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 16), b""):
            h.update(block)
    return h.hexdigest()


def _refuse_special(target: Path) -> None:
    """Folders that are never swapped or moved aside, whatever they hold."""
    if not os.path.lexists(target):
        return
    real = os.path.realpath(target)
    try:
        cwd = os.path.realpath(os.getcwd())
    except OSError:
        cwd = None
    if cwd is not None and (cwd == real or cwd.startswith(real.rstrip("/") + "/")):
        raise SpecError(str(target), "is the current folder or holds it; build into a folder of its own")
    if real == os.path.realpath(os.path.expanduser("~")):
        raise SpecError(str(target), "is the home folder; build into a folder of its own")
    if os.path.ismount(target):
        raise SpecError(str(target), "is a mount point; build into a folder of its own")


# ---------------------------------------------------------------- leftovers of a killed build

def _remove(path: Path) -> None:
    """Remove the folder `path`, its marks (MANIFEST, PARTIAL) last: killed meanwhile, what is left
    is still cfgen's by `_not_cfgens` (files gone from a manifest's folder are fine)."""
    with os.scandir(path) as it:
        entries = sorted(it, key=lambda e: (e.name in (MANIFEST, PARTIAL), e.name))
    for e in entries:
        if e.is_dir(follow_symlinks=False):
            shutil.rmtree(e.path)
        else:
            os.unlink(e.path)
    os.rmdir(path)


def _temp_name(target: Path, kind: str) -> Path:
    return target.parent / f".{target.name}.cfgen-{kind}-{secrets.token_hex(4)}"


def _leftovers(target: Path) -> list[tuple[str, Path]]:
    """The temporary folders of earlier builds beside `target`: ('old' | 'new', path), -old first."""
    try:
        names = sorted(os.listdir(target.parent))
    except FileNotFoundError:
        return []
    return [(kind, target.parent / n) for kind in ("old", "new") for n in names
            if n.startswith(f".{target.name}.cfgen-{kind}-")]


def _not_cfgens(path: Path) -> str | None:
    """Why the leftover folder `path` is not cfgen's to remove or put back (None: it is)."""
    if os.path.lexists(path / PARTIAL):  # a build was writing it when it was killed
        return None
    kind, reason = inspect(path)
    return reason if kind == "foreign" else None


def _recover(target: Path) -> list[str]:
    """Put back or remove what a killed build left beside `target`; one note for each.

    Every leftover is locked and judged first: one that a running build holds stops this build
    before anything is changed, and one that is not cfgen's is left as it is."""
    fds: list[int] = []
    try:
        owned, notes = [], []
        for kind, path in _leftovers(target):
            fds.append(_lock(path, target))
            reason = _not_cfgens(path)
            if reason is None:
                owned.append((kind, path))
            else:
                notes.append(f"left {path} alone, not cfgen's to remove: {'it ' * reason.startswith('is ')}{reason}")
        for kind, path in owned:
            if kind == "old" and not os.path.lexists(target):
                os.rename(path, target)
                notes.append(f"put back {target}, left aside by a build that was killed while swapping")
            else:
                _remove(path)
                notes.append(f"removed {path}, left by a build that was killed")
        return notes
    finally:
        for fd in fds:
            os.close(fd)


def prepare(target: Path | str, force: bool = False) -> list[str]:
    """Everything that can refuse the target, before any work: SpecError, one line, nothing written.

    Cleans up after a killed build (returns the notes)."""
    target = Path(os.path.abspath(target))
    _refuse_special(target)
    kind, reason = inspect(target)  # refused: nothing beside it is touched either
    if kind == "foreign" and not force:
        raise SpecError(str(target), f"{reason}; cfgen replaces only a folder it made, unchanged "
                        f"(--force moves this one aside, whole, to {target.name}.cfgen-kept-N)")
    try:
        return [one_line(note) for note in _recover(target)]  # a path with a newline stays one line
    except OSError as exc:
        raise SpecError(str(target), f"cannot clean up after an earlier build: {exc.strerror}") from None


# ---------------------------------------------------------------- the build

@contextmanager
def _sigint_held(redeliver: bool) -> Iterator[None]:
    """Hold SIGINT off in the block; with redeliver, one that came goes to the previous handler after."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    got: list[int] = []
    previous = signal.signal(signal.SIGINT, lambda signum, frame: got.append(signum))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, signal.SIG_DFL if previous is None else previous)
        if got:
            interrupt.record()
    if got and redeliver and callable(previous):
        previous(signal.SIGINT, None)  # KeyboardInterrupt for Python's handler; cfgen's ignores it now


def write_folder(files: Mapping[str, bytes], target: Path | str, force: bool = False) -> Written:
    """Write `files` (name -> content) as the folder `target`, whole, by the rules above."""
    given, target = Path(target), Path(os.path.abspath(target))
    notes = prepare(target, force)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        tmp = _temp_name(target, "new")
        os.mkdir(tmp, 0o777)
    except OSError as exc:
        raise SpecError(str(target), f"cannot create the folder: {exc.strerror}") from None
    lock = _lock(tmp, target)
    try:
        try:
            _create(tmp / PARTIAL, b"")
            written = write_files(files, tmp)
            _create(tmp / MANIFEST, manifest(files))
            for d in {*(p.parent for p in written)} - {tmp}:
                _fsync_dir(d)
            os.unlink(tmp / PARTIAL)  # complete: from now on it passes `inspect` as cfgen's
            _fsync_dir(tmp)
        except OSError as exc:
            raise SpecError(str(target), f"cannot write the new files ({exc.strerror}); "
                            "the folder is left as it was") from None
        with _sigint_held(redeliver=True):
            if interrupt.stop_requested():  # a SIGINT that a library caught still stops the build here
                raise KeyboardInterrupt
            interrupt.commit()
            notes += _swap(tmp, target, force)
    except BaseException:
        with _sigint_held(redeliver=False), suppress(OSError):
            _remove(tmp)
        raise
    finally:
        os.close(lock)
    return Written(given, [given / p.relative_to(tmp) for p in written], [one_line(note) for note in notes])


def _swap(tmp: Path, target: Path, force: bool) -> list[str]:
    """Put the complete folder `tmp` at `target` (called with SIGINT held)."""
    kind, reason = inspect(target)  # again: the folder may have changed while cfgen worked
    try:
        if kind == "absent":
            os.rename(tmp, target)
            _fsync_dir(target.parent)
            return []
        if kind == "foreign":
            if not force:
                raise SpecError(str(target), f"{reason} (it changed while cfgen worked); left as it was")
            kept = _kept_name(target)
            os.rename(target, kept)
            _rename_or_undo(tmp, target, kept)
            return [f"moved the folder that was at {target} aside, whole, to {kept}"]
        old = _temp_name(target, "old")
        held = _lock(target, target)  # the lock stays with the folder through the rename
        try:
            os.rename(target, old)
            _rename_or_undo(tmp, target, old)
        finally:
            os.close(held)
    except OSError as exc:
        raise SpecError(str(target), f"cannot put the new folder in place ({exc.strerror}); "
                        "the folder is left as it was") from None
    try:
        _remove(old)
    except OSError as exc:
        return [f"could not remove the previous build {old} ({exc.strerror}); the next build will"]
    return []


def _rename_or_undo(tmp: Path, target: Path, aside: Path) -> None:
    try:
        os.rename(tmp, target)
    except BaseException:
        os.rename(aside, target)
        raise
    _fsync_dir(target.parent)


def _kept_name(target: Path) -> Path:
    n = 1
    while os.path.lexists(kept := target.with_name(f"{target.name}.cfgen-kept-{n}")):
        n += 1
    return kept
