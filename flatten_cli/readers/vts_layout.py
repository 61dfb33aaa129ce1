"""A size check of VTK XML structured-grid files, done in Python before VTK sees the bytes.

VTK trusts the sizes written in a file: a damaged extent, block count or array length makes it
allocate without bound and abort the whole process (std::bad_alloc), which no Python code can
catch. So every size VTK will allocate from is checked here against the bytes that are really
present; the data itself is left for VTK to decode, except the cell arrays of a .vtp: their
offsets and point indices are decoded and checked too (VTK allocates and reads by them).

Layout facts (VTK XML format, version 0.1 and 1.0):
- inline `format="binary"`: base64 text; uncompressed it encodes [nbytes, data] as one stream,
  compressed it encodes the header [nblocks, blocksize, lastblocksize, csize * nblocks] and the
  compressed blocks as two separately padded base64 streams. Header words are `header_type`.
- `format="appended"`: `offset` into the data after the `_` of <AppendedData>, raw bytes or
  base64 text (then offsets count characters), laid out as above.
"""

from __future__ import annotations

import base64
import binascii
import itertools
import lzma
import math
import os
import re
import struct
import xml.etree.ElementTree as ET
import zlib

import numpy as np

from ..errors import InputError

__all__ = ["check_vts_layout", "check_vtp_layout"]

_ITEM_SIZE = {
    "Int8": 1, "UInt8": 1, "Int16": 2, "UInt16": 2, "Int32": 4, "UInt32": 4,
    "Int64": 8, "UInt64": 8, "Float32": 4, "Float64": 8, "String": 0,
}  # fmt: skip
# Largest uncompressed / compressed ratio each compressor can reach (zlib's limit is 1032:1).
_MAX_RATIO = {"vtkZLibDataCompressor": 1100, "vtkLZ4DataCompressor": 300, "vtkLZMADataCompressor": 8000}
_MAX_COMPONENTS = 1 << 16
_MAX_BLOCK = 1 << 20  # VTK writes 32 KiB blocks
_ENCODING_ATTR = re.compile(rb'encoding\s*=\s*"([^"]*)"')


class _Layout:
    """What one file says about how its arrays are stored."""

    def __init__(self, path: str, word: str, compressor: str | None, blob: bytes | None, raw: bool):
        self.path = path
        self.word = word  # struct format of one header word, e.g. "<I"
        self.hsize = struct.calcsize(word)
        self.compressor = compressor
        self.ratio = _MAX_RATIO[compressor] if compressor else 0
        self.blob = blob  # the appended data after "_", or None
        self.raw = raw  # appended data is raw bytes, not base64

    def fail(self, problem: str) -> InputError:
        return InputError(self.path, f"damaged VTK file: {problem}")

    def words(self, data: bytes, n: int) -> tuple[int, ...]:
        return struct.unpack(f"{self.word[0]}{n}{self.word[1]}", data[: n * self.hsize])


def _parse_head(path: str | os.PathLike[str], data: bytes, vtk_type: str) -> tuple[ET.Element, _Layout]:
    """The XML of a VTK file (without its appended data) and how its arrays are stored."""
    name = str(path)
    blob: bytes | None = None
    raw = False
    head = data
    at = data.find(b"<AppendedData")
    if at >= 0:
        tag_end = data.find(b">", at)
        # Like VTK: the data starts one character after the first non-blank one after the tag,
        # which must be the "_" marker (VTK skips that character unchecked).
        rest = data[tag_end + 1 :] if tag_end >= 0 else b""
        start = len(data) - len(rest.lstrip(b" \t\r\n\f\v"))
        if tag_end < 0 or data[start : start + 1] != b"_":
            raise InputError(name, "damaged VTK file: <AppendedData> without its '_' data marker")
        enc = _ENCODING_ATTR.search(data[at:tag_end])
        raw = enc is not None and enc.group(1) == b"raw"
        end = data.rfind(b"</AppendedData>")
        blob = data[start + 1 : end if end > start else len(data)]
        head = data[:at] + b"</VTKFile>"  # the XML before the data, closed again
    try:
        root = ET.fromstring(head)
    except (ET.ParseError, ValueError, LookupError) as exc:
        raise InputError(name, f"not a VTK XML file ({' '.join(str(exc).split())[:160]})") from None

    if root.tag != "VTKFile" or root.get("type") != vtk_type:
        what = "structured grid" if vtk_type == "StructuredGrid" else "PolyData file"
        raise InputError(
            name, f"not a VTK {what} (root <{root.tag[:40]} type={root.get('type', '')[:40]!r}>)"
        )
    order = {"LittleEndian": "<", "BigEndian": ">"}.get(root.get("byte_order", "LittleEndian"))
    kind = {"UInt32": "I", "UInt64": "Q"}.get(root.get("header_type", "UInt32"))
    compressor = root.get("compressor") or None
    if order is None or kind is None or (compressor is not None and compressor not in _MAX_RATIO):
        raise InputError(name, "damaged VTK file: unknown byte_order, header_type or compressor")
    return root, _Layout(name, order + kind, compressor, blob, raw)


def check_vts_layout(path: str | os.PathLike[str], data: bytes) -> None:
    """InputError unless every size in this .vts file matches the bytes present.

    data : the whole file
    """
    root, layout = _parse_head(path, data, "StructuredGrid")

    grid = root.find("StructuredGrid")
    if grid is None:
        raise layout.fail("no <StructuredGrid> element")
    whole = _extent(layout, grid.get("WholeExtent"))
    _check_lengths(layout, root)
    for arr in grid.findall("FieldData/Array") + grid.findall("FieldData/DataArray"):
        _check_array(layout, arr, _int(layout, arr.get("NumberOfTuples", "0"), "NumberOfTuples"))
    covered = 0
    for piece in grid.findall("Piece"):
        ext = _extent(layout, piece.get("Extent"))
        if any(ext[2 * k] < whole[2 * k] or ext[2 * k + 1] > whole[2 * k + 1] for k in range(3)):
            raise layout.fail(f"piece extent {ext} lies outside the whole extent {whole}")
        dims = [ext[2 * k + 1] - ext[2 * k] + 1 for k in range(3)]
        n_points = math.prod(dims)
        n_cells = math.prod(max(d - 1, 1) for d in dims)
        covered += n_points
        for arr in piece.findall("PointData/DataArray") + piece.findall("Points/DataArray"):
            _check_array(layout, arr, n_points)
        for arr in piece.findall("CellData/DataArray"):
            _check_array(layout, arr, n_cells)
    # VTK allocates the whole extent: it must be backed by the pieces' own (checked) arrays.
    if math.prod(whole[2 * k + 1] - whole[2 * k] + 1 for k in range(3)) > max(covered, 1):
        raise layout.fail(f"whole extent {whole} is larger than its pieces")


def check_vtp_layout(path: str | os.PathLike[str], data: bytes) -> None:
    """InputError unless every size in this .vtp (PolyData) file matches the bytes present."""
    root, layout = _parse_head(path, data, "PolyData")
    poly = root.find("PolyData")
    if poly is None:
        raise layout.fail("no <PolyData> element")
    _check_lengths(layout, root)
    for arr in poly.findall("FieldData/Array") + poly.findall("FieldData/DataArray"):
        _check_array(layout, arr, _int(layout, arr.get("NumberOfTuples", "0"), "NumberOfTuples"))
    pieces = poly.findall("Piece")
    if not pieces:
        raise layout.fail("no <Piece> in the PolyData")
    for piece in pieces:
        n_points = _int(layout, piece.get("NumberOfPoints", "0"), "NumberOfPoints")
        n_cells = 0
        for arr in piece.findall("PointData/DataArray") + piece.findall("Points/DataArray"):
            _check_array(layout, arr, n_points)
        for arr in piece.findall("Points/DataArray"):
            if _int(layout, arr.get("NumberOfComponents", "1"), "NumberOfComponents") != 3:
                raise layout.fail("the points array does not have 3 components")
        for section in ("Verts", "Lines", "Strips", "Polys"):
            count = _int(layout, piece.get(f"NumberOf{section}", "0"), f"NumberOf{section}")
            n_cells += count
            arrays = {}
            for arr in piece.findall(f"{section}/DataArray"):
                if arr.get("Name") == "offsets":
                    _check_array(layout, arr, count)
                else:  # connectivity: its length is whatever it stores, checked to be present
                    _check_array(layout, arr, None)
                arrays[arr.get("Name")] = arr
            if count or arrays:
                _check_cells(layout, section, arrays, count, n_points)
        for arr in piece.findall("CellData/DataArray"):
            _check_array(layout, arr, n_cells)


_INDEX_TYPE = {"Int8": "i1", "UInt8": "u1", "Int16": "i2", "UInt16": "u2", "Int32": "i4", "UInt32": "u4",
               "Int64": "i8", "UInt64": "u8"}


def _check_cells(layout: _Layout, section: str, arrays: dict[str | None, ET.Element], count: int,
                 n_points: int) -> None:
    """VTK trusts the cell arrays: offsets that do not rise to the connectivity's length, or a
    point index out of range, make it allocate without bound or read past its arrays."""
    if "offsets" not in arrays or "connectivity" not in arrays:
        raise layout.fail(f"{section} without both its connectivity and offsets arrays")
    offsets = _index_values(layout, arrays["offsets"])
    conn = _index_values(layout, arrays["connectivity"])
    if len(offsets) != count:
        raise layout.fail(f"{section} declares {count} cells but its offsets array holds {len(offsets)}")
    if count and (offsets[0] < 0 or (np.diff(offsets) < 0).any() or offsets[-1] != len(conn)):
        raise layout.fail(f"{section} offsets do not rise from 0 to the connectivity's length {len(conn)}")
    if not count and len(conn):
        raise layout.fail(f"{section} holds connectivity without cells")
    if len(conn) and (conn.min() < 0 or conn.max() >= n_points):
        raise layout.fail(f"{section} refers to a point outside 0 to {n_points - 1}")


def _index_values(layout: _Layout, arr: ET.Element) -> np.ndarray:
    """The whole numbers of an offsets or connectivity array (sizes already checked)."""
    dtype = arr.get("type", "")
    if dtype not in _INDEX_TYPE or _int(layout, arr.get("NumberOfComponents", "1"), "NumberOfComponents") != 1:
        raise layout.fail(f"a cell array of type {dtype[:30]!r}; expected one component of whole numbers")
    fmt = arr.get("format", "")
    if fmt == "ascii":
        words = (arr.text or "").split()
        try:
            return np.array([int(w) for w in words], dtype=object).astype(np.float64)
        except (ValueError, OverflowError):
            raise layout.fail("an ascii cell array holds values that are not whole numbers") from None
    stream, encoded = _array_stream(layout, arr)
    _, data = _stored(layout, stream, encoded=encoded, decode=True)
    item = np.dtype(layout.word[0] + _INDEX_TYPE[dtype])
    if data is None or len(data) % item.itemsize:
        raise layout.fail("a cell array stores a part of a value")
    return np.frombuffer(data, dtype=item).astype(np.float64)


def _array_stream(layout: _Layout, arr: ET.Element) -> tuple[bytes, bool]:
    """The stored bytes of a binary (inline base64) or appended array, and whether they are base64."""
    fmt = arr.get("format", "")
    if fmt == "binary":
        return "".join((arr.text or "").split()).encode("ascii", "replace"), True
    if fmt == "appended" and layout.blob is not None:
        return layout.blob[_int(layout, arr.get("offset"), "offset") :], not layout.raw
    raise layout.fail(f"unknown array format {fmt[:30]!r}")


def _int(layout: _Layout, text: str | None, what: str) -> int:
    try:
        value = int(text or "")
    except ValueError:
        raise layout.fail(f"{what} {str(text)[:30]!r} is not a whole number") from None
    if value < 0:
        raise layout.fail(f"{what} is negative ({value})")
    return value


def _extent(layout: _Layout, text: str | None) -> tuple[int, ...]:
    try:
        ext = tuple(int(t) for t in (text or "").split())
    except ValueError:
        ext = ()
    if len(ext) != 6 or any(ext[2 * k] > ext[2 * k + 1] for k in range(3)):
        raise layout.fail(f"extent {str(text)[:60]!r} is not six whole numbers lo <= hi")
    return ext


def _check_lengths(layout: _Layout, root: ET.Element) -> None:
    """Information keys declare a length that VTK allocates: it must match their values."""
    for key in root.iter("InformationKey"):
        length = key.get("length")
        if length is not None and _int(layout, length, "InformationKey length") != len(key):
            raise layout.fail("an InformationKey length does not match its values")


def _check_array(layout: _Layout, arr: ET.Element, n_tuples: int | None) -> None:
    """The stored size of one array matches n_tuples * components * item size (None: any whole
    number of tuples, as long as the bytes are present)."""
    dtype = arr.get("type", "")
    if dtype not in _ITEM_SIZE:
        raise layout.fail(f"unknown array type {dtype[:30]!r}")
    n_comp = _int(layout, arr.get("NumberOfComponents", "1"), "NumberOfComponents")
    if not 1 <= n_comp <= _MAX_COMPONENTS:
        raise layout.fail(f"NumberOfComponents {n_comp} is out of range")
    if (
        n_tuples is not None
        and "NumberOfTuples" in arr.attrib
        and _int(layout, arr.get("NumberOfTuples"), "NumberOfTuples") != n_tuples
    ):
        raise layout.fail("an array's NumberOfTuples does not match the grid")
    if n_tuples is None:
        if dtype == "String":
            raise layout.fail("a string array where indices were expected")
        if arr.get("format", "") == "ascii":
            return
        stream, encoded = _array_stream(layout, arr)
        nbytes, _ = _stored(layout, stream, encoded=encoded, decode=False)
        if nbytes % (n_comp * _ITEM_SIZE[dtype]):
            raise layout.fail("an array stores a part of a value")
        return
    n_values = n_tuples * n_comp
    is_string = dtype == "String"
    fmt = arr.get("format", "")
    if fmt == "ascii":
        tokens = (arr.text or "").split()
        if is_string:
            _check_strings(layout, _ascii_chars(layout, tokens), n_values)
        elif len(tokens) != n_values:
            raise layout.fail(f"an ascii array holds {len(tokens)} numbers, expected {n_values}")
        return
    if fmt == "binary":
        stream, encoded = "".join((arr.text or "").split()).encode("ascii", "replace"), True
    elif fmt == "appended":
        if layout.blob is None:
            raise layout.fail("an appended array but no <AppendedData>")
        stream, encoded = layout.blob[_int(layout, arr.get("offset"), "offset") :], not layout.raw
    else:
        raise layout.fail(f"unknown array format {fmt[:30]!r}")
    nbytes, data = _stored(layout, stream, encoded=encoded, decode=is_string)
    if data is not None:
        _check_strings(layout, data, n_values)
    elif nbytes != n_values * _ITEM_SIZE[dtype]:
        raise layout.fail(f"an array stores {nbytes} bytes, expected {n_values * _ITEM_SIZE[dtype]}")


def _ascii_chars(layout: _Layout, tokens: list[str]) -> bytes:
    try:
        return bytes(int(t) for t in tokens)
    except ValueError:
        raise layout.fail("an ascii string array holds values other than character codes 0-255") from None


def _check_strings(layout: _Layout, data: bytes, n_values: int) -> None:
    """VTK splits string data at each 0 byte into exactly n_values strings, unchecked: a different
    count makes it write past its array (a segfault)."""
    if data.count(b"\0") != n_values or (data and not data.endswith(b"\0")):
        raise layout.fail(f"a string array does not hold {n_values} terminated strings")


def _b64(layout: _Layout, text: bytes) -> bytes:
    try:
        return base64.b64decode(text, validate=True)
    except (binascii.Error, ValueError):
        raise layout.fail("invalid base64 data") from None


def _b64_len(nbytes: int) -> int:
    return 4 * math.ceil(nbytes / 3)


def _stored(layout: _Layout, stream: bytes, *, encoded: bool, decode: bool) -> tuple[int, bytes | None]:
    """Uncompressed size of the array stored at the start of `stream`, checked to fit in it, and
    with `decode` its uncompressed bytes.

    stream : bytes from the array's start to the end of its data section (base64 text if encoded)
    """
    hs = layout.hsize

    def span(n: int) -> int:  # characters (or bytes) that hold n bytes
        return _b64_len(n) if encoded else n

    def read(n: int, at: int = 0) -> bytes:  # n bytes of the stream from character `at`
        if at + span(n) > len(stream):
            raise layout.fail("array data is cut short")
        chunk = stream[at : at + span(n)]
        return _b64(layout, chunk)[:n] if encoded else chunk

    if not layout.ratio:
        (nbytes,) = layout.words(read(hs), 1)
        whole = read(hs + nbytes)  # header and data are one stream
        return int(nbytes), whole[hs:] if decode else None
    (n_blocks,) = layout.words(read(hs), 1)
    head_len = (3 + n_blocks) * hs
    header = layout.words(read(head_len), 3 + n_blocks)
    block, last, sizes = header[1], header[2], header[3:]
    if not n_blocks:
        return 0, b"" if decode else None
    # Each block must be able to hold what it declares; the nominal block size of a single
    # short block is only a buffer size, bounded absolutely.
    full = sizes[:-1]
    if (
        (full and block > layout.ratio * min(full) + 64)
        or block > max(_MAX_BLOCK, layout.ratio * max(sizes))
        or (last or block) > layout.ratio * sizes[-1] + 64
    ):
        raise layout.fail("a compressed block declares more data than it can hold")
    compressed = read(sum(sizes), span(head_len))  # the header is its own padded base64 stream
    lengths = [block] * (n_blocks - 1) + [last or block]
    total = sum(lengths)
    if not decode:
        return total, None
    ends = list(itertools.accumulate(sizes))
    parts = [
        _decompress(layout, compressed[end - size : end], n)
        for end, size, n in zip(ends, sizes, lengths, strict=True)
    ]
    return total, b"".join(parts)


def _decompress(layout: _Layout, chunk: bytes, n: int) -> bytes:
    """One compressed block that must give exactly n bytes."""
    try:
        if layout.compressor == "vtkZLibDataCompressor":
            out = zlib.decompressobj().decompress(chunk, n + 1)
        elif layout.compressor == "vtkLZMADataCompressor":
            out = lzma.LZMADecompressor().decompress(chunk, n + 1)
        else:
            out = _lz4_block(layout, chunk, n)
    except (zlib.error, lzma.LZMAError):
        raise layout.fail("a compressed block does not decompress") from None
    if len(out) != n:
        raise layout.fail("a compressed block does not hold its declared size")
    return out


def _lz4_block(layout: _Layout, chunk: bytes, n: int) -> bytes:
    """VTK's LZ4 compressor writes raw LZ4 blocks (no frame); their size is in the header."""
    import lz4.block  # lazy: only LZ4-compressed files need it

    try:
        return lz4.block.decompress(chunk, uncompressed_size=n) if n else b""
    except lz4.block.LZ4BlockError:
        raise layout.fail("a compressed block does not decompress") from None
