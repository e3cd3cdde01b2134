"""Where a mesh URI points: ``package://`` lookup in package folders and the ROS
environment, ``file://`` and relative paths against the document's folder. Never touches
the network.
"""

from __future__ import annotations

import os
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from urllib.parse import unquote, urlparse

from ..errors import MeshNotFoundError, URDFParseError
from .xml import children, parse_xml

__all__ = ["PackageDirs", "PackageFinder", "resolve_mesh_uri"]

#: ``package_dirs`` argument: a folder, a list of folders, or a dict package name -> folder.
PackageDirs = (
    None | str | os.PathLike | Sequence[str | os.PathLike] | Mapping[str, str | os.PathLike]
)
#: Largest package.xml read while looking for a package's <name>.
_MAX_PACKAGE_XML_BYTES = 1024 * 1024

# ---------------------------------------------------------------------------
# Mesh URIs
# ---------------------------------------------------------------------------

_SCHEME_RE = re.compile(r"^([A-Za-z][A-Za-z0-9+.-]*)://")


class PackageFinder:
    """Finds package folders by name for one load; memoises package.xml reads."""

    def __init__(self, package_dirs: PackageDirs, base_dir: Path | None):
        self.mapping: dict[str, Path] = {}
        self.dirs: list[Path] = []
        # real paths: a folder is found by its name, which 'DIR/..' or a symbolic link hides
        if isinstance(package_dirs, Mapping):
            self.mapping = {str(k): _real(v) for k, v in package_dirs.items()}
        elif isinstance(package_dirs, (str, os.PathLike)):
            self.dirs = [_real(package_dirs)]
        elif package_dirs is not None:
            self.dirs = [_real(d) for d in package_dirs]
        self.base_dir = base_dir
        self._xml_names: dict[Path, str | None] = {}

    def package_xml_name(self, folder: Path) -> str | None:
        """The ``<name>`` in ``folder/package.xml``, or None."""
        if folder in self._xml_names:
            return self._xml_names[folder]
        name = None
        pxml = folder / "package.xml"
        try:
            if pxml.is_file() and pxml.stat().st_size <= _MAX_PACKAGE_XML_BYTES:
                root = parse_xml(pxml.read_bytes(), f"package.xml {str(pxml)!r}")
                found = children(root, "name")
                if found and found[0].text:
                    name = found[0].text.strip()
        except (OSError, URDFParseError):
            name = None
        self._xml_names[folder] = name
        return name

    def _is_package(self, folder: Path, name: str) -> bool:
        return folder.name == name or self.package_xml_name(folder) == name

    def candidates(self, name: str) -> list[Path]:
        """Candidate package roots for ``name``, in resolution order (may not exist)."""
        out: list[Path] = []
        if name in self.mapping:
            out.append(self.mapping[name])
        for d in self.dirs:
            out.append(d if self._is_package(d, name) else d / name)
        for d in _env_paths("ROS_PACKAGE_PATH"):
            out.append(d if self._is_package(d, name) else d / name)
        for prefix in _env_paths("AMENT_PREFIX_PATH"):
            out.append(prefix / "share" / name)
        if self.base_dir is not None:
            for anc in (self.base_dir, *self.base_dir.parents):
                if self._is_package(anc, name):
                    out.append(anc)
        seen, unique = set(), []
        for p in out:
            if p not in seen:
                seen.add(p)
                unique.append(p)
        return unique

    def plain_dirs(self) -> list[Path]:
        """Folders tried for a relative path when there is no URDF folder."""
        return [*self.dirs, *self.mapping.values()]


def _real(folder: str | os.PathLike) -> Path:
    return Path(os.path.realpath(folder))


def _env_paths(var: str) -> list[Path]:
    return [_real(p) for p in os.environ.get(var, "").split(os.pathsep) if p]


def resolve_mesh_uri(
    uri: str,
    base_dir: str | os.PathLike | None = None,
    package_dirs: PackageDirs = None,
    *,
    link: str | None = None,
    _finder: PackageFinder | None = None,
) -> Path:
    """Absolute path of the mesh file ``uri`` names; never touches the network.

    ``package://NAME/rest`` is looked up in ``package_dirs``, then
    ``ROS_PACKAGE_PATH``, then ``AMENT_PREFIX_PATH`` (``prefix/share/NAME``),
    then ``base_dir`` and each of its ancestors. ``file://`` URIs and plain
    paths are used as-is when absolute, else relative to ``base_dir``.
    Raises :class:`MeshNotFoundError` naming the link and URI and listing every
    path tried.
    """
    base = Path(base_dir) if base_dir is not None else None
    finder = _finder or PackageFinder(package_dirs, base)
    owner = f"link {link!r}: " if link else ""
    tried: list[Path] = []

    def fail(reason: str) -> MeshNotFoundError:
        listing = "".join(f"\n  - {p}" for p in tried) if tried else " (none)"
        return MeshNotFoundError(
            f"{owner}cannot resolve mesh {uri!r}: {reason}; paths tried:{listing}"
        )

    m = _SCHEME_RE.match(uri)
    scheme = m.group(1).lower() if m else ""
    if m is not None and scheme == "package":
        rest = uri[m.end() :].lstrip("/")  # tolerate "package:///name/..."
        name, _, rel = rest.partition("/")
        if not name or not rel:
            raise fail("a package:// URI needs a package name and a path inside it")
        for root in finder.candidates(name):
            tried.append(root / rel)
            if tried[-1].is_file():
                return tried[-1].resolve()
        where = "or the file is missing in it" if tried else (
            "no folder of that name, or with a package.xml naming it, in package_dirs, "
            "ROS_PACKAGE_PATH, AMENT_PREFIX_PATH or above the URDF's folder")
        raise fail(f"package {name!r} not found ({where}); pass the folder holding package {name!r} "
                   f"(or the package folder itself) as package_dirs=[...] (command line: --package-dir DIR)")
    if scheme == "file":
        parsed = urlparse(uri)
        if parsed.netloc in ("", "localhost"):
            rel_or_abs = unquote(parsed.path)
        else:  # "file://meshes/a.stl": a relative path written as a URI
            rel_or_abs = unquote(parsed.netloc + parsed.path)
    elif scheme:
        raise fail(f"scheme {scheme!r} is not supported (fieldplan never downloads files)")
    else:
        rel_or_abs = uri
    p = Path(rel_or_abs)
    if p.is_absolute():
        tried.append(p)
        if p.is_file():
            return p.resolve()
        raise fail("file does not exist")
    if base is not None:
        tried.append(base / p)
        if tried[-1].is_file():
            return tried[-1].resolve()
        raise fail("file does not exist relative to the URDF folder")
    for d in finder.plain_dirs():
        tried.append(d / p)
        if tried[-1].is_file():
            return tried[-1].resolve()
    raise fail(
        "relative path, but the URDF was not loaded from a file so there is no base folder "
        "(pass package_dirs or load from a path)"
    )
