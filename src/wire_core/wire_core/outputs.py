"""The one output policy: every file or folder a command or an API function writes goes through it.

- **Claimed before any work.** A command names its targets first (``Outputs.file``,
  ``Outputs.folder``, ``Outputs.recording``); a target that cannot be had is refused then, in one
  line naming the option and the path, and nothing is written.
- **Nothing is replaced unless asked.** An existing file is refused, unless the command was given
  ``--overwrite`` (``overwrite=True`` in Python): then it is replaced once the new one is complete.
  A recording (a bag) is never replaced: recorded data is not lost by a typo.
- **An input is never an output.** A target that is one of the command's inputs (by real path,
  after links) or lies inside an input folder is refused, ``--overwrite`` or not; so is any target
  inside a bag (a folder holding rosbag2's metadata.yaml or its ``NAME_N.mcap`` files, or the new
  recording this command claimed) and any MCAP file (a lone file is a bag of its own).
- **The kind must fit.** A folder where a file is meant, or a file where a folder is meant, is
  refused, ``--overwrite`` or not.
- **The place itself is tried at claim time.** Missing parent folders are made and the target's
  temporary sibling is created then (a folder target is made), so that a place that cannot be
  written (a parent that is a file, a folder without write permission, /proc, as root too) is
  refused before the work. A command that fails or is interrupted removes what its claims made.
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
# the formats matplotlib's savefig writes (tests/test_outputs.py checks them against matplotlib's own list)
FIGURE_SUFFIXES = (".png", ".pdf", ".svg", ".svgz", ".eps", ".ps", ".jpg", ".jpeg", ".tif", ".tiff", ".webp",
                   ".pgf", ".raw", ".rgba", ".avif")
YAML_SUFFIXES = (".yaml", ".yml")
MCAP_MAGIC = b"\x89MCAP0\r\n"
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


@contextmanager
def _place_tried(option: str, path):
    """Making a claim's folders and temporary file: a place where that fails (/proc, a read-only
    file system, a folder without permission, as root too) is refused in one line."""
    try:
        yield
    except OSError as error:
        raise ConfigError(f"{option}: {path}: cannot write there ({error.strerror or error})") from None


def _first_existing(path: Path) -> Path:
    """The path itself or its nearest existing ancestor."""
    for candidate in (path, *path.parents):
        if candidate.exists() or candidate.is_symlink():
            return candidate
    return Path(".")


def is_bag_folder(folder: Path) -> bool:
    """A rosbag2 bag's folder: it holds metadata.yaml, or storage files named as rosbag2 names
    them (``FOLDER_N.mcap``: a recording not yet closed)."""
    return folder.is_dir() and ((folder / "metadata.yaml").is_file()
                                or any(name.removeprefix(f"{folder.name}_").removesuffix(".mcap").isdigit()
                                       for name in os.listdir(folder) if name.endswith(".mcap")))


def is_mcap_file(path: Path) -> bool:
    """A file that starts with MCAP's magic bytes."""
    try:
        with open(path, "rb") as stream:
            return stream.read(len(MCAP_MAGIC)) == MCAP_MAGIC
    except OSError:
        return False


class Outputs:
    """The files and folders one command writes: claimed (checked) before any work, written
    atomically, renamed onto their targets together by ``commit``. As a context manager
    (``with outputs:``) it commits when the block ends normally and removes the temporary files
    however it ends.

    ``flag`` is how the caller asks to replace, named in refusals: ``--overwrite`` on the command
    line, ``overwrite=True`` in Python."""

    def __init__(self, overwrite: bool = False, flag: str = OVERWRITE_FLAG, inputs=()):
        self.overwrite = instance(flag.lstrip("-").split("=")[0], overwrite, bool, "True or False")
        self.flag = flag
        self.inputs = {}      # real path of an input -> the path as the user gave it
        self.claims = {}      # absolute target -> option that named it
        self.recordings = {}  # real path of a claimed new bag folder -> option that named it
        self.scratch = {}     # absolute target -> its temporary sibling, created at claim time
        self.made = []        # folders the claims created, in the order they were made
        self.recording_files = set()   # absolute targets of recording_file: replaced, always
        self.pending = []     # (temporary file, target) written, not yet renamed
        for path in inputs:
            self.read(path)

    def read(self, path) -> None:
        """Note an input of the command: no output may be it or lie inside it."""
        self.inputs[Path(os.path.realpath(path))] = path

    # -- claiming -------------------------------------------------------------------------------

    def _claim(self, option: str, path, kind: str) -> Path:
        path = filesystem_path(option, path)
        too_long = [part for part in path.parts if len(os.fsencode(part)) > NAME_MAX]
        if too_long:
            raise ConfigError(f"{option}: {path}: a name longer than {NAME_MAX} bytes ({len(os.fsencode(too_long[0]))})")
        key = path.absolute()
        if key in self.claims and self.claims[key] != option:
            raise ConfigError(f"{option}: {path} is also the output of {self.claims[key]}")
        ancestor = _first_existing(key.parent)
        if not ancestor.is_dir():
            raise ConfigError(f"{option}: {path}: {ancestor} is a file, not a folder")
        self._refuse_inputs_and_bags(option, path, kind)
        if not os.access(ancestor, os.W_OK | os.X_OK):
            raise ConfigError(f"{option}: {path}: cannot write in {ancestor} (permission denied)")
        self.claims[key] = option
        return path

    def _refuse_inputs_and_bags(self, option: str, path: Path, kind: str) -> None:
        """An input, a place inside an input or inside a bag, an MCAP file: never an output."""
        real = Path(os.path.realpath(path))
        for source, given in self.inputs.items():
            if real == source:
                raise ConfigError(f"{option}: {path} is an input of this command; name another {kind}")
            if source in real.parents:
                raise ConfigError(f"{option}: {path} is inside {given}, an input of this command; name a path "
                                  "outside it")
        for folder, claimed_by in self.recordings.items():
            if folder in real.parents or (kind == "bag" and real in folder.parents):
                raise ConfigError(f"{option}: {path} would be inside the bag of {claimed_by}; name a path "
                                  "outside it")
        for folder in (real, *real.parents) if kind == "folder" else real.parents:
            if folder.exists():
                if is_bag_folder(folder):
                    raise ConfigError(f"{option}: {path} is inside the bag {folder}; a bag's files are never "
                                      "replaced or added to: name a path outside it")
                break
        if kind == "bag":
            for claimed, claimed_by in self.claims.items():
                if real in Path(os.path.realpath(claimed)).parents:
                    raise ConfigError(f"{option}: {path} would hold {claimed}, the output of {claimed_by}")
        if kind == "file" and is_mcap_file(real):
            raise ConfigError(f"{option}: {path} is an MCAP file (a recording): it is never replaced; name "
                              "another file")

    def _make_parents(self, folder: Path) -> None:
        """Make ``folder`` and its missing parents, noting each one made (``discard`` removes them)."""
        missing = [parent for parent in (folder, *folder.parents) if not parent.exists()]
        for parent in reversed(missing):
            parent.mkdir()
            self.made.append(parent)

    def _try_place(self, option: str, path: Path, folder: Path, keep: bool) -> Path:
        """Make ``folder`` (the target's or its parent) and a temporary file in it: the target's
        sibling that ``temporary`` hands out (``keep``), or a probe removed at once."""
        name = f".{path.name}.partial-{os.getpid()}" if folder != path.absolute() else f".partial-{os.getpid()}"
        with _place_tried(option, path):
            self._make_parents(folder)
            scratch = folder / name
            scratch.touch()
            if keep:
                self.scratch[path.absolute()] = scratch
            else:
                scratch.unlink()
        return path

    def file(self, option: str, path, suffixes: tuple = ()) -> Path:
        """Claim a file target: its parents made and its temporary sibling created now. ``suffixes``:
        the names it may end with (FIGURE_SUFFIXES, YAML_SUFFIXES), checked case-blind."""
        with _os_errors(option, path):
            path = self._file(option, path)
        if suffixes and path.suffix.lower() not in suffixes:
            raise ConfigError(f"{option}: {path}: must end in one of {' '.join(suffixes)} "
                              f"(got {repr(path.suffix) if path.suffix else 'no suffix'})")
        return self._try_place(option, path, path.absolute().parent, keep=True)

    def _file(self, option: str, path) -> Path:
        path = self._claim(option, path, "file")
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
        """Claim a folder the command fills, made now if missing. One that holds files already is
        refused, unless ``overwrite``: its files of the same names are then replaced, the others
        kept."""
        with _os_errors(option, path):
            path = self._folder(option, path)
        return self._try_place(option, path, path.absolute(), keep=False)

    def _folder(self, option: str, path) -> Path:
        path = self._claim(option, path, "folder")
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
        """Claim a new recording (a bag folder, which its writer makes): one that exists is refused,
        always; its parents are made now, and tried with a temporary file."""
        with _os_errors(option, path):
            path = self._recording(option, path)
        self._try_place(option, path, path.absolute().parent, keep=False)
        self.recordings[Path(os.path.realpath(path))] = option
        return path

    def _recording(self, option: str, path) -> Path:
        path = self._claim(option, path, "bag")
        if path.exists() or path.is_symlink():
            raise ConfigError(f"{option}: {path} exists already; name a new bag (the recorder makes its folder) "
                              "or remove that one")
        return path

    def recording_file(self, option: str, path) -> Path:
        """Claim a file of the recording this process writes (its metadata.yaml), replaced
        atomically: the one file allowed inside a bag's folder."""
        path = filesystem_path(option, path)
        self.claims[path.absolute()] = option
        self.recording_files.add(path.absolute())
        return self._try_place(option, path, path.absolute().parent, keep=True)

    # -- writing --------------------------------------------------------------------------------

    def temporary(self, target) -> Path:
        """A temporary sibling of a claimed target, to be renamed onto it by ``commit``; the
        caller (or a library: a figure's savefig, a recording stream) writes it."""
        target = Path(target)
        scratch = self.scratch.pop(target.absolute(), None)
        if scratch is None:
            raise ConfigError(f"{target}: written without being claimed first, or twice (outputs.Outputs)")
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
        fails if the target appeared meanwhile); returns the targets. The folders made are kept, and
        the temporary files of targets not written are removed."""
        done = []
        try:
            for scratch, target in self.pending:
                if self.overwrite or target.absolute() in self.recording_files:
                    os.replace(scratch, target)
                else:
                    try:
                        os.link(scratch, target)
                    except FileExistsError:
                        raise ConfigError(f"{self.claims.get(target.absolute(), target)}: {target} appeared "
                                          "while the command ran; nothing was replaced") from None
                    os.unlink(scratch)
                done.append(target)
            self.made = []
        finally:
            self.discard()
        return done

    def discard(self) -> None:
        """Remove the temporary files not renamed and, unless committed, the folders the claims made
        that are still empty (an interrupted or failed command leaves what was there before)."""
        for scratch in [*(scratch for scratch, _ in self.pending), *self.scratch.values()]:
            try:
                scratch.unlink()
            except FileNotFoundError:
                pass
        self.pending, self.scratch = [], {}
        for folder in reversed(self.made):
            try:
                folder.rmdir()
            except OSError:   # not empty (a log the command wrote), or gone
                pass
        self.made = []

    def __enter__(self) -> "Outputs":
        return self

    def __exit__(self, kind, _error, _trace) -> None:
        if kind is None:
            self.commit()
        else:
            self.discard()


def write_file(path, content, overwrite: bool = False, option: str = "path", flag: str = "overwrite=True",
               inputs=()) -> Path:
    """One file by the policy (the API's writers): refused if it exists unless ``overwrite``, or if
    it is one of ``inputs``."""
    with Outputs(overwrite, flag, inputs) as outputs:
        outputs.write(outputs.file(option, path), content)
    return Path(path)
