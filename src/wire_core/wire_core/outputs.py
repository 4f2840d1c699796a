"""The one output policy: every file or folder a command or an API function writes goes through it.

- **Claimed before any work.** A command names its targets first (``Outputs.file``,
  ``Outputs.folder``, ``Outputs.recording``); a target that cannot be had is refused then, in one
  line naming the option and the path, and nothing is written.
- **Nothing is replaced unless asked.** An existing file is refused, unless the command was given
  ``--overwrite`` (``overwrite=True`` in Python): then it is replaced once the new one is complete.
  A recording (a bag) is never replaced: recorded data is not lost by a typo.
- **The kind must fit.** A folder where a file is meant, or a file where a folder is meant, is
  refused, ``--overwrite`` or not; so is a place that cannot be written (a parent that is a file, a
  folder without write permission). Missing parent folders are created.
- **Atomic.** Each file is written to a temporary sibling (``.NAME.partial-PID``) and renamed onto
  its target once complete, every file of a command after the last one is written: an interrupted
  command leaves the old file or the new one, never half of one. Without ``--overwrite`` the rename
  is a hard link that fails if the target appeared meanwhile, so even a race replaces nothing.
"""

from contextlib import contextmanager
import os
from pathlib import Path
import sys

from .validation import ConfigError, filesystem_path, instance

OVERWRITE_FLAG = "--overwrite"
# bytes a name may have: the file system's 255, less the temporary sibling's ".NAME.partial-PID" additions
NAME_MAX = 255 - len("..partial-") - 7


@contextmanager
def _os_errors(option: str, path):
    """A path the system cannot look at (a loop of links, a folder it may not enter, ...) is
    refused in one line, not a traceback."""
    try:
        yield
    except OSError as error:
        raise ConfigError(f"{option}: {path}: {error.strerror or error}") from None


def _first_existing(path: Path) -> Path:
    """The path itself or its nearest existing ancestor."""
    for candidate in (path, *path.parents):
        if candidate.exists() or candidate.is_symlink():
            return candidate
    return Path(".")


class Outputs:
    """The files and folders one command writes: claimed (checked) before any work, written
    atomically, renamed onto their targets together by ``commit``. As a context manager
    (``with outputs:``) it commits when the block ends normally and removes the temporary files
    however it ends.

    ``flag`` is how the caller asks to replace, named in refusals: ``--overwrite`` on the command
    line, ``overwrite=True`` in Python."""

    def __init__(self, overwrite: bool = False, flag: str = OVERWRITE_FLAG):
        self.overwrite = instance(flag.lstrip("-").split("=")[0], overwrite, bool, "True or False")
        self.flag = flag
        self.claims = {}      # absolute target -> option that named it
        self.pending = []     # (temporary file, target) written, not yet renamed

    # -- claiming -------------------------------------------------------------------------------

    def _claim(self, option: str, path) -> Path:
        path = filesystem_path(option, path)
        too_long = [part for part in path.parts if len(os.fsencode(part)) > NAME_MAX]
        if too_long:
            raise ConfigError(f"{option}: {path}: a name longer than {NAME_MAX} bytes ({len(os.fsencode(too_long[0]))})")
        key = path.absolute()
        if key in self.claims and self.claims[key] != option:
            raise ConfigError(f"{option}: {path} is also the output of {self.claims[key]}")
        self.claims[key] = option
        ancestor = _first_existing(path.absolute().parent)
        if not ancestor.is_dir():
            raise ConfigError(f"{option}: {path}: {ancestor} is a file, not a folder")
        if not os.access(ancestor, os.W_OK | os.X_OK):
            raise ConfigError(f"{option}: {path}: cannot write in {ancestor} (permission denied)")
        return path

    def file(self, option: str, path) -> Path:
        """Claim a file target."""
        with _os_errors(option, path):
            return self._file(option, path)

    def _file(self, option: str, path) -> Path:
        path = self._claim(option, path)
        if path.is_dir():
            raise ConfigError(f"{option}: {path} is a folder; name a file")
        if path.exists() or path.is_symlink():
            if not self.overwrite:
                raise ConfigError(f"{option}: {path} exists already; name another, or give {self.flag} "
                                  "to replace it")
            if not os.access(path.parent, os.W_OK | os.X_OK):
                raise ConfigError(f"{option}: {path}: cannot replace it (permission denied)")
        return path

    def folder(self, option: str, path) -> Path:
        """Claim a folder the command fills (created if missing). One that holds files already is
        refused, unless ``overwrite``: its files of the same names are then replaced, the others
        kept."""
        with _os_errors(option, path):
            return self._folder(option, path)

    def _folder(self, option: str, path) -> Path:
        path = self._claim(option, path)
        if path.exists() and not path.is_dir():
            raise ConfigError(f"{option}: {path} is a file; name a folder")
        if path.is_dir():
            if not os.access(path, os.W_OK | os.X_OK):
                raise ConfigError(f"{option}: {path}: cannot write in it (permission denied)")
            if any(path.iterdir()) and not self.overwrite:
                raise ConfigError(f"{option}: {path} exists already and holds files; name another, or give "
                                  f"{self.flag} to write into it")
        return path

    def recording(self, option: str, path) -> Path:
        """Claim a new recording (a bag folder): one that exists is refused, always."""
        with _os_errors(option, path):
            return self._recording(option, path)

    def _recording(self, option: str, path) -> Path:
        path = self._claim(option, path)
        if path.exists() or path.is_symlink():
            raise ConfigError(f"{option}: {path} exists already; name a new bag or remove that one")
        return path

    # -- writing --------------------------------------------------------------------------------

    def temporary(self, target) -> Path:
        """A temporary sibling of a claimed target, to be renamed onto it by ``commit``; the
        caller (or a library: a figure's savefig, a recording stream) writes it."""
        target = Path(target)
        option = self.claims.get(target.absolute()) or self.claims.get(target.absolute().parent)
        if option is None:
            raise ConfigError(f"{target}: written without being claimed first (outputs.Outputs)")
        with _os_errors(option, target):   # a place the claim could not tell from a good one (/proc)
            target.parent.mkdir(parents=True, exist_ok=True)
            scratch = target.with_name(f".{target.name}.partial-{os.getpid()}")
            scratch.touch()
        self.pending.append((scratch, target))
        return scratch

    def write(self, target, content, **savefig_options) -> Path:
        """Write ``content`` for ``target``: text, bytes, or anything with a ``savefig`` (a
        matplotlib figure, in the format of the target's suffix, with ``savefig_options`` such as
        dpi). Renamed by ``commit``."""
        scratch = self.temporary(target)
        with _os_errors(self.claims.get(Path(target).absolute(), "--out"), target):   # a full disk, say
            if isinstance(content, str):
                scratch.write_text(content, encoding="utf-8")
            elif isinstance(content, (bytes, bytearray)):
                scratch.write_bytes(content)
            else:
                content.savefig(scratch, format=Path(target).suffix.lstrip(".") or "png", **savefig_options)
                pyplot = sys.modules.get("matplotlib.pyplot")
                if pyplot is not None:
                    pyplot.close(content)
        return Path(target)

    def commit(self) -> list[Path]:
        """Rename every written file onto its target (a hard link when nothing may be replaced: it
        fails if the target appeared meanwhile); returns the targets."""
        done = []
        try:
            for scratch, target in self.pending:
                if self.overwrite:
                    os.replace(scratch, target)
                else:
                    try:
                        os.link(scratch, target)
                    except FileExistsError:
                        raise ConfigError(f"{self.claims.get(target.absolute(), target)}: {target} appeared "
                                          "while the command ran; nothing was replaced") from None
                    os.unlink(scratch)
                done.append(target)
        finally:
            self.discard()
        return done

    def discard(self) -> None:
        """Remove the temporary files not renamed (an interrupted or failed command)."""
        for scratch, _ in self.pending:
            try:
                scratch.unlink()
            except FileNotFoundError:
                pass
        self.pending = []

    def __enter__(self) -> "Outputs":
        return self

    def __exit__(self, kind, _error, _trace) -> None:
        if kind is None:
            self.commit()
        else:
            self.discard()


def write_file(path, content, overwrite: bool = False, option: str = "path", flag: str = "overwrite=True") -> Path:
    """One file by the policy (the API's writers): refused if it exists unless ``overwrite``."""
    with Outputs(overwrite, flag) as outputs:
        outputs.write(outputs.file(option, path), content)
    return Path(path)
