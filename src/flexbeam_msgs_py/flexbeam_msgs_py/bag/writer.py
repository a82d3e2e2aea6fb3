"""Write rosbag2 bags as ROS 2 Jazzy does: metadata version 9, MCAP storage, zstd chunks.

:class:`BagWriter` streams through rosbags' public ``Writer`` (memory flat in the run's
length), each topic with its offered QoS and RIHS01 type hash. ``custom_data`` also goes at
once to a side file (:data:`CUSTOM_DATA_FILE`) that survives a killed run for ``flexbeam bag
repair`` (docs/robustness.md); the close rewrites rosbags' ``ros_distro: rosbags`` line of
``metadata.yaml`` to ``jazzy``, whose format the bag has.
"""

from collections.abc import Sequence
import os
from pathlib import Path
import re
import shutil
from types import TracebackType
from typing import TYPE_CHECKING, Any, Self

import numpy as np
import numpy.typing as npt
import yaml

from flexbeam_msgs_py.errors import BagError, FlexbeamError
from flexbeam_msgs_py.messages import serialize, typestore
from flexbeam_msgs_py.qos import DEFAULT, QosProfile

if TYPE_CHECKING:
    from rosbags.interfaces import Connection
    from rosbags.rosbag2 import Writer

#: One topic's part of :meth:`BagWriter.write_block`: absolute topic name, receive times [ns]
#: (K,) and the K CDR messages as the rows of a uint8 array (K, L).
BlockEntry = tuple[str, npt.ArrayLike, npt.NDArray[np.uint8]]

#: ``ros_distro`` of the bags written here: the format is Jazzy's rosbag2 (metadata version 9).
ROS_DISTRO = 'jazzy'

#: ``custom_data`` key of the run's parameters (``flexbeam sil`` writes, ``flexbeam eval`` reads).
PARAMETERS_KEY = 'flexbeam.parameters'

#: Side file of an open bag: its ``custom_data`` (YAML map), for ``flexbeam bag repair``.
CUSTOM_DATA_FILE = 'custom_data.yaml'

#: Files a bag directory may hold; ``overwrite`` deletes a directory only if it holds no others.
_BAG_FILE_SUFFIXES = ('.mcap', '.db3', '.yaml', '.damaged', '.zstd', '.tmp')

_DISTRO_LINE = re.compile(r'^( *)ros_distro: rosbags$', re.MULTILINE)


def open_writer(path: Path, *, compress: bool = True, storage: str = 'mcap') -> 'Writer':
    """Return an open rosbags ``Writer`` of a new bag directory (version 9)."""
    try:
        from rosbags.rosbag2 import StoragePlugin, Writer, WriterError
        from rosbags.rosbag2.enums import CompressionFormat, CompressionMode
    except ImportError:
        raise FlexbeamError("bags need rosbags: pip install 'flexbeam[bag]'") from None
    plugin = {'mcap': StoragePlugin.MCAP, 'sqlite3': StoragePlugin.SQLITE3}.get(storage)
    if plugin is None:
        raise BagError(f'bag storage {storage!r}: expected mcap or sqlite3')
    try:
        writer = Writer(path, version=9, storage_plugin=plugin)
        if compress and plugin is StoragePlugin.MCAP:
            writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        writer.open()
    except (WriterError, OSError) as err:
        raise BagError(f'bag {path}: cannot create ({err})') from None
    return writer


def close_writer(writer: 'Writer') -> None:
    """Close a rosbags ``Writer``; ``metadata.yaml`` then says :data:`ROS_DISTRO`."""
    try:
        writer.close()
        text = writer.metapath.read_text(encoding='utf-8')
        _replace(writer.metapath, _DISTRO_LINE.sub(rf'\g<1>ros_distro: {ROS_DISTRO}', text,
                                                   count=1))
        (writer.path / CUSTOM_DATA_FILE).unlink(missing_ok=True)
    except OSError as err:
        raise BagError(f'bag {writer.path}: cannot finish ({err})') from None


class BagWriter:
    """Write a rosbag2 bag directory (version 9, MCAP or sqlite3 storage), streaming.

    ``overwrite`` replaces an existing bag directory (refused if it holds anything but bag
    files); ``compress``: zstd chunks of MCAP storage (rosbag2 never compresses single
    messages; sqlite3 is written uncompressed).
    """

    def __init__(self, path: str | Path, *, overwrite: bool = False, compress: bool = True,
                 storage: str = 'mcap') -> None:
        self.path = Path(path)
        if self.path.exists():
            if not overwrite:
                raise BagError(f'bag {self.path} exists already; pass --overwrite to replace it')
            _remove_bag(self.path)
        self._writer: Writer | None = open_writer(self.path, compress=compress, storage=storage)
        self._connections: dict[str, Connection] = {}
        self._custom_data: dict[str, str] = {}
        self.counts: dict[str, int] = {}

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
        # rosbags generates a type's (de)serialisers on first use (≈ 7 ms): now, not at the
        # first message (inside the timed loop of `flexbeam sil`).
        typestore().get_msgdef(type_name)
        self.counts[topic] = 0

    def set_custom_data(self, key: str, value: str) -> None:
        """Store a string in ``metadata.yaml``'s ``custom_data`` (e.g. the run's parameters).

        Written at once to :data:`CUSTOM_DATA_FILE` too, where it survives a killed run.
        """
        from rosbags.rosbag2 import WriterError

        writer = self._open_writer()
        try:
            writer.set_custom_data(key, value)
        except WriterError as err:
            raise BagError(f'bag {self.path}: custom_data {key!r}: {err}') from None
        self._custom_data[key] = value
        _replace(self.path / CUSTOM_DATA_FILE, yaml.safe_dump(self._custom_data))

    def write(self, topic: str, t_ns: int, msg: Any) -> None:
        """Serialise ``msg`` to CDR and append it to ``topic`` at receive time ``t_ns`` [ns]."""
        self.write_raw(topic, t_ns, serialize(msg, self._connection(topic).msgtype))

    def write_raw(self, topic: str, t_ns: int, data: bytes | memoryview) -> None:
        """Append already serialised CDR bytes to ``topic`` at ``t_ns`` [ns]."""
        connection = self._connection(topic)
        self._open_writer().write(connection, t_ns, data)
        self.counts[topic] += 1

    def write_block(self, entries: Sequence[BlockEntry]) -> None:
        """Append many messages of several topics (:data:`BlockEntry`), merged in time order.

        Ties keep the order of ``entries`` (and of the rows): a stable merge, so the bag is the
        one :meth:`write_raw` message by message in that order gives.
        """
        writer = self._open_writer()
        connections = [self._connection(topic) for topic, _, _ in entries]
        times = [np.asarray(t_ns, dtype=np.int64).reshape(-1) for _, t_ns, _ in entries]
        for (topic, _, rows), t_ns in zip(entries, times, strict=True):
            if not (isinstance(rows, np.ndarray) and rows.dtype == np.uint8 and rows.ndim == 2
                    and rows.shape[0] == t_ns.shape[0]):
                raise BagError(f'bag {self.path}: topic {topic}: {t_ns.shape[0]} times for '
                               f'rows of shape {np.shape(rows)} (needs uint8 rows, one each)')
            if t_ns.shape[0] and t_ns.min() < 0:
                raise BagError(f'bag {self.path}: topic {topic}: negative receive time')
        if not entries:
            return
        stamps = np.concatenate(times)
        order = np.argsort(stamps, kind='stable')
        which = np.repeat(np.arange(len(entries)), [t.shape[0] for t in times])[order]
        row = np.concatenate([np.arange(t.shape[0]) for t in times])[order]
        # One bytes object per topic, sliced per message: cheaper than a numpy row each.
        blobs = [(rows.tobytes(), rows.shape[1]) for _, _, rows in entries]
        write = writer.write
        for i, k, t_ns in zip(which.tolist(), row.tolist(), stamps[order].tolist(), strict=True):
            blob, size = blobs[i]
            write(connections[i], t_ns, blob[k * size:(k + 1) * size])
        for (topic, _, _), t in zip(entries, times, strict=True):
            self.counts[topic] += t.shape[0]

    def close(self) -> None:
        """Finish the bag (MCAP summary, ``metadata.yaml``). Idempotent."""
        if self._writer is not None:
            writer, self._writer = self._writer, None
            close_writer(writer)

    def __enter__(self) -> Self:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()

    def _open_writer(self) -> 'Writer':
        if self._writer is None:
            raise BagError(f'bag {self.path} is closed')
        return self._writer

    def _connection(self, topic: str) -> 'Connection':
        self._open_writer()
        try:
            return self._connections[topic]
        except KeyError:
            raise BagError(f'bag {self.path}: topic {topic} was not added') from None


def _replace(path: Path, text: str) -> None:
    # Through a temporary file: a kill leaves the old file or the new one, never half of one.
    temporary = path.with_suffix(path.suffix + '.tmp')
    temporary.write_text(text, encoding='utf-8')
    os.replace(temporary, path)


def _remove_bag(path: Path) -> None:
    if not path.is_dir():
        raise BagError(f'bag {path} exists and is not a bag directory; not replacing it')
    foreign = [p.name for p in path.iterdir() if p.is_dir() or p.suffix not in _BAG_FILE_SUFFIXES]
    if foreign:
        raise BagError(f'bag {path}: not replacing a directory that holds {sorted(foreign)!r}')
    shutil.rmtree(path)
