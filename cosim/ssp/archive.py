"""SSP archives (``.ssp``: a ZIP with ``SystemStructure.ssd`` at its root) and unpacked SSP
folders, opened under the rules FMU archives follow: no member path leaves the archive, no
symbolic links, and nothing inside is executed; FMUs are only referenced by relative paths that
stay inside it."""

from __future__ import annotations

import re
import shutil
import tempfile
import weakref
import zipfile
from pathlib import Path, PurePosixPath
from urllib.parse import unquote, urlparse

from blocks.errors import CosimError
from fmu.importing.archive import FmuError, safe_members

__all__ = ["SspArchive", "SspError"]

DEFAULT_SSD = "SystemStructure.ssd"


class SspError(CosimError):
    """An SSP that cannot be used: names the archive, the file inside it and, where known, the line."""


class SspArchive:
    """The SSP at ``path`` (a ``.ssp`` ZIP or a folder), readable as files under ``root``."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self._finalizer = None
        if self.path.is_dir():
            self.root = self.path.resolve()
            for item in self.root.rglob("*"):
                if item.is_symlink():
                    raise SspError(f"{self.path}: refusing '{item.relative_to(self.root)}': "
                                   "symbolic links are not allowed in an SSP")
        elif not self.path.exists():
            raise SspError(f"{self.path}: no such SSP file")
        elif not zipfile.is_zipfile(self.path):
            raise SspError(f"{self.path}: not an SSP (an SSP is a ZIP archive with SystemStructure.ssd)")
        else:
            folder = Path(tempfile.mkdtemp(prefix="cosim-ssp-"))
            self._finalizer = weakref.finalize(self, shutil.rmtree, folder, True)
            self.root = folder.resolve()
            try:
                with zipfile.ZipFile(self.path) as archive:
                    for info in safe_members(archive, self.path, "SSP"):
                        target = (folder / info.filename).resolve()
                        if self.root not in target.parents and target != self.root:
                            raise SspError(f"{self.path}: refusing to extract '{info.filename}': "
                                           "the path leaves the SSP's folder")
                        archive.extract(info, folder)
            except FmuError as exc:
                self.close()
                raise SspError(str(exc)) from None
            except zipfile.BadZipFile as exc:
                self.close()
                raise SspError(f"{self.path}: damaged ZIP archive: {exc}") from None
        if not (self.root / DEFAULT_SSD).is_file():
            self.close()
            raise SspError(f"{self.path}: no {DEFAULT_SSD} at the archive's root (SSP 1.0, section 7: "
                           "every SSP has one)")

    def label(self, member: Path | str) -> str:
        """``archive!member``, as errors name a file inside the SSP."""
        member = Path(member)
        inner = member.relative_to(self.root) if member.is_absolute() else member
        return f"{self.path}!{PurePosixPath(inner)}"

    def resolve(self, uri: str, relative_to: Path, where: str) -> Path:
        """The file a ``source`` URI of the document ``relative_to`` names, inside the SSP;
        ``where`` (file:line) is named if it is refused."""
        parsed = urlparse(uri)
        if parsed.scheme and len(parsed.scheme) > 1 and parsed.scheme != "file" or parsed.netloc:
            raise SspError(f"{where}: refusing source '{uri}': only files inside the SSP are used "
                           "(no downloads)")
        relative = unquote(parsed.path if parsed.scheme == "file" else uri)
        if relative.startswith(("/", "\\")) or re.match(r"^[A-Za-z]:", relative):
            raise SspError(f"{where}: refusing source '{uri}': an absolute path")
        target = (relative_to.parent / relative).resolve()
        if self.root not in target.parents:
            raise SspError(f"{where}: refusing source '{uri}': the path leaves the SSP")
        if not target.is_file():
            raise SspError(f"{where}: source '{uri}' is not in the SSP")
        return target

    def close(self) -> None:
        if self._finalizer is not None:
            self._finalizer()

    def __enter__(self) -> SspArchive:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
