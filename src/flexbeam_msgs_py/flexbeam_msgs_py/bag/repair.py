"""Recovery of a rosbag2 MCAP bag whose writer was killed (SIGKILL, power loss, OOM killer).

A killed run leaves no ``metadata.yaml`` and an ``.mcap`` file without its summary that stops
after its last complete chunk (rosbags writes both at close), which readers refuse.
`repair_bag` reads the file record by record (mcap's ``StreamReader``), keeps every complete
chunk up to the first damaged record and writes a new, closed bag with rosbags' writer
(version 9, the original compression, each topic's QoS and type hash), payloads byte for byte
at their log times: only the unfinished last chunk is lost. ``custom_data`` comes back from the
writer's side file (`flexbeam_msgs_py.bag.writer.CUSTOM_DATA_FILE`) or a ``rosbag2`` record.

``flexbeam bag repair BAG [--output DIR]``: in place by default (the damaged file kept as
``<name>.mcap.damaged``), or into a new directory; staged in a hidden ``.<name>.repair``
directory beside the target, so ``--output`` on another disk works when the source's is full.
"""

from __future__ import annotations

import argparse
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
import shutil
from typing import TYPE_CHECKING, BinaryIO

from mcap.records import Channel, Chunk, Footer, McapRecord, Message, Metadata, Schema
from mcap.stream_reader import StreamReader, breakup_chunk
from rosbags.rosbag2.metadata import parse_qos
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

if TYPE_CHECKING:
    from rosbags.interfaces import Connection
    from rosbags.rosbag2 import Writer

from flexbeam_msgs_py.bag.reader import MCAP_MAGIC, mcap_closed, yaml_strings
from flexbeam_msgs_py.bag.writer import CUSTOM_DATA_FILE, close_writer, open_writer
from flexbeam_msgs_py.errors import BagError

DAMAGED_SUFFIX = '.damaged'
"""Suffix given to the damaged file when a bag is repaired in place."""


@dataclass
class RepairReport:
    """What `repair_bag` found and recovered."""

    source: Path  # the damaged bag directory
    output: Path  # the repaired one (``source`` in place)
    chunks: int = 0  # complete chunks recovered
    messages: int = 0
    topics: dict[str, int] = field(default_factory=dict)  # messages per topic
    stopped_at: int = 0  # byte offset of the first unreadable record (file size if none)
    file_size: int = 0  # of the damaged file [bytes]
    reason: str = ''  # why reading stopped: 'complete' (the file has its footer), or the error
    custom_data: dict[str, str] = field(default_factory=dict)  # restored (empty: none held)

    def describe(self) -> str:
        """One paragraph for the terminal."""
        lost = self.file_size - self.stopped_at
        reason = self.reason
        if lost == 0 and reason == 'EndOfFile':
            reason = 'the file ends right after a complete record'
        topics = ', '.join(f'{topic} {count}' for topic, count in sorted(self.topics.items()))
        custom = (f'custom_data restored: {", ".join(sorted(self.custom_data))}'
                  if self.custom_data else
                  'no custom_data in the file (flexbeam eval will need --params-file)')
        return (
            f'recovered {self.messages} messages in {self.chunks} complete chunks '
            f'({topics or "no topics"}) into {self.output}; '
            f'stopped at byte {self.stopped_at} of {self.file_size} '
            f'({lost} bytes after it dropped): {reason}; {custom}'
        )


def needs_repair(bag: str | Path) -> bool:
    """Tell whether a bag directory lacks ``metadata.yaml`` or has an unclosed MCAP file."""
    path = Path(bag)
    if not (path / 'metadata.yaml').is_file():
        return True
    return any(not mcap_closed(mcap) for mcap in _mcap_files(path))


def repair_bag(bag: str | Path, output: str | Path | None = None) -> RepairReport:
    """Rebuild a closed, readable bag from the complete chunks of a killed run.

    ``bag`` holds one ``.mcap`` file; ``output`` is a new directory (default: in place, the
    damaged file kept as ``<name>.mcap.damaged``). BagError: no ``.mcap`` file, several, or
    nothing recoverable; or the output exists.
    """
    source = Path(bag)
    files = _mcap_files(source)
    if len(files) != 1:
        found = ', '.join(f.name for f in files) or 'none'
        raise BagError(f'{source}: expected one .mcap file in the bag directory, found {found}')
    damaged = files[0]
    in_place = output is None
    target = source if output is None else Path(output)
    if not in_place and target.exists():
        raise BagError(f'{target} exists already; choose a new --output directory')
    # Staged beside the target (the source itself in place): the same file system, so the
    # final move is a rename, and nothing is written to the source's disk for --output.
    staging_root = target.parent / f'.{target.name}.repair'
    if staging_root.exists():
        shutil.rmtree(staging_root)
    staging_root.mkdir(parents=True)
    # The writer names its file after its directory; stage under the final name.
    staging = staging_root / target.name
    try:
        report = _rewrite(damaged, staging)
        report.source = source
        report.output = target
        _install(staging, source, damaged, target, in_place=in_place)
    finally:
        shutil.rmtree(staging_root, ignore_errors=True)
    return report


def _rewrite(damaged: Path, staging: Path) -> RepairReport:
    report = RepairReport(source=damaged.parent, output=staging, file_size=damaged.stat().st_size)
    typestore = get_typestore(Stores.ROS2_JAZZY)  # its own: the bag's other types join it
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    connections: dict[int, Connection] = {}
    report.custom_data.update(yaml_strings(damaged.parent / CUSTOM_DATA_FILE))
    writer: Writer | None = None
    with damaged.open('rb') as stream:
        for compression, record in _complete_records(stream, report):
            if isinstance(record, Metadata) and record.name == 'rosbag2':  # a closed file's
                report.custom_data.update(yaml_strings(
                    record.metadata.get('serialized_metadata', ''), 'custom_data'))
            elif isinstance(record, Schema):
                schemas[record.id] = record
            elif isinstance(record, Channel):
                channels[record.id] = record
            elif isinstance(record, Message) and record.channel_id in channels:
                if writer is None:  # the original's chunk compression
                    writer = open_writer(staging, compress=compression == 'zstd')
                if record.channel_id not in connections:  # with its type hash and QoS
                    channel = channels[record.channel_id]
                    schema = schemas.get(channel.schema_id)
                    msgtype = schema.name if schema is not None else ''
                    if schema is not None and msgtype not in typestore.fielddefs:
                        typestore.register(get_types_from_msg(schema.data.decode(), msgtype))
                    qos = channel.metadata.get('offered_qos_profiles', '')
                    connections[record.channel_id] = writer.add_connection(
                        channel.topic, msgtype, typestore=typestore,
                        serialization_format=channel.message_encoding,
                        offered_qos_profiles=parse_qos(qos) if qos else [])
                writer.write(connections[record.channel_id], record.log_time, record.data)
                topic = channels[record.channel_id].topic
                report.topics[topic] = report.topics.get(topic, 0) + 1
                report.messages += 1
    if writer is None:
        raise BagError(f'{damaged}: no complete chunk to recover ({report.reason})')
    for key, value in report.custom_data.items():
        writer.set_custom_data(key, value)
    close_writer(writer)
    return report


def _complete_records(stream: BinaryIO, report: RepairReport) -> Iterator[tuple[str, McapRecord]]:
    """Yield (chunk compression, record) in file order up to the first damaged record.

    Chunks are expanded into their records; records outside chunks come with compression ''.
    """
    records = StreamReader(stream, emit_chunks=True, record_size_limit=2**32).records
    report.stopped_at = len(MCAP_MAGIC)
    while True:
        # Damaged bytes can fail in any way the parsers have (short reads, bad lengths, zstd
        # frame errors, bad UTF-8): each means the same thing here, stop before this record.
        try:
            record = next(records, None)
            inner = breakup_chunk(record) if isinstance(record, Chunk) else []
        except Exception as err:
            report.reason = f'{type(err).__name__}: {err}' if str(err) else type(err).__name__
            return
        if record is None or isinstance(record, Footer):  # the end, or the file's footer
            report.stopped_at, report.reason = report.file_size, 'complete'
            return
        compression = record.compression if isinstance(record, Chunk) else ''
        report.chunks += isinstance(record, Chunk)
        report.stopped_at = stream.tell()
        for item in inner or [record]:
            yield compression, item


def _mcap_files(path: Path) -> list[Path]:
    if not path.is_dir():
        raise BagError(f'{path}: not a bag directory')
    return sorted(path.glob('*.mcap'))


def _install(staging: Path, source: Path, damaged: Path, target: Path, *, in_place: bool) -> None:
    """Move the staged bag to its place; in place, keep the damaged file beside it."""
    if not in_place:
        shutil.move(staging, target)
        return
    damaged.rename(damaged.with_name(damaged.name + DAMAGED_SUFFIX))
    (source / CUSTOM_DATA_FILE).unlink(missing_ok=True)  # now in metadata.yaml
    for item in staging.iterdir():
        destination = source / item.name
        if destination.exists():
            destination.unlink()
        shutil.move(item, destination)


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add ``flexbeam bag repair BAG [--output DIR]`` to the ``flexbeam`` dispatcher."""
    bag = subparsers.add_parser('bag', help='rosbag2 bag utilities')
    actions = bag.add_subparsers(dest='bag_command', required=True, metavar='ACTION')
    repair = actions.add_parser(
        'repair', help='recover a bag whose recording was killed (every complete chunk)',
        description=__doc__.split('\n', 1)[0] if __doc__ else None)
    repair.add_argument('bag', type=Path, metavar='BAG', help='bag directory')
    repair.add_argument('--output', type=Path, default=None, metavar='DIR',
                        help='write the repaired bag here instead of repairing in place')
    repair.set_defaults(func=run_repair)


def run_repair(args: argparse.Namespace) -> int:
    """Run ``flexbeam bag repair``; print what was recovered; 0 on success."""
    if not needs_repair(args.bag) and args.output is None:
        print(f'{args.bag}: closed and complete, nothing to repair')
        return 0
    report = repair_bag(args.bag, args.output)
    print(report.describe())
    return 0
