"""safetensors files of float64 tensors, as the safed C++ reader accepts them.

Layout (the format of huggingface/safetensors):

- 8 bytes: the header length N, a little-endian uint64;
- N bytes: a UTF-8 JSON object ``{"__metadata__": {str: str}, name: {"dtype": "F64",
  "shape": [d0, ...], "data_offsets": [begin, end]}, ...}``, padded with spaces to a
  multiple of 8 bytes;
- the tensors' little-endian bytes, row-major; the offsets are relative to the start of this
  buffer and cover it exactly, without gaps or overlaps.

The writer emits what the C++ writer (``SerializeSafetensors``) emits for the same tensors,
byte for byte: members sorted by name, compact JSON, the data in name order, no
``__metadata__`` member when the metadata is empty, every tensor ``F64``.

The reader applies the C++ reader's checks (header size, JSON object, exactly ``dtype``,
``shape`` and ``data_offsets`` per tensor, ``F64`` or ``F32`` only, sizes that match,
coverage of the data buffer, string metadata) and, stricter, refuses duplicate JSON members
and ``NaN``/``Infinity`` literals in the header. ``F32`` tensors are widened exactly.

Every malformed input raises :class:`safed.Error` naming the tensor or the problem.
"""

import hashlib
import json
import os
import struct

import numpy as np

from . import Error

__all__ = ["MAX_HEADER_BYTES", "serialize", "deserialize", "save_file", "load_file"]

MAX_HEADER_BYTES = 100 << 20  # as the C++ reader and the reference implementation

_ELEMENT_SIZE = {"F64": 8, "F32": 4}
_NUMPY_DTYPE = {"F64": "<f8", "F32": "<f4"}


def _to_float64(value, name):
    """`value` (a numpy array, a torch tensor, a number or nested lists) as a float64 array."""
    if hasattr(value, "detach") and hasattr(value, "cpu") and hasattr(value, "numpy"):
        try:  # a torch tensor (torch itself is not imported here)
            value = value.detach().cpu()
            if getattr(value, "is_complex", lambda: False)():
                raise Error("tensor '%s' is complex; only real tensors can be stored" % name)
            value = value.double().numpy()
        except (RuntimeError, TypeError) as e:  # meta or sparse tensors and the like
            raise Error("tensor '%s' cannot be read as numbers (%s)" % (name, e)) from None
    try:
        raw = np.asarray(value)
    except Exception as e:  # ragged lists and the like
        raise Error("tensor '%s' is not an array of numbers (%s)" % (name, e)) from None
    if raw.dtype.kind not in "iuf":
        raise Error(
            "tensor '%s' has dtype %s; only real numbers can be stored as F64" % (name, raw.dtype)
        )
    return np.array(raw, dtype="<f8", order="C")  # not ascontiguousarray: it makes 0-d 1-d


def _header_json(value):
    """Compact JSON with members sorted by name, as nlohmann::json::dump() writes it."""
    return json.dumps(
        value, sort_keys=True, separators=(",", ":"), ensure_ascii=False, allow_nan=False
    )


def serialize(tensors, metadata=None):
    """The bytes of a safetensors file holding `tensors` (name -> array) as F64.

    `tensors`: a mapping from names (non-empty strings other than ``__metadata__``) to
    array-likes of real numbers (numpy arrays, torch tensors, nested lists, scalars for
    0-dimensional tensors). `metadata`: a mapping from strings to strings, or None.
    """
    if not hasattr(tensors, "items"):
        raise Error("tensors must be a mapping from names to arrays, got %r" % type(tensors).__name__)
    meta = {}
    if metadata is not None:
        if not hasattr(metadata, "items"):
            raise Error("metadata must be a mapping of strings, got %r" % type(metadata).__name__)
        for key, val in metadata.items():
            if not isinstance(key, str) or not isinstance(val, str):
                raise Error("metadata entry %r: %r must map a string to a string" % (key, val))
            meta[key] = val
    arrays = {}
    for name, value in tensors.items():
        if not isinstance(name, str) or not name:
            raise Error("tensor name %r is not a non-empty string" % (name,))
        if name == "__metadata__":
            raise Error("tensor name '__metadata__' is reserved for the metadata")
        arrays[name] = _to_float64(value, name)

    header = {}
    if meta:
        header["__metadata__"] = meta
    chunks = []
    offset = 0
    for name in sorted(arrays):  # the C++ writer's order (std::map), offsets ascending
        data = arrays[name].tobytes(order="C")
        header[name] = {
            "dtype": "F64",
            "shape": [int(d) for d in arrays[name].shape],
            "data_offsets": [offset, offset + len(data)],
        }
        chunks.append(data)
        offset += len(data)
    try:
        text = _header_json(header).encode("utf-8")
    except UnicodeEncodeError as e:
        raise Error("a tensor name or metadata string is not valid Unicode (%s)" % e) from None
    text += b" " * ((8 - len(text) % 8) % 8)
    return struct.pack("<Q", len(text)) + text + b"".join(chunks)


def _no_duplicates(pairs):
    out = {}
    for key, value in pairs:
        if key in out:
            raise Error("header has the member '%s' twice" % key)
        out[key] = value
    return out


def _refuse_constant(name):
    raise Error("header holds the non-JSON literal %s" % name)


def _is_size(v):
    return isinstance(v, int) and not isinstance(v, bool) and v >= 0


def deserialize(data, source="<bytes>"):
    """Parses safetensors bytes; returns ``(tensors, metadata)``.

    `tensors` maps each name to a new float64 numpy array of the stored shape (F32 widened
    exactly), `metadata` is the ``__metadata__`` dict (empty when absent). `source` names the
    bytes in error messages.
    """
    data = bytes(data)
    if len(data) < 8:
        raise Error(
            "%s: truncated safetensors file (%d bytes, the header length alone takes 8)"
            % (source, len(data))
        )
    (header_len,) = struct.unpack("<Q", data[:8])
    if header_len > MAX_HEADER_BYTES or header_len > len(data) - 8:
        raise Error(
            "%s: header length %d exceeds the file (%d bytes)" % (source, header_len, len(data))
        )
    buffer = data[8 + header_len:]
    try:
        header = json.loads(
            data[8:8 + header_len].decode("utf-8"),
            object_pairs_hook=_no_duplicates,
            parse_constant=_refuse_constant,
        )
    except Error as e:
        raise Error("%s: %s" % (source, e)) from None
    except ValueError as e:  # invalid UTF-8 or JSON
        raise Error("%s: header is not valid JSON (%s)" % (source, e)) from None
    if not isinstance(header, dict):
        raise Error("%s: header is not a JSON object" % source)

    tensors = {}
    metadata = {}
    spans = []
    for name, entry in header.items():
        if name == "__metadata__":
            if not isinstance(entry, dict):
                raise Error("%s: __metadata__ is not an object" % source)
            for key, val in entry.items():
                if not isinstance(val, str):
                    raise Error("%s: __metadata__ value of '%s' is not a string" % (source, key))
                metadata[key] = val
            continue
        where = "%s: tensor '%s'" % (source, name)
        if not isinstance(entry, dict) or set(entry) != {"dtype", "shape", "data_offsets"}:
            raise Error("%s: entry must have exactly dtype, shape and data_offsets" % where)
        dtype = entry["dtype"]
        if not isinstance(dtype, str):
            raise Error("%s: dtype is not a string" % where)
        if dtype not in _ELEMENT_SIZE:
            raise Error("%s: unsupported dtype '%s' (supported: F64, F32)" % (where, dtype))
        shape = entry["shape"]
        if not isinstance(shape, list):
            raise Error("%s: shape is not an array" % where)
        count = 1
        for d in shape:
            if not _is_size(d):
                raise Error("%s: shape entry %s is not a size" % (where, json.dumps(d)))
            count *= d
        offsets = entry["data_offsets"]
        if not isinstance(offsets, list) or len(offsets) != 2 or not all(map(_is_size, offsets)):
            raise Error("%s: data_offsets must be two non-negative integers" % where)
        begin, end = offsets
        if begin > end or end > len(buffer):
            raise Error(
                "%s: data_offsets [%d, %d] out of range (data buffer has %d bytes)"
                % (where, begin, end, len(buffer))
            )
        expected = count * _ELEMENT_SIZE[dtype]
        if end - begin != expected:
            raise Error(
                "%s: shape %s of %s needs %d bytes, data_offsets give %d"
                % (where, json.dumps(shape), dtype, expected, end - begin)
            )
        values = np.frombuffer(buffer, dtype=_NUMPY_DTYPE[dtype], count=count, offset=begin)
        tensors[name] = values.astype(np.float64).reshape(shape)
        spans.append((begin, end, name))

    covered = 0
    for begin, end, name in sorted(spans):
        if begin < covered:
            raise Error("%s: data of tensor '%s' overlaps the previous tensor" % (source, name))
        if begin > covered:
            raise Error("%s: gap in the data buffer before tensor '%s'" % (source, name))
        covered = end
    if covered != len(buffer):
        raise Error(
            "%s: data buffer has %d trailing bytes not owned by any tensor"
            % (source, len(buffer) - covered)
        )
    return tensors, metadata


def _write_atomic(path, data):
    """Writes `data` to `path` through a temporary file in the same folder and a rename (the
    temporary file is created with the process's umask, as a plain open would)."""
    folder, base = os.path.split(os.path.abspath(path))
    while True:
        tmp = os.path.join(folder, ".%s.%d.%s.tmp" % (base, os.getpid(), os.urandom(4).hex()))
        try:
            out = open(tmp, "xb")
            break
        except FileExistsError:
            continue
    try:
        with out:
            out.write(data)
            out.flush()
            os.fsync(out.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def save_file(tensors, path, metadata=None):
    """Writes :func:`serialize` ``(tensors, metadata)`` to `path` (atomically: a temporary
    file, then a rename). Returns the sha256 hex digest of the bytes written."""
    data = serialize(tensors, metadata)
    _write_atomic(os.fspath(path), data)
    return hashlib.sha256(data).hexdigest()


def load_file(path):
    """Reads a safetensors file; returns ``(tensors, metadata)`` as :func:`deserialize`."""
    path = os.fspath(path)
    try:
        with open(path, "rb") as f:
            data = f.read()
    except OSError as e:
        raise Error("cannot read %s (%s)" % (path, e.strerror or e)) from None
    return deserialize(data, source=path)
