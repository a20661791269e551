"""FMU archives: checked, safe extraction into a temporary folder that is removed afterwards, or
read in place where only the model description is needed."""

from __future__ import annotations

import io
import shutil
import tempfile
import weakref
import zipfile
from pathlib import Path, PurePosixPath
from typing import IO

from blocks.errors import CosimError

__all__ = ["ExtractedFmu", "FmuError", "ZippedFmu", "safe_members"]


class FmuError(CosimError):
    """An FMU that cannot be used as asked; names the file and, where it applies, the variable."""

    def __init__(self, message: str, variable: str | None = None, hint: str = "") -> None:
        self.variable = variable
        self.hint = hint
        super().__init__(message + (f"\n  {hint}" if hint else ""))


def safe_members(archive: zipfile.ZipFile, path: Path, kind: str = "FMU") -> list[zipfile.ZipInfo]:
    """The archive's members, refusing any that would leave the folder it is extracted to or is
    a symbolic link (``kind`` names the archive in the message)."""
    members = []
    for info in archive.infolist():
        name = info.filename
        parts = PurePosixPath(name.replace("\\", "/")).parts
        if name.startswith(("/", "\\")) or (parts and (":" in parts[0] or ".." in parts)):
            raise FmuError(f"{path}: refusing to extract '{name}': the path leaves the {kind}'s folder")
        if (info.external_attr >> 16) & 0o170000 == 0o120000:
            raise FmuError(f"{path}: refusing to extract '{name}': symbolic links are not allowed in an {kind}")
        members.append(info)
    return members


def _checked_path(path: str | Path) -> Path:
    path = Path(path)
    if not path.exists():
        raise FmuError(f"{path}: no such FMU file")
    if path.is_dir() or not zipfile.is_zipfile(path):
        raise FmuError(f"{path}: not an FMU (an FMU is a ZIP archive)")
    return path


_DESCRIPTION = "modelDescription.xml"


class ExtractedFmu:
    """An FMU extracted into a fresh temporary folder; ``close()`` (or garbage collection)
    removes the folder."""

    def __init__(self, path: str | Path) -> None:
        self.path = _checked_path(path)
        self.folder = Path(tempfile.mkdtemp(prefix="cosim-fmu-"))
        self._finalizer = weakref.finalize(self, shutil.rmtree, self.folder, True)
        try:
            with zipfile.ZipFile(self.path) as archive:
                root = self.folder.resolve()
                for info in safe_members(archive, self.path):
                    target = (self.folder / info.filename).resolve()
                    if root not in target.parents and target != root:
                        raise FmuError(f"{self.path}: refusing to extract '{info.filename}': "
                                       "the path leaves the FMU's folder")
                    archive.extract(info, self.folder)
        except zipfile.BadZipFile as exc:
            self.close()
            raise FmuError(f"{self.path}: damaged ZIP archive: {exc}") from None
        except BaseException:
            self.close()
            raise
        if not (self.folder / _DESCRIPTION).is_file():
            self.close()
            raise FmuError(f"{self.path}: not an FMU: no modelDescription.xml in the archive")

    @property
    def description_file(self) -> str:
        """What fmpy's ``read_model_description`` reads: the extracted XML."""
        return str(self.folder / _DESCRIPTION)

    def open_description(self) -> IO[bytes]:
        return open(self.folder / _DESCRIPTION, "rb")

    def platforms(self) -> list[str]:
        binaries = self.folder / "binaries"
        return sorted(p.name for p in binaries.iterdir() if p.is_dir()) if binaries.is_dir() else []

    def close(self) -> None:
        self._finalizer()

    @property
    def closed(self) -> bool:
        return not self._finalizer.alive


class ZippedFmu:
    """An FMU read in place, unextracted: its model description and the platforms it has
    binaries for, which is all an interface needs (``cosim inspect``, the SSP importer and
    exporter; a block that runs the FMU extracts it once itself)."""

    def __init__(self, path: str | Path) -> None:
        self.path = _checked_path(path)
        try:
            with zipfile.ZipFile(self.path) as archive:
                self._names = [info.filename.replace("\\", "/") for info in safe_members(archive, self.path)]
        except zipfile.BadZipFile as exc:
            raise FmuError(f"{self.path}: damaged ZIP archive: {exc}") from None
        if _DESCRIPTION not in self._names:
            raise FmuError(f"{self.path}: not an FMU: no modelDescription.xml in the archive")

    @property
    def description_file(self) -> str:
        """What fmpy's ``read_model_description`` reads: the archive itself."""
        return str(self.path)

    def open_description(self) -> IO[bytes]:
        with zipfile.ZipFile(self.path) as archive:
            return io.BytesIO(archive.read(_DESCRIPTION))

    def platforms(self) -> list[str]:
        return sorted({parts[1] for parts in (n.split("/") for n in self._names)
                       if len(parts) > 2 and parts[0] == "binaries" and parts[1]})

    def close(self) -> None:
        """Nothing was extracted; here so that either kind can be closed alike."""
