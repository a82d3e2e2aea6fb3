"""rosbag2 bags as ROS 2 Jazzy writes them: metadata version 9, MCAP storage, zstd chunks.

:class:`BagWriter` streams messages to disk through rosbags' ``Writer`` (chunks of about
1 MiB are flushed as they fill, so memory stays flat in the run's length); each topic carries
its offered QoS profile (in ``metadata.yaml`` and in the MCAP channel metadata) and its RIHS01
type hash. :class:`BagReader` reads a bag directory (MCAP or sqlite3) or a bare ``.mcap`` file
and yields messages in time order, decoded into the classes of
:mod:`flexbeam_msgs_py.messages`. Problems raise :class:`~flexbeam_msgs_py.errors.BagError`.

Needs the ``bag`` extra (rosbags).
"""

from collections.abc import Iterable, Iterator, Mapping, Sequence
from pathlib import Path
import shutil
import struct
from types import TracebackType
from typing import TYPE_CHECKING, Any, Self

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

#: Files a bag directory may hold; ``overwrite`` deletes a directory only if it holds no others.
_BAG_FILE_SUFFIXES = ('.mcap', '.db3', '.yaml', '.damaged', '.zstd')


#: An MCAP Message record's opcode, length and fields (channel id, sequence 0, log time,
#: publish time), as rosbags' MCAP storage writes them field by field.
_MCAP_MESSAGE = struct.Struct('<BQHIQQ')
_MCAP_MESSAGE_FIELDS = 22
#: rosbags closes a chunk once its uncompressed size passes this many bytes.
_MCAP_CHUNK_BYTES = 2**20


class _McapAppender:
    """rosbags' ``Writer.write`` + ``McapWriter.write`` of one message, in fewer Python calls.

    Writes the same bytes and keeps the same books (message times, per-channel statistics,
    chunk index, the writer's counts and time range), with the record header packed by one
    ``struct`` call instead of six: ≈ 8 → 4 µs per message here (docs/performance.md). Built only
    when the writer is rosbags' MCAP writer with the attributes this relies on (rosbags
    0.11); ``tests/msgs/test_bag.py`` checks that the bag files are byte-identical to those of
    rosbags' own path.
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
                  storage: ('chunk', 'channel_stats', 'message_start_time', 'message_end_time',
                            'close_chunk')}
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
            storage.close_chunk()
        writer.counts[cid] += 1
        writer.min_timestamp = min(timestamp, writer.min_timestamp)
        writer.max_timestamp = max(timestamp, writer.max_timestamp)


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
        try:
            self._writer: Writer | None = Writer(self.path, version=9, storage_plugin=plugin)
            if compress and plugin is StoragePlugin.MCAP:
                self._writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
            self._writer.open()
        except (WriterError, OSError) as err:
            raise BagError(f'bag {self.path}: cannot create ({err})') from None
        self._appender = _McapAppender.attach(self._writer) if direct else None
        self._connections: dict[str, Connection] = {}
        self._types: dict[str, str] = {}
        self.counts: dict[str, int] = {}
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
        """Store a string in ``metadata.yaml``'s ``custom_data`` (e.g. the run's parameters)."""
        self._open_writer().set_custom_data(key, value)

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
        writer = self._open_writer()
        for topic, _, _ in entries:
            if topic not in self._connections:
                raise BagError(f'bag {self.path}: topic {topic} was not added')
        if not entries:
            return
        times = [np.asarray(t_ns, dtype=np.int64).reshape(-1) for _, t_ns, _ in entries]
        for (topic, _, rows), t_ns in zip(entries, times, strict=True):
            if np.ndim(rows) != 2 or np.shape(rows)[0] != t_ns.size:
                raise BagError(f'bag {self.path}: topic {topic}: {t_ns.size} times for rows '
                               f'of shape {np.shape(rows)}')
        order = np.argsort(np.concatenate(times), kind='stable')
        which = np.concatenate([np.full(t.size, i) for i, t in enumerate(times)])[order]
        row = np.concatenate([np.arange(t.size) for t in times])[order]
        stamps = np.concatenate(times)[order]
        self._writing = True
        try:
            for i, k, t_ns in zip(which.tolist(), row.tolist(), stamps.tolist(), strict=True):
                topic, _, rows = entries[i]
                data = np.asarray(rows[k], dtype=np.uint8).tobytes()
                if self._appender is not None:
                    self._appender.write(self._connections[topic], t_ns, data)
                else:
                    writer.write(self._connections[topic], t_ns, data)
                self.counts[topic] += 1
        finally:
            self._writing = False
        if self._close_requested:
            self.close()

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
            writer.close()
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
            raise BagError(f'bag {self.path} cannot be read: {err}') from None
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
