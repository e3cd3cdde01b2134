"""Safe reading of untrusted XML documents (URDF, SRDF, package.xml) and their numbers.

A document is refused before parsing when it declares a DTD or entities or is larger than
:data:`MAX_URDF_BYTES`; the parser has entities, DTD loading and network switched off.
"""

from __future__ import annotations

import math
import os
import re
from pathlib import Path
from typing import Any

from lxml import etree

from ..errors import MissingFileError, URDFParseError, URDFValidationError

__all__ = ["MAX_URDF_BYTES", "children", "locate", "parse_floats", "parse_xml", "read_xml_source"]

#: Largest URDF/SRDF document accepted, in bytes (16 MiB). Larger -> URDFParseError.
MAX_URDF_BYTES = 16 * 1024 * 1024

# ---------------------------------------------------------------------------
# Safe XML
# ---------------------------------------------------------------------------

# Any markup declaration other than a comment or CDATA section: DOCTYPE,
# ENTITY, ELEMENT, ATTLIST, NOTATION. Checked on the decoded text.
_DECL_RE = re.compile(r"<!(?!--|\[CDATA\[)", re.IGNORECASE)
_XML_DECL_RE = re.compile(r"^\ufeff?\s*<\?xml[^>]*\?>")
_ENCODING_RE = re.compile(rb"""^\s*<\?xml[^>]*encoding\s*=\s*["']([A-Za-z0-9._-]{1,40})["']""")
_BOMS = (
    (b"\xef\xbb\xbf", "utf-8-sig"),
    (b"\xff\xfe\x00\x00", "utf-32-le"),
    (b"\x00\x00\xfe\xff", "utf-32-be"),
    (b"\xff\xfe", "utf-16-le"),
    (b"\xfe\xff", "utf-16-be"),
)


def read_xml_source(source: Any, what: str = "URDF") -> tuple[bytes, Path | None]:
    """Raw bytes of ``source`` (path, XML str/bytes, or file-like) and its file path, if any.

    Raises :class:`~fieldplan.errors.MissingFileError` when the path does not exist, and
    :class:`URDFParseError` when the document exceeds :data:`MAX_URDF_BYTES` or
    cannot be read.
    """
    if hasattr(source, "read"):
        data = source.read(MAX_URDF_BYTES + 1)
        if isinstance(data, str):
            data = data.encode("utf-8")
        if not isinstance(data, bytes):
            raise URDFParseError(
                f"{what}: file-like object returned {type(data).__name__}, not text"
            )
        _check_size(len(data), what)
        name = getattr(source, "name", None)
        path = Path(name).resolve() if isinstance(name, str) and os.path.isfile(name) else None
        return data, path
    if isinstance(source, (bytes, bytearray)):
        data = bytes(source)
        if data.lstrip()[:1] == b"<" or _looks_encoded(data):
            _check_size(len(data), what)
            return data, None
        source = os.fsdecode(data)
    if isinstance(source, str) and source.lstrip()[:1] in ("<", "\ufeff"):
        data = source.encode("utf-8")
        _check_size(len(data), what)
        return data, None
    if not isinstance(source, (str, os.PathLike)):
        raise URDFParseError(
            f"{what} source must be a path, XML text or a file-like object, not {type(source).__name__}"
        )
    path = Path(source)
    try:
        if not path.exists():
            raise MissingFileError(f"{what} file not found: {str(path)[:200]!r}")
        size = path.stat().st_size
        _check_size(size, what + f" {str(path)!r}")
        with open(path, "rb") as fh:
            data = fh.read(MAX_URDF_BYTES + 1)
    except MissingFileError:
        raise
    except (OSError, ValueError) as exc:  # ValueError: embedded NUL in the path
        reason = getattr(exc, "strerror", None) or exc
        raise URDFParseError(f"cannot read {what} file {str(path)[:200]!r}: {reason}") from exc
    _check_size(len(data), what + f" {str(path)!r}")
    return data, path.resolve()


def _looks_encoded(data: bytes) -> bool:
    return any(data.startswith(bom) for bom, _ in _BOMS)


def _check_size(n: int, what: str) -> None:
    if n > MAX_URDF_BYTES:
        raise URDFParseError(f"{what} is larger than MAX_URDF_BYTES = {MAX_URDF_BYTES} bytes")


def _decode(data: bytes, what: str) -> str:
    for bom, codec in _BOMS:
        if data.startswith(bom):
            try:
                return data.decode(codec)
            except UnicodeDecodeError as exc:
                raise URDFParseError(f"{what} is not valid {codec} text: {exc}") from exc
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        pass
    m = _ENCODING_RE.match(data)
    if m:
        codec = m.group(1).decode("ascii")
        try:
            return data.decode(codec)
        except (LookupError, UnicodeDecodeError) as exc:
            raise URDFParseError(
                f"{what} cannot be decoded as its declared encoding {codec!r}: {exc}"
            ) from exc
    raise URDFParseError(f"{what} is not valid UTF-8 text and declares no usable encoding")


def _parser() -> etree.XMLParser:
    return etree.XMLParser(
        resolve_entities=False,
        no_network=True,
        load_dtd=False,
        dtd_validation=False,
        huge_tree=False,
        remove_comments=True,
        remove_pis=True,
        collect_ids=False,
        encoding="utf-8",
    )


def parse_xml(data: bytes, what: str = "URDF") -> etree._Element:
    """Parse untrusted XML bytes into an element tree root, safely.

    The text is decoded first and refused (:class:`URDFParseError`) if it holds
    any ``<!DOCTYPE``/``<!ENTITY``/other markup declaration, so no entity can be
    expanded and no external file or URL is ever read. The very text that was
    scanned is what lxml parses (entities, DTD loading and network off).
    """
    _check_size(len(data), what)
    text = _decode(data, what)
    m = _DECL_RE.search(text)
    if m:
        line = text.count("\n", 0, m.start()) + 1
        snippet = text[m.start() : m.start() + 20].split("\n")[0]
        raise URDFParseError(
            f"{what} line {line}: refusing markup declaration {snippet!r} "
            "(DOCTYPE and ENTITY declarations are not allowed)"
        )
    text = _XML_DECL_RE.sub("", text, count=1)
    try:
        root = etree.fromstring(text.encode("utf-8"), _parser())
    except etree.XMLSyntaxError as exc:
        raise URDFParseError(f"{what} is not well-formed XML: {exc}") from exc
    except (ValueError, TypeError) as exc:
        raise URDFParseError(f"{what} cannot be parsed: {exc}") from exc
    if root is None:
        raise URDFParseError(f"{what} is empty")
    doc = root.getroottree().docinfo
    if doc.doctype or doc.internalDTD is not None:  # pragma: no cover - refused by the scan above
        raise URDFParseError(f"{what} declares a DTD")
    return root


def children(el: etree._Element, tag: str) -> list[etree._Element]:
    """Direct child elements named ``tag`` (no namespace), in document order."""
    return [c for c in el if isinstance(c.tag, str) and c.tag == tag]


# ---------------------------------------------------------------------------
# Numbers
# ---------------------------------------------------------------------------

_NUMBER_RE = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?")
_NONFINITE_RE = re.compile(r"[+-]?(?:nan|inf|infinity)", re.IGNORECASE)


def locate(el: etree._Element, ctx: str) -> str:
    """``ctx <tag> (line N)``: where ``el`` is, for error messages."""
    line = getattr(el, "sourceline", None)
    return f"{ctx} <{el.tag}>" + (f" (line {line})" if line else "")


def parse_floats(text: str, n: int | tuple[int, ...], attr: str, where: str) -> tuple[float, ...]:
    """Parse ``n`` whitespace-separated finite floats of attribute ``attr``; errors name both."""
    tokens = text.split()
    counts = (n,) if isinstance(n, int) else n
    if len(tokens) not in counts:
        want = " or ".join(str(c) for c in counts)
        raise URDFValidationError(
            f"{where}: attribute {attr!r}={text!r} must hold {want} number(s), found {len(tokens)}"
        )
    out = []
    for tok in tokens:
        if _NONFINITE_RE.fullmatch(tok):
            raise URDFValidationError(f"{where}: attribute {attr!r}={text!r} is not finite")
        if not _NUMBER_RE.fullmatch(tok):
            raise URDFValidationError(f"{where}: attribute {attr!r}={text!r} is not a number")
        v = float(tok)
        if not math.isfinite(v):
            raise URDFValidationError(f"{where}: attribute {attr!r}={text!r} is not finite")
        out.append(v)
    return tuple(out)
