"""rosbag2 bags as ROS 2 Jazzy writes them: metadata version 9, MCAP storage, zstd chunks.

:class:`BagWriter` streams messages to disk through rosbags' ``Writer`` (chunks of about
1 MiB are flushed as they fill, so memory stays flat in the run's length); each topic carries
its offered QoS profile (in ``metadata.yaml`` and in the MCAP channel metadata) and its RIHS01
type hash. :meth:`BagWriter.write_block` appends many messages of several topics at once
(merged by time; the file is the one the same messages written one by one give, byte for
byte). :class:`BagReader` reads a bag directory (MCAP or sqlite3) or a bare ``.mcap`` file
and yields messages in time order, decoded into the classes of
:mod:`flexbeam_msgs_py.messages`. Problems raise :class:`~flexbeam_msgs_py.errors.BagError`.

``custom_data`` (the run's parameters) goes into ``metadata.yaml`` and the MCAP ``rosbag2``
record at close, as rosbags writes them, and, in an MCAP bag, also at once into a Metadata
record of its own (:data:`CUSTOM_DATA_RECORD`) in the data section, before the first chunk:
a killed run writes neither ``metadata.yaml`` nor the summary, and ``flexbeam bag repair``
restores ``custom_data`` from that record. The bag says ``ros_distro: jazzy`` (rosbags
writes ``rosbags``), the distribution whose format it is.

Needs the ``bag`` extra (rosbags).
"""

import bisect
from collections import defaultdict
from collections.abc import Iterable, Iterator, Mapping, Sequence
from functools import lru_cache
from io import BytesIO
import os
from pathlib import Path
import re
import shutil
import struct
from types import TracebackType
from typing import TYPE_CHECKING, Any, BinaryIO, Self

import numpy as np
import numpy.typing as npt
import yaml

from flexbeam_msgs_py.errors import BagError, FlexbeamError
from flexbeam_msgs_py.messages import deserialize, serialize, typestore
from flexbeam_msgs_py.qos import DEFAULT, QosProfile

if TYPE_CHECKING:
    from rosbags.interfaces import Connection, Qos
    from rosbags.rosbag2 import Writer

#: One topic's part of :meth:`BagWriter.write_block`: absolute topic name, receive times [ns]
#: (K,) and the K CDR messages as the rows of a uint8 array (K, L).
BlockEntry = tuple[str, npt.ArrayLike, npt.NDArray[np.uint8]]

#: Name of the MCAP Metadata record (data section, written when the value is set) that holds
#: a ``custom_data`` entry; its map is key → value. ``bag_repair`` reads it back.
CUSTOM_DATA_RECORD = 'flexbeam.custom_data'

#: ``ros_distro`` of the bags written here: the format is Jazzy's rosbag2 (metadata version 9).
ROS_DISTRO = 'jazzy'

#: Files a bag directory may hold; ``overwrite`` deletes a directory only if it holds no others.
_BAG_FILE_SUFFIXES = ('.mcap', '.db3', '.yaml', '.damaged', '.zstd')


#: An MCAP Message record's opcode, length and fields (channel id, sequence 0, log time,
#: publish time), as rosbags' MCAP storage writes them field by field.
_MCAP_MESSAGE = struct.Struct('<BQHIQQ')
_MCAP_MESSAGE_FIELDS = 22
#: A Message record's bytes before the data: opcode, length and the fields; of them, the
#: bytes before the two times.
_MCAP_RECORD_HEAD = 31
_MCAP_RECORD_FIXED = 15
#: rosbags closes a chunk once its uncompressed size passes this many bytes.
_MCAP_CHUNK_BYTES = 2**20
_U64 = struct.Struct('<Q')
_U32 = struct.Struct('<I')
_MCAP_FOOTER = 37  # opcode, length, summary start, summary offset start, CRC, magic
_INDEX_HEAD = struct.Struct('<BQHI')  # Message Index: opcode, length, channel id, bytes
_CHUNK_HEAD = struct.Struct('<QQQI')  # Chunk: start, end, uncompressed size, crc (0)
#: A block entry for the appender: channel id, receive times [ns] (K,), message rows (K, L).
_ChannelRows = tuple[int, npt.NDArray[np.int64], npt.NDArray[np.uint8]]
#: An entry's messages in a block: channel id, times [ns], start of each in the block's bytes.
_EntryStarts = tuple[int, npt.NDArray[np.int64], npt.NDArray[np.int64]]


class _IndexRun:
    """Message index entries of one entry of a block: log times and offsets in the chunk."""

    __slots__ = ('offsets', 'times')

    def __init__(self, times: npt.NDArray[np.int64], offsets: npt.NDArray[np.int64]) -> None:
        self.times = times
        self.offsets = offsets


class _BlockGroup:
    """Consecutive block entries with the same strictly increasing times, side by side.

    Row k of ``data`` holds the k-th message record of each entry, one after the other: the
    order of a stable merge (by time, ties in entry order). ``inner`` [bytes] is where each
    entry's record starts in a row, ``widths`` its record size.
    """

    __slots__ = ('cids', 'data', 'inner', 'times', 'widths')

    def __init__(self, times: npt.NDArray[np.int64],
                 entries: list[tuple[int, npt.NDArray[np.uint8]]]) -> None:
        self.times = times
        self.cids = [cid for cid, _ in entries]
        self.widths = [_MCAP_RECORD_HEAD + rows.shape[1] for _, rows in entries]
        self.inner = np.cumsum([0, *self.widths[:-1]]).tolist()
        count = times.shape[0]
        self.data = np.repeat(_group_template(tuple(self.cids), tuple(self.widths)), count,
                              axis=0)
        # Log time = publish time = the receive time, as rosbags writes them.
        stamps = np.repeat(times.astype('<u8').reshape(count, 1), 2, axis=1)
        stamp_bytes = stamps.view(np.uint8).reshape(count, 16)
        for (_, rows), start, width in zip(entries, self.inner, self.widths, strict=True):
            self.data[:, start + _MCAP_RECORD_FIXED:start + _MCAP_RECORD_HEAD] = stamp_bytes
            self.data[:, start + _MCAP_RECORD_HEAD:start + width] = rows


@lru_cache(maxsize=64)
def _group_template(cids: tuple[int, ...], widths: tuple[int, ...]) -> npt.NDArray[np.uint8]:
    # One row of a group with the fixed part of each record's header (opcode, length,
    # channel, sequence 0) in place, the times and the data zero.
    parts = [_MCAP_MESSAGE.pack(0x05, width - 9, cid, 0, 0, 0) + bytes(width - _MCAP_RECORD_HEAD)
             for cid, width in zip(cids, widths, strict=True)]
    return np.frombuffer(b''.join(parts), dtype=np.uint8).reshape(1, -1)


def _block_groups(entries: Sequence[_ChannelRows]) -> list[_BlockGroup]:
    # Runs of consecutive entries whose times are the same strictly increasing array share a
    # group (the runner's full-rate topics, and its field topics); any other entry is alone.
    groups: list[_BlockGroup] = []
    times: npt.NDArray[np.int64] | None = None
    members: list[tuple[int, npt.NDArray[np.uint8]]] = []
    increasing: bool | None = None
    for cid, entry_times, rows in entries:
        if not entry_times.shape[0]:
            continue
        if times is not None and (entry_times is times or (
                entry_times.shape == times.shape and bool((entry_times == times).all()))):
            if increasing is None:
                increasing = bool((times[1:] > times[:-1]).all())
            if increasing:
                members.append((cid, rows))
                continue
        if times is not None:
            groups.append(_BlockGroup(times, members))
        times, members, increasing = entry_times, [(cid, rows)], None
    if times is not None:
        groups.append(_BlockGroup(times, members))
    return groups


class _McapAppender:
    """rosbags' ``Writer.write`` + ``McapWriter.write`` (one message or a block), fewer calls.

    Writes the same bytes and keeps the same books (message times, per-channel statistics,
    chunk index, the writer's counts and time range), with the record header packed by one
    ``struct`` call instead of six: ≈ 8 → 4 µs per message here (docs/performance.md). A block
    of many messages (:meth:`write_block`) is laid out with numpy and appended in a few
    writes. The pending chunk's message index holds the (time, offset) tuples of single
    writes and the :class:`_IndexRun` arrays of blocks, so this class closes the chunks itself
    (:meth:`close_chunk`: the bytes of rosbags' ``McapWriter.close_chunk``). Built only when
    the writer is rosbags' MCAP writer with the attributes this relies on (rosbags 0.11);
    ``tests/msgs/test_bag.py`` and ``test_bag_block.py`` check that the bag files are
    byte-identical to those of rosbags' own path.
    """

    def __init__(self, writer: 'Writer', storage: Any) -> None:
        self._writer = writer
        self._storage = storage

    @classmethod
    def attach(cls, writer: 'Writer') -> '_McapAppender | None':
        """Return an appender for ``writer``'s open storage, or None to use ``writer.write``."""
        from rosbags.rosbag2.enums import CompressionMode

        try:
            from rosbags.rosbag2.storage_mcap import McapWriter
        except ImportError:
            return None
        storage = getattr(writer, 'storage', None)
        if type(storage) is not McapWriter:
            return None
        if getattr(writer, 'compression_mode', None) is CompressionMode.MESSAGE:
            return None
        needed = {writer: ('counts', 'min_timestamp', 'max_timestamp'),
                  storage: ('chunk', 'chunks', 'bio', 'channel_stats', 'message_start_time',
                            'message_end_time', 'compressor', 'compression')}
        if not all(hasattr(obj, name) for obj, names in needed.items() for name in names):
            return None
        chunk = storage.chunk
        if not all(hasattr(chunk, name) for name in ('bio', 'msgs', 'message_start_time',
                                                     'message_end_time')):
            return None
        return cls(writer, storage)

    def write(self, connection: 'Connection', timestamp: int, data: bytes | memoryview) -> None:
        """Append one message to the pending chunk (closing it when full)."""
        storage, writer, cid = self._storage, self._writer, connection.id
        storage.message_start_time = min(timestamp, storage.message_start_time)
        storage.message_end_time = max(timestamp, storage.message_end_time)
        storage.channel_stats[cid] += 1
        chunk = storage.chunk
        chunk.message_start_time = min(timestamp, chunk.message_start_time)
        chunk.message_end_time = max(timestamp, chunk.message_end_time)
        bio = chunk.bio
        chunk.msgs[cid].append((timestamp, bio.tell()))
        bio.write(_MCAP_MESSAGE.pack(0x05, _MCAP_MESSAGE_FIELDS + len(data), cid, 0, timestamp,
                                     timestamp))
        bio.write(data)
        if bio.tell() > _MCAP_CHUNK_BYTES:
            self.close_chunk()
        writer.counts[cid] += 1
        writer.min_timestamp = min(timestamp, writer.min_timestamp)
        writer.max_timestamp = max(timestamp, writer.max_timestamp)

    def write_block(self, entries: Sequence[_ChannelRows]) -> None:
        """
        Append the messages of many entries, merged by time (stable), closing full chunks.

        Parameters
        ----------
        entries : sequence of (channel id, times [ns] (K,), rows uint8 (K, L))
            Non-negative int64 times; each row is one message's CDR bytes.

        Notes
        -----
        The merge orders rows of groups (:class:`_BlockGroup`), so the block's bytes are a
        few slices of a few arrays: the bytes, in order, of :meth:`write` message by message.
        A chunk closes after the first message that takes it past 1 MiB, as in ``write``.
        """
        groups = _block_groups(entries)
        if not groups:
            return
        counts = [g.times.shape[0] for g in groups]
        times = groups[0].times if len(groups) == 1 else np.concatenate([g.times
                                                                         for g in groups])
        in_order = len(groups) == 1 and bool((times[1:] >= times[:-1]).all())
        order = None if in_order else np.argsort(times, kind='stable')
        sizes = np.repeat([g.data.shape[1] for g in groups], counts)
        if order is not None:
            sizes = sizes[order]
        ends = np.cumsum(sizes)  # of the rows in merged order, in the block's byte stream
        starts = ends - sizes
        if order is None:
            stream = groups[0].data.reshape(-1)
            row_starts = starts
        else:
            stream = _merged_stream(groups, counts, order)
            row_starts = np.empty_like(starts)
            row_starts[order] = starts
        # Where each entry's messages start in the stream (rows in group order).
        first_rows = np.cumsum([0, *counts[:-1]]).tolist()
        messages = [(cid, g.times, row_starts[r0:r0 + g.times.shape[0]] + inner)
                    for g, r0 in zip(groups, first_rows, strict=True)
                    for cid, inner in zip(g.cids, g.inner, strict=True)]
        span = (int(times.min()), int(times.max()))
        self._append_stream(stream, messages, span, ends, order, groups, counts)
        self._count(messages, span)

    def _append_stream(self, stream: npt.NDArray[np.uint8], messages: list[_EntryStarts],
                       span: tuple[int, int], ends: npt.NDArray[np.int64],
                       order: npt.NDArray[np.intp] | None, groups: list[_BlockGroup],
                       counts: list[int]) -> None:
        # Write the stream into chunks: up to the first message that ends past the 1 MiB
        # mark, close the chunk, go on with the rest in a fresh one.
        total = int(ends[-1])
        base = 0
        while True:
            chunk = self._storage.chunk
            offset = chunk.bio.tell()
            limit = base + _MCAP_CHUNK_BYTES - offset  # a message ending past it closes
            full = total > limit
            cut = self._cut(limit, ends, order, groups, counts) if full else total
            chunk.bio.write(stream[base:cut].data)
            low, high = chunk.message_start_time, chunk.message_end_time
            if base == 0 and cut == total:  # the whole block in this chunk (the usual case)
                for cid, times, starts in messages:
                    chunk.msgs[cid].append(_IndexRun(times, starts + offset))
                low, high = min(low, span[0]), max(high, span[1])
            else:
                for cid, times, starts in messages:
                    inside = (starts >= base) & (starts < cut)
                    if inside.any():
                        chunk.msgs[cid].append(_IndexRun(times[inside],
                                                         starts[inside] + (offset - base)))
                        low = min(low, int(times[inside].min()))
                        high = max(high, int(times[inside].max()))
            chunk.message_start_time, chunk.message_end_time = low, high
            if not full:
                return
            self.close_chunk()
            if cut == total:
                return
            base = cut

    @staticmethod
    def _cut(limit: int, ends: npt.NDArray[np.int64], order: npt.NDArray[np.intp] | None,
             groups: list[_BlockGroup], counts: list[int]) -> int:
        # End of the first message that ends past ``limit``: in the first row (merged order)
        # that does, the first of its records that does.
        m = int(np.searchsorted(ends, limit, side='right'))
        row = m if order is None else int(order[m])
        group = groups[int(np.searchsorted(np.cumsum(counts), row, side='right'))]
        row_start = int(ends[m]) - group.data.shape[1]
        for inner, width in zip(group.inner, group.widths, strict=True):
            if row_start + inner + width > limit:
                return int(row_start + inner + width)
        raise AssertionError('the row that ends past the limit has no record that does')

    def _count(self, messages: list[_EntryStarts], span: tuple[int, int]) -> None:
        storage, writer = self._storage, self._writer
        low, high = span
        storage.message_start_time = min(low, storage.message_start_time)
        storage.message_end_time = max(high, storage.message_end_time)
        writer.min_timestamp = min(low, writer.min_timestamp)
        writer.max_timestamp = max(high, writer.max_timestamp)
        for cid, entry_times, _ in messages:
            storage.channel_stats[cid] += entry_times.shape[0]
            writer.counts[cid] += entry_times.shape[0]

    def flush(self) -> None:
        """Close the pending chunk if it holds anything (as rosbags' close does first)."""
        if self._storage.chunk.bio.tell():
            self.close_chunk()

    def close_chunk(self) -> None:
        """Compress and write the pending chunk, its message indexes and its chunk index.

        The records of rosbags' ``McapWriter.close_chunk``, with the message index written
        from arrays: channels in the order of their first message in the chunk, each
        channel's entries in write order.
        """
        storage = self._storage
        chunk = storage.chunk
        data = chunk.bio.getvalue()
        compressed = storage.compressor(data)
        compression = storage.compression.encode()
        head = b''.join((_CHUNK_HEAD.pack(chunk.message_start_time, chunk.message_end_time,
                                          len(data), 0),
                         struct.pack('<I', len(compression)), compression,
                         _U64.pack(len(compressed))))
        bio = storage.bio
        chunk_start = bio.tell()
        bio.write(b'\x06' + _U64.pack(len(head) + len(compressed)) + head)
        bio.write(compressed)
        chunk_end = bio.tell()
        indexes = sorted(((*_index_pairs(items), cid) for cid, items in chunk.msgs.items()),
                         key=lambda index: index[0])
        offsets = []
        for _, pairs, cid in indexes:
            offsets.append(struct.pack('<HQ', cid, bio.tell()))
            size = pairs.nbytes
            bio.write(_INDEX_HEAD.pack(0x07, 6 + size, cid, size))
            bio.write(pairs.data)
        summary = BytesIO()
        summary.write(b''.join((
            struct.pack('<QQQQI', chunk.message_start_time, chunk.message_end_time, chunk_start,
                        chunk_end - chunk_start, 10 * len(offsets)),
            *offsets, _U64.pack(bio.tell() - chunk_end), struct.pack('<I', len(compression)),
            compression, _U64.pack(len(compressed)), _U64.pack(len(data)))))
        storage.chunks.append(summary)
        storage.chunk = type(chunk)(2**63 - 1, 0, BytesIO(), defaultdict(list))


def _index_pairs(items: list[Any]) -> tuple[int, npt.NDArray[np.uint64]]:
    # (first offset, (n, 2) '<u8' array of (log time, offset) in write order) of one
    # channel's message index: single writes' tuples and blocks' _IndexRun arrays.
    singles = [item for item in items if type(item) is tuple]
    runs = [item for item in items if type(item) is _IndexRun]
    times = [np.array([t for t, _ in singles], dtype=np.int64), *(r.times for r in runs)]
    offsets = [np.array([o for _, o in singles], dtype=np.int64), *(r.offsets for r in runs)]
    pairs = np.empty((sum(t.shape[0] for t in times), 2), dtype='<u8')
    pairs[:, 0] = np.concatenate(times)
    pairs[:, 1] = np.concatenate(offsets)
    if runs:  # a block entry's rows are written in time order, not necessarily row order
        pairs = pairs[np.argsort(pairs[:, 1], kind='stable')]
    return int(pairs[0, 1]), pairs


def _merged_stream(groups: list[_BlockGroup], counts: list[int],
                   order: npt.NDArray[np.intp]) -> npt.NDArray[np.uint8]:
    # The block's bytes in merged order: runs of rows consecutive in the concatenation of
    # the groups (split where a run crosses into the next group), joined.
    group_starts = np.cumsum([0, *counts]).tolist()
    bounds = [0, *(np.flatnonzero(np.diff(order) != 1) + 1).tolist(), order.shape[0]]
    pieces = []
    for a, b, row in zip(bounds[:-1], bounds[1:], order[bounds[:-1]].tolist(), strict=True):
        left = b - a
        while left:
            g = bisect.bisect_right(group_starts, row) - 1
            local = row - group_starts[g]
            take = min(left, counts[g] - local)
            pieces.append(groups[g].data[local:local + take].data)
            row, left = row + take, left - take
    return np.frombuffer(b''.join(pieces), dtype=np.uint8)


def open_writer(writer: 'Writer') -> None:
    """Open a rosbags ``Writer`` whose storage records ``ros_distro`` as :data:`ROS_DISTRO`.

    rosbags writes ``ros_distro: rosbags`` into the storage's copy of the metadata (the MCAP
    ``rosbag2`` record, the sqlite3 metadata table); the storage's close gets the text with
    the distribution replaced. :func:`close_writer` does the same for ``metadata.yaml``.
    """
    writer.open()
    storage = writer.storage
    close = storage.close  # type: ignore[union-attr]

    def close_as_distro(version: int, metadata: str) -> None:
        close(version, _with_distro(metadata))

    setattr(storage, 'close', close_as_distro)  # noqa: B010 (an instance's method replaced)


def close_writer(writer: 'Writer', extra_metadata_records: int = 0) -> None:
    """Close a writer opened by :func:`open_writer`; ``metadata.yaml`` says :data:`ROS_DISTRO`.

    Parameters
    ----------
    writer : rosbags.rosbag2.Writer
        The open writer.
    extra_metadata_records : int
        Metadata records written into its MCAP file besides rosbags' own ``rosbag2`` record
        (:data:`CUSTOM_DATA_RECORD`): the summary's statistics then count them too.
    """
    mcap = getattr(writer.storage, 'path', None)
    writer.close()
    text = writer.metapath.read_text(encoding='utf-8')
    temporary = writer.metapath.with_suffix('.yaml.tmp')
    temporary.write_text(_with_distro(text), encoding='utf-8')
    os.replace(temporary, writer.metapath)
    if extra_metadata_records and isinstance(mcap, Path) and mcap.suffix == '.mcap':
        _count_metadata_records(mcap, 1 + extra_metadata_records)


def _with_distro(metadata: str) -> str:
    # The one line of rosbags' metadata YAML (indented in metadata.yaml, not in the record).
    return _DISTRO_LINE.sub(rf'\g<1>ros_distro: {ROS_DISTRO}', metadata, count=1)


_DISTRO_LINE = re.compile(r'^( *)ros_distro: rosbags$', re.MULTILINE)


def _write_custom_data_record(bio: BinaryIO, key: str, value: str) -> None:
    # An MCAP Metadata record (opcode 0x0C: name, then the map's byte length and its key and
    # value strings), appended to the file between chunks, where the data section allows it.
    entry = _mcap_string(key) + _mcap_string(value)
    body = _mcap_string(CUSTOM_DATA_RECORD) + _U32.pack(len(entry)) + entry
    bio.write(b'\x0c' + _U64.pack(len(body)) + body)


def _mcap_string(text: str) -> bytes:
    data = text.encode()
    return _U32.pack(len(data)) + data


def _count_metadata_records(mcap: Path, count: int) -> None:
    # rosbags' statistics record counts one Metadata record (its own): set the file's count.
    # Footer (its summary CRC is 0: not checked) → summary offset records → the statistics
    # group; metadata_count is the u32 after message_count (u64), schema_count (u16),
    # channel_count and attachment_count (u32).
    with mcap.open('r+b') as stream:
        size = stream.seek(0, 2)
        stream.seek(size - _MCAP_FOOTER + 17)  # opcode, length, summary start
        offsets_start = _U64.unpack(stream.read(8))[0]
        stream.seek(offsets_start)
        offsets = stream.read(size - _MCAP_FOOTER - offsets_start)
        at = 0
        while at + 26 <= len(offsets) and offsets[at] == 0x0E:
            group, start = offsets[at + 9], _U64.unpack_from(offsets, at + 10)[0]
            if group == 0x0B:
                stream.seek(start + 9 + 8 + 2 + 4 + 4)
                stream.write(_U32.pack(count))
                return
            at += 9 + _U64.unpack_from(offsets, at + 1)[0]


def _import_rosbags() -> None:
    try:
        import rosbags  # noqa: F401
    except ImportError:
        raise FlexbeamError("bags need rosbags: pip install 'flexbeam[bag]'") from None


class BagWriter:
    """Write a rosbag2 bag (version 9, MCAP, zstd chunk compression), streaming.

    Parameters
    ----------
    path : str or Path
        Bag directory to create; it must not exist unless ``overwrite``.
    overwrite : bool
        Replace an existing bag directory (refused if it holds anything but bag files).
    compress : bool
        zstd chunk compression of MCAP storage (rosbag2 compresses MCAP chunks, never single
        messages); sqlite3 storage is written uncompressed.
    storage : {'mcap', 'sqlite3'}
        Storage plugin; ``mcap`` is Jazzy's default.
    direct : bool
        Append MCAP messages with :class:`_McapAppender` (same bytes, fewer calls); False
        leaves every write to rosbags' ``Writer.write``.

    Examples
    --------
    >>> with BagWriter('run') as bag:                               # doctest: +SKIP
    ...     bag.add_topic('/clock', 'rosgraph_msgs/msg/Clock')
    ...     bag.write('/clock', t_ns, clock_msg(t))
    """

    def __init__(
        self, path: str | Path, *, overwrite: bool = False, compress: bool = True,
        storage: str = 'mcap', direct: bool = True,
    ) -> None:
        _import_rosbags()
        from rosbags.rosbag2 import StoragePlugin, Writer, WriterError
        from rosbags.rosbag2.enums import CompressionFormat, CompressionMode

        self.path = Path(path)
        if self.path.exists():
            if not overwrite:
                raise BagError(f'bag {self.path} exists already; pass --overwrite to replace it')
            _remove_bag(self.path)
        plugin = {'mcap': StoragePlugin.MCAP, 'sqlite3': StoragePlugin.SQLITE3}.get(storage)
        if plugin is None:
            raise BagError(f'bag storage {storage!r}: expected mcap or sqlite3')
        self._storage_plugin = storage
        try:
            self._writer: Writer | None = Writer(self.path, version=9, storage_plugin=plugin)
            if compress and plugin is StoragePlugin.MCAP:
                self._writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
            open_writer(self._writer)
        except (WriterError, OSError) as err:
            raise BagError(f'bag {self.path}: cannot create ({err})') from None
        self._appender = _McapAppender.attach(self._writer) if direct else None
        self._connections: dict[str, Connection] = {}
        self._types: dict[str, str] = {}
        self.counts: dict[str, int] = {}
        self._custom_records = 0  # CUSTOM_DATA_RECORD records in the MCAP file
        # close() may be reached from a signal handler that interrupted write(): then the
        # close is deferred to the end of that write, so no chunk is cut in half.
        self._writing = False
        self._close_requested = False

    @property
    def closed(self) -> bool:
        """Whether the bag has been closed (metadata.yaml and the MCAP summary written)."""
        return self._writer is None

    def add_topic(self, topic: str, type_name: str, qos: QosProfile = DEFAULT) -> None:
        """Declare a topic (absolute name), its message type and offered QoS."""
        writer = self._open_writer()
        if topic in self._connections:
            raise BagError(f'bag {self.path}: topic {topic} added twice')
        self._connections[topic] = writer.add_connection(
            topic, type_name, typestore=typestore(), offered_qos_profiles=[qos.to_rosbags()])
        self._types[topic] = type_name
        self.counts[topic] = 0

    def set_custom_data(self, key: str, value: str) -> None:
        """Store a string in ``metadata.yaml``'s ``custom_data`` (e.g. the run's parameters).

        In an MCAP bag it is also written to the file at once (a :data:`CUSTOM_DATA_RECORD`
        record, flushed), where it survives a killed run for ``flexbeam bag repair``.
        """
        from rosbags.rosbag2.errors import WriterError

        writer = self._open_writer()
        try:
            writer.set_custom_data(key, value)
        except WriterError as err:
            raise BagError(f'bag {self.path}: custom_data {key!r}: {err}') from None
        bio = getattr(writer.storage, 'bio', None)
        if self._storage_plugin == 'mcap' and bio is not None:
            _write_custom_data_record(bio, key, value)
            bio.flush()
            self._custom_records += 1

    def write(self, topic: str, t_ns: int, msg: Any) -> None:
        """Serialise ``msg`` to CDR and append it to ``topic`` at receive time ``t_ns`` [ns]."""
        self.write_raw(topic, t_ns, serialize(msg, self._type_of(topic)))

    def write_raw(self, topic: str, t_ns: int, data: bytes | memoryview) -> None:
        """Append already serialised CDR bytes to ``topic`` at ``t_ns`` [ns]."""
        writer = self._open_writer()
        connection = self._connections.get(topic)
        if connection is None:
            raise BagError(f'bag {self.path}: topic {topic} was not added')
        self._writing = True
        try:
            if self._appender is not None:
                self._appender.write(connection, t_ns, data)
            else:
                writer.write(connection, t_ns, data)
            self.counts[topic] += 1
        finally:
            self._writing = False
        if self._close_requested:
            self.close()

    def write_block(self, entries: Sequence[BlockEntry]) -> None:
        """
        Append many messages of several topics, merged in time order.

        Parameters
        ----------
        entries : sequence of (topic, t_ns, rows)
            Absolute topic name, receive times [ns] (int, shape (K,)) and the K CDR messages
            as the rows of a uint8 array (K, L). Every message is written; the order is that
            of the times, ties in the order of ``entries`` (and of the rows): a stable merge,
            so the bag is the one :meth:`write_raw` message by message in that order gives.
        """
        self._open_writer()
        for topic, _, _ in entries:
            if topic not in self._connections:
                raise BagError(f'bag {self.path}: topic {topic} was not added')
        if not entries:
            return
        # Our own copy of each times array (the pending chunk's index keeps them), one per
        # array given: entries that share one keep sharing it (the appender's cheap check).
        copies: dict[int, npt.NDArray[np.int64]] = {}
        times = []
        for (topic, t_ns, rows) in entries:
            copy = copies.get(id(t_ns))
            if copy is None:
                copy = copies[id(t_ns)] = np.array(t_ns, dtype=np.int64).reshape(-1)
                if copy.shape[0] and copy.min() < 0:
                    raise BagError(f'bag {self.path}: topic {topic}: negative receive time')
            if not (isinstance(rows, np.ndarray) and rows.dtype == np.uint8 and rows.ndim == 2
                    and rows.shape[0] == copy.shape[0]):
                raise BagError(f'bag {self.path}: topic {topic}: {copy.shape[0]} times for '
                               f'rows of shape {np.shape(rows)} (needs uint8 rows, one each)')
            times.append(copy)
        self._writing = True
        try:
            if self._appender is not None:
                self._appender.write_block([(self._connections[topic].id, t_ns, rows)
                                            for (topic, _, rows), t_ns in zip(entries, times,
                                                                              strict=True)])
            else:
                self._write_one_by_one(entries, times)
            for (topic, _, _), t_ns in zip(entries, times, strict=True):
                self.counts[topic] += t_ns.shape[0]
        finally:
            self._writing = False
        if self._close_requested:
            self.close()

    def _write_one_by_one(self, entries: Sequence[BlockEntry],
                          times: list[npt.NDArray[np.int64]]) -> None:
        # rosbags' own Writer.write per message, in the merged order (no appender).
        writer = self._open_writer()
        order = np.argsort(np.concatenate(times), kind='stable')
        which = np.repeat(np.arange(len(entries)), [t.shape[0] for t in times])[order]
        row = np.concatenate([np.arange(t.shape[0]) for t in times])[order]
        for i, k in zip(which.tolist(), row.tolist(), strict=True):
            topic, _, rows = entries[i]
            writer.write(self._connections[topic], int(times[i][k]), rows[k].tobytes())

    def close(self) -> None:
        """Finish the bag (MCAP summary, ``metadata.yaml``). Idempotent.

        Safe from a signal handler: if it interrupts a write, the bag is closed right after
        that write completes.
        """
        if self._writer is None:
            return
        if self._writing:
            self._close_requested = True
            return
        writer, self._writer = self._writer, None
        try:
            if self._appender is not None:
                self._appender.flush()
            close_writer(writer, self._custom_records)
        except OSError as err:
            raise BagError(f'bag {self.path}: cannot finish ({err})') from None

    def __enter__(self) -> Self:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    def _open_writer(self) -> 'Writer':
        if self._writer is None:
            raise BagError(f'bag {self.path} is closed')
        return self._writer

    def _type_of(self, topic: str) -> str:
        try:
            return self._types[topic]
        except KeyError:
            raise BagError(f'bag {self.path}: topic {topic} was not added') from None


def _remove_bag(path: Path) -> None:
    if not path.is_dir():
        raise BagError(f'bag {path} exists and is not a bag directory; not replacing it')
    foreign = [p.name for p in path.iterdir() if p.is_dir() or p.suffix not in _BAG_FILE_SUFFIXES]
    if foreign:
        raise BagError(f'bag {path}: not replacing a directory that holds {sorted(foreign)!r}')
    shutil.rmtree(path)


def read_custom_data(path: str | Path) -> dict[str, str]:
    """
    Return ``custom_data`` of a bag's ``metadata.yaml`` without opening its storage.

    Parameters
    ----------
    path : str or Path
        Bag directory (a bare ``.mcap`` file has no ``metadata.yaml``).

    Returns
    -------
    dict
        Key → string; empty when there is no (readable) ``metadata.yaml`` or nothing stored
        (:class:`BagReader` then says what is wrong with the bag).
    """
    # rosbags' reader does not expose custom_data, and opening it parses metadata.yaml with a
    # pure-Python YAML parser (≈ 0.3 s here); libyaml's loader reads the same file directly.
    metadata = Path(path) / 'metadata.yaml'
    if not metadata.is_file():
        return {}
    loader = getattr(yaml, 'CSafeLoader', yaml.SafeLoader)
    try:
        info = yaml.load(metadata.read_text(encoding='utf-8'), Loader=loader)
    except (yaml.YAMLError, UnicodeDecodeError):
        return {}
    if not isinstance(info, dict):
        return {}
    bag_info = info.get('rosbag2_bagfile_information')
    custom = bag_info.get('custom_data') if isinstance(bag_info, dict) else None
    if not isinstance(custom, dict):
        return {}
    return {str(k): str(v) for k, v in custom.items()}


def _repair_hint(path: Path) -> str:
    # A bag whose MCAP file does not end with the magic was never closed (a killed run):
    # name the command that recovers it (on its directory, which a bare file names too).
    directory = path if path.is_dir() else path.parent
    files = sorted(directory.glob('*.mcap')) if path.is_dir() else [path]
    for file in files:
        try:
            with file.open('rb') as stream:
                size = stream.seek(0, 2)
                stream.seek(max(size - len(_MAGIC), 0))
                unclosed = stream.read() != _MAGIC
        except OSError:
            continue
        if file.suffix == '.mcap' and unclosed:
            return (f' (unclosed MCAP file: interrupted recording? try: flexbeam bag repair '
                    f'{directory})')
    return ''


_MAGIC = b'\x89MCAP0\r\n'


class BagReader:
    """Read a rosbag2 bag: a directory (MCAP or sqlite3 storage) or a bare ``.mcap`` file.

    Parameters
    ----------
    path : str or Path
        Bag directory or ``.mcap`` file.

    Raises
    ------
    BagError
        Missing path, no ``metadata.yaml``, corrupt or truncated storage.
    """

    def __init__(self, path: str | Path) -> None:
        _import_rosbags()
        from rosbags.highlevel import AnyReader

        self.path = Path(path)
        if not self.path.exists():
            raise BagError(f'bag {self.path} does not exist')
        if self.path.is_dir() and not (self.path / 'metadata.yaml').exists():
            hint = (' (interrupted recording? try: flexbeam bag repair '
                    f'{self.path})' if any(self.path.glob('*.mcap')) else '')
            raise BagError(f'bag {self.path} has no metadata.yaml{hint}')
        try:
            self._reader: AnyReader = AnyReader([self.path])
            self._reader.open()
        except Exception as err:  # rosbags raises many types for a damaged file
            raise BagError(f'bag {self.path} cannot be read: {err}{_repair_hint(self.path)}'
                           ) from None
        self._by_topic = {c.topic: c for c in self._reader.connections}

    @property
    def topics(self) -> dict[str, str]:
        """Topic name → message type."""
        return {topic: c.msgtype for topic, c in self._by_topic.items()}

    @property
    def message_counts(self) -> dict[str, int]:
        """Topic name → number of messages (from the bag's metadata)."""
        return {topic: c.msgcount for topic, c in self._by_topic.items()}

    @property
    def type_hashes(self) -> dict[str, str]:
        """Topic name → RIHS01 type hash ('' when the bag has none)."""
        return {topic: c.digest for topic, c in self._by_topic.items()}

    @property
    def start_ns(self) -> int:
        """Time of the first message [ns]."""
        return int(self._reader.start_time)

    @property
    def end_ns(self) -> int:
        """Time just after the last message [ns] (rosbags' convention: last + 1)."""
        return int(self._reader.end_time)

    @property
    def custom_data(self) -> dict[str, str]:
        """``custom_data`` of ``metadata.yaml`` (empty for a bare ``.mcap`` or none stored)."""
        return read_custom_data(self.path)

    def qos(self, topic: str) -> list['Qos']:
        """Offered QoS profiles stored for ``topic``."""
        return list(getattr(self._connection(topic).ext, 'offered_qos_profiles', []))

    def require(self, expected: Mapping[str, str]) -> None:
        """Check that each topic exists with the given type; BagError naming what differs."""
        for topic, type_name in expected.items():
            actual = self._connection(topic).msgtype
            if actual != type_name:
                raise BagError(f'bag {self.path}: topic {topic} has type {actual}, '
                               f'expected {type_name}')

    def raw_messages(
        self, topics: Iterable[str] | None = None,
    ) -> Iterator[tuple[str, int, bytes]]:
        """Yield ``(topic, t_ns, cdr_bytes)`` in time order (all topics if None)."""
        connections = [] if topics is None else [self._connection(t) for t in topics]
        try:
            for connection, t_ns, data in self._reader.messages(connections=connections):
                yield connection.topic, t_ns, data
        except Exception as err:  # truncated chunk, bad compression, bad index
            raise BagError(f'bag {self.path} is damaged: {err}') from None

    def messages(self, topics: Iterable[str] | None = None) -> Iterator[tuple[str, int, Any]]:
        """Yield ``(topic, t_ns, msg)`` in time order, decoded (all topics if None)."""
        types = self.topics
        for topic, t_ns, data in self.raw_messages(topics):
            yield topic, t_ns, deserialize(data, types[topic])

    def close(self) -> None:
        """Close the storage files. Idempotent."""
        if self._reader.stack is not None:
            self._reader.close()

    def __enter__(self) -> Self:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    def _connection(self, topic: str) -> 'Connection':
        try:
            return self._by_topic[topic]
        except KeyError:
            raise BagError(f'bag {self.path} has no topic {topic}; it has '
                           f'{sorted(self._by_topic)!r}') from None
