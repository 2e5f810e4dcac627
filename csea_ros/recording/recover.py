"""Rewrite an MCAP file left by a killed recorder into a complete, indexed file.

A file without footer and summary (recorder killed with SIGKILL, power loss) is read record by
record up to its last complete chunk; schemas, channels, metadata and messages are written to a
new file with summary and footer, which every reader (rosbags, Foxglove, ``mcap_ros2``,
``ros2 bag info``) opens::

    python -m csea_ros.recording.recover broken.mcap fixed.mcap
"""
from __future__ import annotations

import argparse
import os
import sys
from dataclasses import dataclass, field

from mcap.exceptions import McapError
from mcap.records import Channel, Message, Metadata, Schema
from mcap.stream_reader import CRCValidationError, StreamReader
from mcap.writer import CompressionType, Writer

__all__ = ['RecoveryReport', 'main', 'recover']


@dataclass
class RecoveryReport:
    messages: int = 0
    complete: bool = False          # the source had its footer (nothing was lost)
    error: str = ''                 # why reading stopped early, if it did
    per_topic: dict[str, int] = field(default_factory=dict)


def recover(src: str | os.PathLike[str], dst: str | os.PathLike[str],
            compression: str = 'zstd') -> RecoveryReport:
    """Copy every readable record of ``src`` into a new complete MCAP file ``dst``."""
    if os.path.exists(dst):
        raise FileExistsError(f'{dst} exists; refusing to overwrite it')
    report = RecoveryReport()
    comp = {'zstd': CompressionType.ZSTD, 'lz4': CompressionType.LZ4,
            'none': CompressionType.NONE}[compression]
    schema_ids: dict[int, int] = {}
    channel_ids: dict[int, int] = {}
    topics: dict[int, str] = {}
    with open(src, 'rb') as fin, open(dst, 'wb') as fout:
        writer = Writer(fout, compression=comp)
        writer.start(profile='ros2', library='csea_ros.recording.recover')
        try:
            for record in StreamReader(fin, validate_crcs=True).records:
                if isinstance(record, Schema) and record.id not in schema_ids:
                    schema_ids[record.id] = writer.register_schema(
                        record.name, record.encoding, record.data)
                elif isinstance(record, Channel) and record.id not in channel_ids:
                    channel_ids[record.id] = writer.register_channel(
                        record.topic, record.message_encoding,
                        schema_ids.get(record.schema_id, 0), dict(record.metadata))
                    topics[record.id] = record.topic
                elif isinstance(record, Message) and record.channel_id in channel_ids:
                    writer.add_message(channel_ids[record.channel_id], record.log_time,
                                       record.data, record.publish_time, record.sequence)
                    report.messages += 1
                    topic = topics[record.channel_id]
                    report.per_topic[topic] = report.per_topic.get(topic, 0) + 1
                elif isinstance(record, Metadata):
                    writer.add_metadata(record.name, dict(record.metadata))
            report.complete = True
        except (McapError, CRCValidationError, ValueError, EOFError) as err:
            report.error = f'{type(err).__name__}: {err}' if str(err) else type(err).__name__
        writer.finish()
    return report


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('src')
    parser.add_argument('dst')
    parser.add_argument('--compression', choices=('zstd', 'lz4', 'none'), default='zstd')
    args = parser.parse_args(argv)
    try:
        report = recover(args.src, args.dst, args.compression)
    except (OSError, McapError) as err:
        print(f'recover: error: {err}', file=sys.stderr)
        return 1
    state = 'complete source' if report.complete else f'source cut off ({report.error})'
    print(f'{args.dst}: {report.messages} messages recovered, {state}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
