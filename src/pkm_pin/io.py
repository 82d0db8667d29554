"""File output helpers: every file pkm_pin writes is written atomically (temporary file in the
destination directory, fsync, rename, fsync of the directory).

A temporary file is named ``.<name>.<pid>.<random>.tmp``: it is removed on every failure path of
the writing process, and a later write to the same path removes those left by a process that no
longer exists (a ``kill -9`` in the middle of a write).
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable, Iterable
from pathlib import Path

from .exceptions import OutputPathError


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's live process
        return True
    return True


def _remove_stale_temps(path: Path) -> None:
    """Remove the temporary files of ``path`` whose writing process is gone."""
    for tmp in path.parent.glob(f".{path.name}.*.tmp"):
        parts = tmp.name[len(path.name) + 2:].split(".")
        if parts and parts[0].isdigit() and not _pid_alive(int(parts[0])):
            tmp.unlink(missing_ok=True)


def _fsync_dir(directory: Path) -> None:
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:  # pragma: no cover - a directory that cannot be opened (some platforms)
        return
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def atomic_write(path: str | Path, writer: Callable[[Path], None], suffix: str = "") -> Path:
    """Call ``writer(tmp_path)`` then rename the temporary file onto ``path``.

    The temporary file lives in the destination directory (same file system, so the rename is
    atomic); its data is fsynced before the rename and the directory after it. On any error it
    is removed and ``path`` is left as it was.
    """
    path = Path(path)
    directory = path.parent if str(path.parent) else Path(".")
    if not directory.is_dir():
        raise FileNotFoundError(f"cannot write {path}: directory {directory} does not exist")
    if path.is_dir():
        raise IsADirectoryError(f"cannot write {path}: it is a directory")
    _remove_stale_temps(path)
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.{os.getpid()}.", suffix=suffix + ".tmp",
                                   dir=directory)
    except OSError as exc:
        raise OSError(f"cannot write {path}: {exc.strerror}") from exc
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        writer(tmp_path)
        # mkstemp creates 0600; give the file the mode a plain open() would (umask applies).
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp_path, 0o666 & ~umask)
        with open(tmp_path, "rb+") as f:
            os.fsync(f.fileno())
        os.replace(tmp_path, path)
    except BaseException:
        tmp_path.unlink(missing_ok=True)
        raise
    _fsync_dir(directory)
    return path


def atomic_write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    return atomic_write(path, lambda p: p.write_text(text, encoding="utf-8"))


def atomic_write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically."""
    return atomic_write(path, lambda p: p.write_bytes(data))


def same_file(a: str | Path, b: str | Path) -> bool:
    """Whether two paths name one file: equal once resolved (symlinks, ``./x`` against ``x``,
    ``..``), or, when both exist, one inode (hard links, bind mounts, case-insensitive names)."""
    try:
        if Path(a).resolve() == Path(b).resolve():
            return True
    except (OSError, RuntimeError):  # a symlink loop: compare the inodes below
        pass
    try:
        return os.path.samefile(a, b)
    except (OSError, ValueError):  # one does not exist (yet), or a NUL in the name
        return False


def check_outputs(outputs: Iterable[tuple[str, str | Path | None]],
                  inputs: Iterable[tuple[str, str | Path | None]] = ()) -> None:
    """Refuse, before any work, outputs that cannot be written or would replace a file the
    command reads or writes otherwise.

    Args:
        outputs: (label, path) of each output the command will write ("--json", ...); None
            paths (an output not asked for) are skipped.
        inputs: (label, path) of each file it reads ("--gcode", "robot file", ...).

    Raises:
        OutputPathError: an output's directory does not exist, the output is a directory, is
            one of the inputs, or is another output (names both).
    """
    outs = [(label, Path(p)) for label, p in outputs if p is not None]
    ins = [(label, Path(p)) for label, p in inputs if p is not None]
    for k, (label, out) in enumerate(outs):
        parent = out.parent if str(out.parent) else Path(".")
        if not parent.is_dir():
            raise OutputPathError(f"{label} {out}: cannot be written: directory {parent} does "
                                  "not exist")
        if out.is_dir():
            raise OutputPathError(f"{label} {out}: cannot be written: it is a directory")
        for in_label, inp in ins:
            if same_file(out, inp):
                raise OutputPathError(f"{label} {out} is the input {in_label} {inp}: writing it "
                                      "would replace it; give another output path")
        for other_label, other in outs[:k]:
            if same_file(out, other):
                raise OutputPathError(f"{label} {out} and {other_label} {other} are the same "
                                      "file: the second would replace the first; give two "
                                      "paths")
