"""Read rosbag2 bags with rosbags' public ``Reader``, decoded by its typestore.

:class:`BagReader` yields a bag's messages in time order, raw or as rosbags' classes (rclpy's
attribute names, so the readers of :mod:`flexbeam_msgs_py.conversions` take them);
:func:`read_topics` is ``flexbeam eval``'s whole read in one call. BagError names ``flexbeam
bag repair`` for an unclosed file.
"""

from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass, field
import gc
from pathlib import Path
from types import TracebackType
from typing import TYPE_CHECKING, Any, Generic, Self, TypeVar

import yaml

from flexbeam_msgs_py.errors import BagError, FlexbeamError, MessageError
from flexbeam_msgs_py.messages import deserialize, typestore

if TYPE_CHECKING:
    from rosbags.interfaces import Connection, Qos

T = TypeVar('T')

MCAP_MAGIC = b'\x89MCAP0\r\n'
"""First (and last) eight bytes of an MCAP file."""


def read_custom_data(path: str | Path) -> dict[str, str]:
    """Return ``custom_data`` of a bag directory's ``metadata.yaml``, not opening its storage.

    Empty when there is no (readable) ``metadata.yaml`` (a bare ``.mcap`` has none) or nothing
    is stored (:class:`BagReader` then says what is wrong with the bag).
    """
    # rosbags' Reader does not expose custom_data; libyaml reads the file in ≈ 4 ms.
    return yaml_strings(Path(path) / 'metadata.yaml', 'rosbag2_bagfile_information',
                        'custom_data')


def yaml_strings(source: Path | str, *keys: str) -> dict[str, str]:
    """Return the map at ``keys`` of a YAML file (Path) or text, as strings; {} if unreadable."""
    try:
        text = source.read_text(encoding='utf-8') if isinstance(source, Path) else source
        value = yaml.load(text, Loader=getattr(yaml, 'CSafeLoader', yaml.SafeLoader))
    except (OSError, UnicodeDecodeError, yaml.YAMLError):
        return {}
    for key in keys:
        value = value.get(key) if isinstance(value, dict) else None
    return {str(k): str(v) for k, v in value.items()} if isinstance(value, dict) else {}


def mcap_closed(file: Path) -> bool:
    """Tell whether an MCAP file ends with the magic, i.e. whether its writer closed it."""
    with file.open('rb') as stream:
        size = stream.seek(0, 2)
        stream.seek(max(size - len(MCAP_MAGIC), 0))
        return size >= 2 * len(MCAP_MAGIC) and stream.read() == MCAP_MAGIC


def _repair_hint(path: Path) -> str:
    # An unclosed MCAP file is a killed run: name the command that recovers it (on its
    # directory, which a bare file names too).
    directory = path if path.is_dir() else path.parent
    for file in sorted(directory.glob('*.mcap')) if path.is_dir() else [path]:
        try:
            unclosed = file.suffix == '.mcap' and not mcap_closed(file)
        except OSError:
            continue
        if unclosed:
            return (f' (unclosed MCAP file: interrupted recording? try: flexbeam bag repair '
                    f'{directory})')
    return ''


class BagReader:
    """Read a rosbag2 bag: a directory (MCAP or sqlite3 storage) or a bare ``.mcap`` file.

    BagError: missing path, no ``metadata.yaml``, corrupt or truncated storage.
    """

    def __init__(self, path: str | Path) -> None:
        try:
            from rosbags.rosbag2 import Reader
        except ImportError:
            raise FlexbeamError("bags need rosbags: pip install 'flexbeam[bag]'") from None
        self.path = Path(path)
        if not self.path.exists():
            raise BagError(f'bag {self.path} does not exist')
        if self.path.is_dir() and not (self.path / 'metadata.yaml').exists():
            hint = (' (interrupted recording? try: flexbeam bag repair '
                    f'{self.path})' if any(self.path.glob('*.mcap')) else '')
            raise BagError(f'bag {self.path} has no metadata.yaml{hint}')
        try:
            self._reader = Reader(self.path)
            self._reader.open()
        except Exception as err:  # rosbags raises many types for a damaged file
            raise BagError(f'bag {self.path} cannot be read: {err}{_repair_hint(self.path)}'
                           ) from None
        self._by_topic = {c.topic: c for c in self._reader.connections}
        #: Topic → message type, number of messages (metadata), RIHS01 type hash ('' if none).
        self.topics = {topic: c.msgtype for topic, c in self._by_topic.items()}
        self.message_counts = {topic: c.msgcount for topic, c in self._by_topic.items()}
        self.type_hashes = {topic: c.digest for topic, c in self._by_topic.items()}

    @property
    def start_ns(self) -> int:
        """Time of the first message [ns]."""
        return int(self._reader.start_time)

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

    def raw_messages(self, topics: Iterable[str] | None = None
                     ) -> Iterator[tuple[str, int, bytes]]:
        """Yield ``(topic, t_ns, cdr_bytes)`` in time order (all topics if None)."""
        connections = [] if topics is None else [self._connection(t) for t in topics]
        try:
            for connection, t_ns, data in self._reader.messages(connections=connections):
                yield connection.topic, t_ns, data
        except Exception as err:  # truncated chunk, bad compression, bad index
            raise BagError(f'bag {self.path} is damaged: {err}') from None

    def messages(self, topics: Iterable[str] | None = None) -> Iterator[tuple[str, int, Any]]:
        """Yield ``(topic, t_ns, msg)`` in time order, deserialised (all topics if None)."""
        types = self.topics
        for topic, t_ns, data in self.raw_messages(topics):
            yield topic, t_ns, deserialize(data, types[topic])

    def close(self) -> None:
        """Close the storage files. Idempotent."""
        if self._reader.is_open:
            self._reader.close()

    def __enter__(self) -> Self:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()

    def _connection(self, topic: str) -> 'Connection':
        try:
            return self._by_topic[topic]
        except KeyError:
            raise BagError(f'bag {self.path} has no topic {topic}; it has '
                           f'{sorted(self._by_topic)!r}') from None


@dataclass
class TopicValues(Generic[T]):
    """One topic of a bag through its reader (:func:`read_topics`), in time order."""

    log_ns: list[int] = field(default_factory=list)  # receive time of each message kept [ns]
    values: list[T] = field(default_factory=list)  # what the reader returned for each
    bad: int = 0  # messages left out: not decodable, or MessageError from the reader


@dataclass(frozen=True)
class BagTopics:
    """What :func:`read_topics` read."""

    types: dict[str, str]  # every topic of the bag → its message type
    topics: dict[str, TopicValues[Any]]  # each wanted topic the bag has
    custom_data: dict[str, str]  # flexbeam sil stores its parameters there


def read_topics(path: str | Path,
                wanted: Mapping[str, tuple[str, Callable[[Any], Any]]]) -> BagTopics:
    """Read the wanted topics of a bag, each message through its topic's reader.

    ``wanted``: topic → (expected type, reader); the reader takes the deserialised message
    (e.g. `conversions.tip_values`) and returns its arrays, or raises MessageError when it
    breaks the contract. Topics the bag lacks are left out. BagError: unreadable or damaged
    bag, or a wanted topic of another type.
    """
    with BagReader(path) as reader:
        types = reader.topics
        present = [topic for topic in wanted if topic in types]
        reader.require({topic: wanted[topic][0] for topic in present})
        store = _bag_typestore([reader._connection(topic) for topic in present])
        read = {topic: TopicValues[Any]() for topic in present}
        converters = {topic: wanted[topic][1] for topic in present}
        # Tens of thousands of small objects that all stay alive: the cyclic collector would
        # rescan them again and again and find no cycle (≈ 8 % of the read of bags/paper).
        enabled = gc.isenabled()
        gc.disable()
        try:
            for topic, t_ns, data in reader.raw_messages(present):
                into = read[topic]
                try:
                    value = converters[topic](deserialize(data, types[topic], store))
                except MessageError:
                    into.bad += 1
                    continue
                into.log_ns.append(t_ns)
                into.values.append(value)
        finally:
            if enabled:
                gc.enable()
        return BagTopics(types, read, reader.custom_data)


def _bag_typestore(connections: list['Connection']) -> Any:
    # A typestore of the bag's own message definitions: a quarter of the time of the whole
    # Jazzy store for a few types, and right for a bag of another distribution; the Jazzy
    # store when a definition is missing or does not parse.
    from rosbags.interfaces import MessageDefinitionFormat
    from rosbags.typesys import Stores, TypesysError, get_types_from_msg, get_typestore

    types: dict[str, Any] = {}
    try:
        for connection in connections:
            if connection.msgdef.format is not MessageDefinitionFormat.MSG:
                return typestore()
            types.update(get_types_from_msg(connection.msgdef.data, connection.msgtype))
    except TypesysError:
        return typestore()
    store = get_typestore(Stores.EMPTY)
    store.register(types)
    return store
