"""Fast read of a rosbag2 MCAP bag's raw messages per topic, as numpy arrays (flexbeam eval).

rosbags' reader (`flexbeam_msgs_py.bag.BagReader`) parses ``metadata.yaml`` with a pure-Python
YAML parser and walks every record of every chunk in Python, then merges the chunks message by
message: ≈ 40 µs per message of the paper bag. This reader takes the same bytes from the MCAP
summary instead: the chunk index gives each chunk and its message index records, which list
every message's log time and offset in the decompressed chunk, so one chunk's messages of a
topic are found with a few numpy operations and no Python call per message. The result is that
of rosbags' ``messages``: per topic, the payloads in the order rosbags yields them (by log
time; equal times in file order, as its per-chunk stable sort and its merge of the chunks by
(time, chunk offset) give), only messages inside their chunk's time range. The file and its
decompressed chunks share one buffer (one allocation: few page faults); a zstd chunk is
decompressed into it by zstandard's stream reader where that is installed (else rosbags'
decompressor's bytes are copied in); each chunk's index entries of all channels are checked
against their records at once; each topic's payloads are then copied out of the chunks laid
back to back with one gather (docs/design.md, eval-read).

Everything the fast path relies on, and what rosbags checks on the way, is checked: header
profile (a header inside the file), footer, summary strings, chunk index against chunk record
(sizes, compression, CRC), message index against the records (channel, log time, complete
message heads, and records that tile the chunk), one MCAP channel per topic with the type,
format and QoS ``metadata.yaml`` gives, the chunks rosbags would skip. Anything else (sqlite3
storage, several storage files, compressed files, no summary or chunk index, a damaged file)
returns None, and the caller reads the bag with rosbags, which then reports what is wrong
exactly as before. One check is not repeated
(≈ 40 ms): rosbags parses the message definitions in the summary and compares their RIHS01
hashes with ``metadata.yaml``'s; a bag whose schema text alone is damaged is read here and
refused by rosbags (tests/msgs/test_mcap_read.py flips random bytes of a bag: in 600 trials
the two agree except in those 13).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
import functools
import itertools
from pathlib import Path
import struct
from typing import Any
import zlib

import numpy as np
from numpy.typing import NDArray
import yaml

MAGIC = b'\x89MCAP0\r\n'
_FOOTER_SIZE = 37  # opcode, length (u64), summary start, summary offset start, CRC, magic
_OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE, _OP_CHUNK, _OP_MESSAGE_INDEX = 0x03, 0x04, 0x05, 0x06, 0x07
_OP_CHUNK_INDEX = 0x08
_OP_HEADER, _OP_FOOTER = 0x01, 0x02
_MESSAGE_HEAD = 1 + 8 + 2 + 4 + 8 + 8  # opcode, length, channel, sequence, log and publish time
_U16, _U32, _U64 = struct.Struct('<H'), struct.Struct('<I'), struct.Struct('<Q')
_CHUNK_INDEX = struct.Struct('<QQQQ')  # message start/end time, chunk start offset, length


class _UnhandledError(Exception):
    """The fast path does not apply; the caller reads the bag with rosbags."""


@dataclass(frozen=True)
class TopicMessages:
    """One topic's messages: log times and the CDR payloads back to back.

    Attributes
    ----------
    log_ns : numpy.ndarray of int64, shape (K,)
        Log time of each message [ns].
    data : numpy.ndarray of uint8
        The payloads, concatenated in message order.
    starts : numpy.ndarray of int64, shape (K + 1,)
        Message k is ``data[starts[k]:starts[k + 1]]``.
    """

    log_ns: NDArray[np.int64]
    data: NDArray[np.uint8]
    starts: NDArray[np.int64]
    # The one payload size when the reader knows it (so `rows` need not find it out).
    _row_size: int | None = field(default=None, repr=False, compare=False)

    def __len__(self) -> int:
        return int(self.log_ns.size)

    def rows(self) -> NDArray[np.uint8] | None:
        """Return the payloads as a (K, L) array when they all have one size L (else None)."""
        if self._row_size is not None:
            return self.data.reshape(len(self), self._row_size)
        sizes = np.diff(self.starts)
        if sizes.size == 0 or not (sizes == sizes[0]).all():
            return None
        return self.data.reshape(sizes.size, int(sizes[0]))

    def payloads(self) -> list[bytes]:
        """Return the payloads as bytes, one per message (rosbags' ``messages`` data)."""
        data, bounds = self.data.tobytes(), self.starts.tolist()
        return [data[a:b] for a, b in itertools.pairwise(bounds)]


_ChunkInfo = tuple[int, int, int, int, str, dict[int, int], int, tuple[int, int], dict[int, int]]
# A chunk index: message start/end time, chunk offset and length, compression, message index
# offsets per channel, end of the message indexes, (compressed, uncompressed) size, counts.


@dataclass(frozen=True)
class McapBag:
    """A rosbag2 bag with one MCAP storage file whose summary this module can use.

    Attributes
    ----------
    path : Path
        The bag directory or bare ``.mcap`` file.
    topics : dict[str, str]
        Topic → message type (as `BagReader.topics`).
    custom_data : dict[str, str]
        ``metadata.yaml``'s ``custom_data`` (as `flexbeam_msgs_py.bag.read_custom_data`).
    """

    path: Path
    topics: dict[str, str]
    custom_data: dict[str, str]
    _file: Path
    _channels: dict[str, int]
    _chunks: tuple[_ChunkInfo, ...]

    def read(self, topics: list[str]) -> dict[str, TopicMessages] | None:
        """Every message of ``topics`` (each a key of `topics`), or None if not readable here.

        None means that a check failed (damaged or unusual file): read the bag with rosbags,
        which says what is wrong.
        """
        try:
            return self._read(topics)
        except (_UnhandledError, OSError, ValueError, IndexError, struct.error, zlib.error):
            return None

    def _read(self, topics: list[str]) -> dict[str, TopicMessages]:
        wanted = {self._channels[topic]: topic for topic in topics}
        # rosbags skips a chunk whose index counts none of the channels.
        needed = [info for info in self._chunks if any(info[8].get(cid, 0) for cid in wanted)]
        # The decompressed chunks go back to back into ``data``: each topic's payloads are
        # then copied out of it with one gather.
        content, data = _read_file(self._file, sum(info[7][1] for info in needed))
        parts: dict[int, list[_Part]] = {cid: [] for cid in wanted}
        base = 0
        for (start_time, end_time, offset, length, compression, index_offsets, index_end, sizes,
             _) in needed:
            chunk = data[base:base + sizes[1]]
            _decompress_chunk(content, offset, length, compression, sizes, chunk)
            indexed = _indexed_messages(chunk, _message_indexes(content, index_offsets,
                                                                index_end))
            for cid, part in _parts(indexed, base, offset, wanted, start_time,
                                    end_time).items():
                parts[cid].append(part)
            base += chunk.size
        return {topic: _topic_messages(data, parts[cid]) for cid, topic in wanted.items()}


def _read_file(file: Path, extra: int) -> tuple[memoryview, NDArray[np.uint8]]:
    # The file's bytes, and ``extra`` bytes after them for the decompressed chunks: one
    # allocation, which numpy backs with huge pages where the kernel allows (≥ 4 MiB): a few
    # page faults instead of one per 4 kB page. On this machine (a VM) those faults cost as
    # much as the decompression itself (docs/design.md, eval-read).
    with file.open('rb') as stream:
        size = stream.seek(0, 2)
        stream.seek(0)
        try:  # extra comes from the chunk index, checked against the chunk records later
            buffer = np.empty(size + extra, dtype=np.uint8)
        except MemoryError as err:  # a damaged size (untouched memory is only reserved)
            raise _UnhandledError from err
        content = buffer.data[:size]
        if stream.readinto(content) != size:
            raise _UnhandledError
    return content, buffer[size:]


# The head of a message record: opcode, record length, channel, sequence, log time (and then
# the publish time), read as fields of one unaligned structured item.
_HEAD = np.dtype({'names': ['op', 'length', 'channel', 'log_time'],
                  'formats': ['u1', '<u8', '<u2', '<u8'], 'offsets': [0, 1, 9, 15],
                  'itemsize': _MESSAGE_HEAD})


@dataclass(frozen=True)
class _Indexed:
    # One chunk's indexed messages, channel by channel in the message indexes' order: the
    # channel's entries are ``[bounds[cid][0]:bounds[cid][1]]`` of log time, record offset
    # in the chunk and payload size.
    bounds: dict[int, tuple[int, int]]
    times: NDArray[np.int64]
    positions: NDArray[np.int64]
    sizes: NDArray[np.int64]


def _indexed_messages(chunk: NDArray[np.uint8],
                      indexes: dict[int, NDArray[np.uint64]]) -> _Indexed:
    # Every channel's index entries at once, checked against the records they point to (rosbags
    # reads the records themselves): a message record with the entry's channel and log time,
    # a complete head, and all records tiling the chunk (`_check_tiling`).
    counts = [entries.shape[0] for entries in indexes.values()]
    ends = np.cumsum(counts).tolist()
    bounds = dict(zip(indexes, zip([0, *ends[:-1]], ends, strict=True), strict=True))
    entries = (np.concatenate(list(indexes.values())) if indexes
               else np.empty((0, 2), dtype=np.uint64)).astype(np.int64)
    times, positions = entries[:, 0], entries[:, 1]
    head = _rows(chunk, positions, _MESSAGE_HEAD).view(_HEAD)[:, 0]
    channels = np.repeat(np.fromiter(indexes, dtype=np.int64, count=len(indexes)), counts)
    record = head['length']
    if not ((head['op'] == _OP_MESSAGE).all() and (head['channel'] == channels).all()
            and (head['log_time'] == times).all()
            and ((record >= _MESSAGE_HEAD - 9) & (record <= chunk.size)).all()):
        raise _UnhandledError
    sizes = record.astype(np.int64) - (_MESSAGE_HEAD - 9)
    _check_tiling(chunk, positions, positions + _MESSAGE_HEAD + sizes)
    return _Indexed(bounds, times, positions, sizes)


def _parts(indexed: _Indexed, base: int, offset: int, wanted: dict[int, str],
           start_time: int, end_time: int) -> dict[int, _Part]:
    # One chunk's messages of each wanted channel; rosbags keeps a chunk's messages within
    # its declared time range only (checked for all channels at once: usually all are).
    inside = (indexed.times >= start_time) & (indexed.times <= end_time)
    everything = bool(inside.all())
    out = {}
    for cid in wanted:
        begin, end = indexed.bounds.get(cid, (0, 0))
        times = indexed.times[begin:end]
        positions, sizes = indexed.positions[begin:end], indexed.sizes[begin:end]
        if not everything:
            keep = inside[begin:end]
            times, positions, sizes = times[keep], positions[keep], sizes[keep]
        if times.size:
            out[cid] = _Part(offset, times, positions + (base + _MESSAGE_HEAD), sizes)
    return out


@dataclass(frozen=True)
class _Part:
    # One chunk's messages of one channel: the chunk's file offset, log times, where the
    # payloads start in the decompressed chunks laid back to back, and their sizes.
    offset: int
    times: NDArray[np.int64]
    starts: NDArray[np.int64]
    sizes: NDArray[np.int64]


def _rows(data: NDArray[np.uint8], starts: NDArray[np.int64], size: int) -> NDArray[np.uint8]:
    # data[starts[k]:starts[k] + size] as row k: the (zero-copy) size-byte windows as items
    # of one void dtype, so that the gather copies whole rows (2-4x a uint8 window view's
    # byte-wise copy, 5x a structured dtype's) instead of going through a (K, size) index
    # array.
    if starts.size and (starts.min() < 0 or starts.max() + size > data.size):
        raise _UnhandledError
    rows: NDArray[np.uint8] = _windows(data, size)[starts].view(np.uint8).reshape(starts.size,
                                                                                  size)
    return rows


def _windows(data: NDArray[np.uint8], size: int) -> NDArray[np.void]:
    # Every size-byte window of data, as one void item each (a view: no copy).
    return np.ndarray((max(data.size - size + 1, 0),), dtype=np.dtype((np.void, size)),
                      buffer=np.ascontiguousarray(data), strides=(1,))


def open_mcap_bag(path: str | Path) -> McapBag | None:
    """Open a bag for `McapBag.read` if its layout allows (module docstring), else None.

    Parameters
    ----------
    path : str or Path
        Bag directory (``metadata.yaml`` and one ``.mcap`` file) or bare ``.mcap`` file.
    """
    try:
        return _open(Path(path))
    except (_UnhandledError, OSError, ValueError, KeyError, TypeError, IndexError, AttributeError,
            UnicodeDecodeError, struct.error, yaml.YAMLError):
        return None


def _open(path: Path) -> McapBag:
    types: dict[str, str] | None = None
    custom: dict[str, str] = {}
    qos: dict[str, Any] | None = None
    if path.is_dir():
        file, types, qos = _metadata(path)
        custom = custom_data(path)
    elif path.is_file() and path.suffix == '.mcap':
        file = path
    else:
        raise _UnhandledError
    with file.open('rb') as stream:
        head = stream.read(len(MAGIC) + 9)
        size = stream.seek(0, 2)
        if (head[:len(MAGIC)] != MAGIC or size < len(MAGIC) + _FOOTER_SIZE
                or head[len(MAGIC)] != _OP_HEADER):
            raise _UnhandledError
        # The header record's profile: rosbags reads only 'ros2' files.
        stream.seek(len(MAGIC) + 9)
        # A header longer than the file is rosbags' "truncated record" (and reading it would
        # be a MemoryError for a damaged length).
        header_size = _U64.unpack_from(head, len(MAGIC) + 1)[0]
        if header_size > size - len(MAGIC) - 9:
            raise _UnhandledError
        header = stream.read(header_size)
        if _string(header, 0)[0] != 'ros2':
            raise _UnhandledError
        stream.seek(size - _FOOTER_SIZE)
        footer = stream.read(_FOOTER_SIZE)
        if footer[-8:] != MAGIC or footer[:9] != bytes([_OP_FOOTER, 20, 0, 0, 0, 0, 0, 0, 0]):
            raise _UnhandledError
        summary_start = _U64.unpack_from(footer, 9)[0]
        if not len(MAGIC) < summary_start <= size - _FOOTER_SIZE:
            raise _UnhandledError
        stream.seek(summary_start)
        summary = stream.read(size - _FOOTER_SIZE - summary_start)
    schemas, channels, chunks = _summary(summary)
    if not chunks:
        raise _UnhandledError
    by_topic: dict[str, int] = {}
    channel_types: dict[str, str] = {}
    for cid, (topic, schema_id, encoding, offered) in channels.items():
        if topic in by_topic or encoding != 'cdr':
            raise _UnhandledError  # two channels on one topic, or not CDR: rosbags decides
        # rosbags gives a topic of metadata.yaml the messages of the channel with its type,
        # format and QoS only (none if they differ).
        if qos is not None and topic in qos and _qos(offered) != qos[topic]:
            raise _UnhandledError
        by_topic[topic] = cid
        channel_types[topic] = schemas.get(schema_id, '__schemaless__')
    if types is None:
        types = channel_types
    elif types != channel_types:
        raise _UnhandledError
    return McapBag(path, types, custom, file, by_topic, tuple(chunks))


def custom_data(path: str | Path) -> dict[str, str]:
    """``custom_data`` of a bag directory's ``metadata.yaml``: `bag.read_custom_data`, cached.

    The same values (empty when there is no readable ``metadata.yaml`` or nothing stored);
    the file is parsed once per process for `open_mcap_bag` and this together (≈ 3.5 ms a
    parse of the paper bag's, which ``flexbeam eval`` needed three times).
    """
    try:
        info = _parsed_metadata(Path(path) / 'metadata.yaml')
    except (OSError, UnicodeDecodeError, yaml.YAMLError):
        return {}
    bag_info = info.get('rosbag2_bagfile_information') if isinstance(info, dict) else None
    custom = bag_info.get('custom_data') if isinstance(bag_info, dict) else None
    if not isinstance(custom, dict):
        return {}
    return {str(k): str(v) for k, v in custom.items()}


def _parsed_metadata(file: Path) -> Any:
    # libyaml's parse of metadata.yaml, cached while the file's size and mtime are unchanged.
    status = file.stat()
    return _parse_yaml(str(file), status.st_mtime_ns, status.st_size, status.st_ino)


@functools.lru_cache(maxsize=8)
def _parse_yaml(file: str, mtime_ns: int, size: int, inode: int) -> Any:
    loader = getattr(yaml, 'CSafeLoader', yaml.SafeLoader)
    return yaml.load(Path(file).read_text(encoding='utf-8'), Loader=loader)


def _metadata(path: Path) -> tuple[Path, dict[str, str], dict[str, Any]]:
    # The checks of rosbags' Reader.open that matter here, on metadata.yaml read by libyaml.
    info = _parsed_metadata(path / 'metadata.yaml')
    meta = info['rosbag2_bagfile_information']
    files = meta['relative_file_paths']
    # Values rosbags requires (it reports a missing key or a non-number).
    required = (meta['duration']['nanoseconds'],
                meta['starting_time']['nanoseconds_since_epoch'], meta['message_count'])
    if not all(isinstance(value, int) for value in required):
        raise _UnhandledError
    if (meta['version'] > 9 or meta['storage_identifier'] != 'mcap' or len(files) != 1
            or str(meta.get('compression_mode', '') or '').lower() not in ('', 'none')):
        raise _UnhandledError
    types, qos = {}, {}
    for entry in meta['topics_with_message_count']:
        topic = entry['topic_metadata']
        if topic['serialization_format'] != 'cdr' or topic['name'] in types:
            raise _UnhandledError
        types[str(topic['name'])] = str(topic['type'])
        qos[str(topic['name'])] = _qos(topic.get('offered_qos_profiles'))
    file = path / Path(files[0]).name
    if not file.is_file():
        raise _UnhandledError
    return file, types, qos


def _qos(profiles: Any) -> Any:
    # The offered QoS profiles as data (metadata.yaml holds them as a list or a YAML string,
    # an MCAP channel as a YAML string); none: an empty list, as rosbags' parse_qos.
    if isinstance(profiles, str):
        profiles = _parsed_qos(profiles)
    return profiles or []


@functools.lru_cache(maxsize=64)
def _parsed_qos(text: str) -> Any:
    # A bag's channels repeat a few QoS texts (the paper bag: 2 for 10 channels, 0.24 ms a
    # parse): each text parsed once per process. The result is only compared, never changed.
    return yaml.load(text, Loader=getattr(yaml, 'CSafeLoader', yaml.SafeLoader))


def _summary(summary: bytes) -> tuple[dict[int, str], dict[int, tuple[str, int, str, str]],
                                      list[_ChunkInfo]]:
    schemas: dict[int, str] = {}
    channels: dict[int, tuple[str, int, str, str]] = {}
    chunks = []
    position = 0
    while position < len(summary):
        op = summary[position]
        length = _U64.unpack_from(summary, position + 1)[0]
        body = summary[position + 9:position + 9 + length]
        if len(body) != length:
            raise _UnhandledError
        position += 9 + length
        # Every string rosbags decodes must decode (a damaged one is its error to report).
        if op == _OP_SCHEMA:
            name, at = _string(body, 2)
            _string(body, _string(body, at)[1])  # encoding, then the message definition
            schemas[_U16.unpack_from(body)[0]] = name
        elif op == _OP_CHANNEL:
            cid, schema_id = struct.unpack_from('<HH', body)
            topic, at = _string(body, 4)
            encoding, at = _string(body, at)
            end = at + 4 + _U32.unpack_from(body, at)[0]
            at += 4
            metadata = {}
            while at < end:  # the metadata map: key and value strings
                key, at = _string(body, at)
                metadata[key], at = _string(body, at)
            if at != end:
                raise _UnhandledError
            channels[cid] = (topic, schema_id, encoding, metadata.get('offered_qos_profiles', ''))
        elif op == _OP_CHUNK_INDEX:
            start_time, end_time, offset, length = _CHUNK_INDEX.unpack_from(body)
            size = _U32.unpack_from(body, 32)[0]
            pairs = struct.iter_unpack('<HQ', body[36:36 + size])
            index_offsets = dict(pairs)
            index_length = _U64.unpack_from(body, 36 + size)[0]
            compression, at = _string(body, 36 + size + 8)
            sizes = struct.unpack_from('<QQ', body, at)  # compressed, uncompressed
            index_end = offset + length + index_length
            chunks.append((start_time, end_time, offset, length, compression, index_offsets,
                           index_end, sizes, _channel_counts(index_offsets, index_end)))
    return schemas, channels, chunks


def _channel_counts(index_offsets: dict[int, int], index_end: int) -> dict[int, int]:
    # Messages per channel as rosbags derives them from the chunk index (the gaps between the
    # message index records); it skips a chunk whose count is zero for every wanted channel.
    ordered = sorted((at, cid) for cid, at in index_offsets.items())
    ends = [at for at, _ in ordered[1:]] + [index_end]
    return {cid: (end - at - 15) // 16 for (at, cid), end in zip(ordered, ends, strict=True)
            if end - at - 15}


def _string(body: bytes | memoryview, at: int) -> tuple[str, int]:
    size = _U32.unpack_from(body, at)[0]
    end = at + 4 + size
    if end > len(body):
        raise _UnhandledError
    return bytes(body[at + 4:end]).decode(), end


def _decompress_chunk(content: memoryview, offset: int, length: int, compression: str,
                      sizes: tuple[int, int], out: NDArray[np.uint8]) -> None:
    # The chunk record (opcode, length, start/end time, uncompressed size, CRC, compression,
    # compressed size, records) decompressed into ``out`` (its uncompressed size), with the
    # checks of rosbags' decompress.
    if content[offset] != _OP_CHUNK or _U64.unpack_from(content, offset + 1)[0] + 9 != length:
        raise _UnhandledError
    uncompressed_size, crc = struct.unpack_from('<QI', content, offset + 25)
    name, at = _string(content, offset + 37)
    if name != compression:
        raise _UnhandledError
    compressed_size = _U64.unpack_from(content, at)[0]
    # rosbags takes the sizes from the chunk index: they must be the record's.
    if (at + 8 + compressed_size > offset + length
            or sizes != (compressed_size, uncompressed_size)):
        raise _UnhandledError
    if compression not in _DECOMPRESS:
        raise _UnhandledError
    try:
        filled = _decompress_into(compression, content[at + 8:at + 8 + compressed_size], out)
    except Exception as err:  # each decompressor has its own error types for a bad frame
        raise _UnhandledError from err
    if filled != uncompressed_size or (crc and zlib.crc32(out.data) != crc):
        raise _UnhandledError


def _decompress_into(compression: str, data: memoryview, out: NDArray[np.uint8]) -> int:
    # Decompress data into out; return the size of the decompressed data (out is filled when
    # that is its size). zstandard's stream reader writes into out itself, where rosbags'
    # decompressor would return a new bytes object (fresh pages, ≈ 2.5 ms of page faults
    # for the paper bag's 7 MB); it reads one frame only, so only a chunk that is exactly one
    # frame goes there (rosbags' decompress also takes several and refuses trailing bytes).
    if compression == 'zstd' and _ZSTD_READER is not None and _one_frame(data):
        return _ZSTD_READER(data, out)
    raw = _DECOMPRESS[compression](data)
    if len(raw) == out.size:
        out[:] = np.frombuffer(raw, dtype=np.uint8)
    return len(raw)


def _message_indexes(content: memoryview, index_offsets: dict[int, int],
                     index_end: int) -> dict[int, NDArray[np.uint64]]:
    # Each channel's message index record: (log time, offset in the chunk) per message (a
    # view of the file's bytes, uint64).
    out = {}
    for cid, at in index_offsets.items():
        if content[at] != _OP_MESSAGE_INDEX:
            raise _UnhandledError
        length = _U64.unpack_from(content, at + 1)[0]
        channel, size = struct.unpack_from('<HI', content, at + 9)
        if channel != cid or size + 6 != length or at + 9 + length > index_end:
            raise _UnhandledError
        entries = np.frombuffer(content, dtype='<u8', count=size // 8, offset=at + 15)
        out[cid] = entries.reshape(-1, 2)
    return out


def _check_tiling(chunk: NDArray[np.uint8], positions: NDArray[np.int64],
                  ends: NDArray[np.int64]) -> None:
    # The indexed message records [positions, ends) and the other records must tile the chunk
    # exactly, so that its messages are the indexed ones (rosbags walks every record instead).
    # Starts and ends are sorted each on its own: when every gap between an end and the next
    # start holds whole records, the k-th end is the k-th record's (each has a positive
    # length), so pairing them by rank is their true pairing. (A stable sort: it merges the
    # channels' increasing runs, 3x numpy's default here.)
    positions, ends = np.sort(positions, kind='stable'), np.sort(ends, kind='stable')
    # Between the messages (and before the first, after the last) only other records.
    gaps = np.flatnonzero(np.concatenate(([positions[0] if positions.size else chunk.size],
                                          positions[1:] - ends[:-1],
                                          [chunk.size - (ends[-1] if ends.size else 0)])))
    starts = np.concatenate(([0], ends))
    stops = np.concatenate((positions, [chunk.size]))
    raw = chunk.data
    for g in gaps.tolist():
        at, stop = int(starts[g]), int(stops[g])
        while at < stop:
            if raw[at] == _OP_MESSAGE:
                raise _UnhandledError
            at += 9 + _U64.unpack_from(raw, at + 1)[0]
        if at != stop:
            raise _UnhandledError


def _topic_messages(data: NDArray[np.uint8], parts: list[_Part]) -> TopicMessages:
    if not parts:
        empty = np.empty(0, dtype=np.int64)
        return TopicMessages(empty, np.empty(0, dtype=np.uint8), np.zeros(1, dtype=np.int64))
    times, starts, sizes = (np.concatenate([getattr(part, name) for part in parts])
                            for name in ('times', 'starts', 'sizes'))
    offsets = np.repeat([part.offset for part in parts], [part.times.size for part in parts])
    # rosbags: each chunk's messages sorted by log time (stable: equal times in record order,
    # which within one chunk is the order of the starts), the chunks merged by (log time,
    # chunk offset).
    if not _in_order(times, offsets, starts):  # (a recorded topic's messages usually are)
        order = np.lexsort((starts, offsets, times))
        times, starts, sizes = times[order], starts[order], sizes[order]
    bounds = np.concatenate(([0], np.cumsum(sizes))).astype(np.int64)
    size = int(sizes[0])
    if size and (sizes == size).all():  # one payload size (a recorded topic): row copies
        return TopicMessages(times, _rows(data, starts, size).reshape(-1), bounds, size)
    return TopicMessages(times, data[_ranges(starts, sizes)], bounds)


def _ranges(starts: NDArray[np.int64], sizes: NDArray[np.int64]) -> NDArray[np.int64]:
    # The indices starts[k], ..., starts[k] + sizes[k] - 1 of every k, in order.
    ends = np.cumsum(sizes)
    total = int(ends[-1]) if ends.size else 0
    indices: NDArray[np.int64] = np.arange(total) + np.repeat(starts - ends + sizes, sizes)
    return indices


def _in_order(*keys: NDArray[np.int64]) -> bool:
    # Whether the rows are already sorted by the keys (first key first): then the lexsort's
    # order is the identity (a recorded topic's messages usually are).
    ahead = np.ones(keys[0].size - 1 if keys[0].size else 0, dtype=bool)  # undecided pairs
    ordered = np.zeros_like(ahead)
    for key in keys:
        step = np.diff(key)
        ordered |= ahead & (step > 0)
        ahead &= step == 0
        if not ahead.any():
            break  # every pair decided (strictly increasing log times: by the first key)
    return bool(ordered.all())


def _rosbags_zstd() -> Any:
    # rosbags' own choice: Python 3.14's compression.zstd, else backports.zstd (None: neither).
    try:
        from compression import zstd  # type: ignore[import-not-found]
    except ImportError:
        try:
            from backports import zstd  # type: ignore[no-redef, unused-ignore]
        except ImportError:
            return None
    return zstd


def _zstandard_reader() -> Callable[[memoryview, NDArray[np.uint8]], int] | None:
    # zstandard's stream reader (the mcap package's dependency) into a given buffer: the size
    # of the frame's content (one more than the buffer's when it has more), None without it.
    try:
        import zstandard
    except ImportError:
        return None

    def read_into(data: memoryview, out: NDArray[np.uint8]) -> int:
        view, filled = out.data, 0
        with zstandard.ZstdDecompressor().stream_reader(data) as reader:
            while filled < out.size and (count := reader.readinto(view[filled:])):
                filled += count
            if filled == out.size and reader.readinto(bytearray(1)):
                filled += 1  # the frame holds more than the chunk's declared size
        return filled

    return read_into


_ZSTD = _rosbags_zstd()
# The stream reader needs rosbags' module to tell that a chunk is exactly one frame.
_ZSTD_READER = _zstandard_reader() if hasattr(_ZSTD, 'get_frame_size') else None


def _one_frame(data: memoryview) -> bool:
    # Whether data is exactly one zstd frame (raises for a damaged frame header).
    return bool(_ZSTD.get_frame_size(data) == len(data))


def _zstd() -> Any:
    # rosbags' zstd decompress, else zstandard's.
    if _ZSTD is not None:
        return _ZSTD.decompress
    import zstandard

    return zstandard.ZstdDecompressor().decompress


def _lz4(data: bytes) -> bytes:
    from lz4.frame import decompress  # type: ignore[import-untyped]

    result: bytes = decompress(data)
    return result


_DECOMPRESS: dict[str, Any] = {'': bytes, 'zstd': _zstd(), 'lz4': _lz4}
