"""Stream the messages of an MCAP file in log-time order, whether or not it has an index.

A robot log is often damaged: the recorder was killed (no summary, a cut-off last chunk), the
copy was interrupted, a disk flipped a bit. ``mcap`` 1.6's readers handle the healthy file, but
without a summary ``NonSeekingReader`` sorts *all* messages in memory for log-time order, and a
truncated file raises part-way with no byte offset. So this module reads the records itself,
parsed by ``mcap``'s record classes, chunk CRCs checked and chunks decompressed by ``mcap``
(``get_chunk_data_stream``), in one of two ways:

- indexed (the summary's chunk index is present and sane): the chunks that hold wanted
  channels, in start-time order, merged by log time: ``SeekingReader.iter_messages``'s
  algorithm, about twice as fast;
- linear (no usable summary): every record in file order, merged the same way, reading the
  readable prefix of a truncated file (with the complete messages of a cut-off chunk) and
  recording where the loss starts.

Messages come out as ``MessageBatch``es (``iter_batches``): arrays of the header fields and
payload offsets into the chunk's decompressed bytes, normally a whole chunk at a time, so
nothing is made per message (``iter_messages`` makes ``mcap`` Message records of them).

Either way at most the messages of chunks overlapping in time are held. Damage *inside* the file
(bad CRC, undecodable chunk, malformed record) is a ``McapLogError`` naming the file and the
record's byte offset: unlike a cut-off tail it cannot be reported as "the rest is missing".
"""

from __future__ import annotations

import io
import itertools
import logging
import struct
from collections import defaultdict
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np
from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.reader import SeekingReader
from mcap.records import Channel, Chunk, Header, Message, Schema
from mcap.stream_reader import get_chunk_data_stream
from mcap.summary import Summary
from numpy.lib.stride_tricks import as_strided

MAGIC = b"\x89MCAP0\r\n"
_RECORD = struct.Struct("<BQ")  # opcode, length
_MESSAGE = struct.Struct("<HIQQ")  # channel id, sequence, log time, publish time
_MESSAGE_HEAD = np.dtype([("channel_id", "<u2"), ("sequence", "<u4"), ("log_time", "<u8"),
                          ("publish_time", "<u8")])  # the same, packed (22 bytes)
_CHUNK_HEAD = struct.Struct("<QQQII")  # start, end, uncompressed size, crc, compression length
_NEVER = 1 << 64  # after every uint64 log time

log = logging.getLogger(__name__)

#: ``select(channel, schema)``: should the messages of this channel be yielded?
Select = Callable[[Channel, Schema | None], bool]
MessageTuple = tuple[Channel, Schema | None, Message]


@dataclass(slots=True)
class MessageBatch:
    """Messages whose payloads lie in one buffer (a decompressed chunk, or the body of one
    Message record): message ``i`` is ``data[start[i]:end[i]]``; the other fields as in
    ``mcap.records.Message``, as arrays."""

    data: bytes
    channel_id: np.ndarray  # uint16
    sequence: np.ndarray  # uint32
    log_time: np.ndarray  # uint64
    publish_time: np.ndarray  # uint64
    start: np.ndarray  # int64
    end: np.ndarray  # int64

    def __len__(self) -> int:
        return len(self.log_time)

    def take(self, index: np.ndarray) -> MessageBatch:
        return MessageBatch(self.data, self.channel_id[index], self.sequence[index],
                            self.log_time[index], self.publish_time[index], self.start[index],
                            self.end[index])

    def messages(self) -> Iterator[Message]:
        """The messages as ``mcap`` records (their data copied out of the buffer)."""
        data = self.data
        for channel_id, sequence, log_time, publish_time, start, end in zip(
                self.channel_id.tolist(), self.sequence.tolist(), self.log_time.tolist(),
                self.publish_time.tolist(), self.start.tolist(), self.end.tolist(), strict=True):
            # (positional: twice as fast as keywords)
            yield Message(channel_id, log_time, data[start:end], publish_time, sequence)


#: (start log time, byte offset, messages) of a chunk or stand-alone message record.
Group = tuple[int, int, MessageBatch]


def _walk(data: bytes) -> tuple[list[int], int, bool]:
    """The offsets of the complete records in ``data`` (a chunk's content), the offset where
    the walk stopped (``len(data)`` unless a record is cut off), and whether every record is a
    Message of at least the 22-byte header."""
    offsets: list[int] = []
    append, unpack = offsets.append, _RECORD.unpack_from
    o, n, plain = 0, len(data), True
    last = n - 9
    while o <= last:
        opcode, length = unpack(data, o)
        end = o + 9 + length
        if end > n:
            break
        if opcode != 5 or length < 22:  # (5: Opcode.MESSAGE)
            plain = False
        append(o)
        o = end
    return offsets, o, plain


def channel_ids(channel_id: np.ndarray) -> list[int]:
    """The distinct values of a uint16 array, ascending (cheaper than ``np.unique`` for a
    chunk's channel ids: usually one to three of them)."""
    first = channel_id[0]
    if (channel_id == first).all():
        return [int(first)]
    return np.flatnonzero(np.bincount(channel_id)).tolist()


def _rows(data: bytes, offsets: np.ndarray, width: int) -> np.ndarray:
    """``data[o:o + width]`` for each offset, as the rows of a (len(offsets), width) uint8
    array (one numpy gather; every slice must lie inside ``data``)."""
    u8 = np.frombuffer(data, np.uint8)
    return as_strided(u8, (len(u8) - width + 1, width), (1, 1), writeable=False)[offsets]


class McapLogError(ValueError):
    """An MCAP log that cannot be read; the message names the file (and byte offset)."""


def _name(opcode: int) -> str:
    try:
        return Opcode(opcode).name.title().replace("_", "")
    except ValueError:
        return f"unknown (opcode 0x{opcode:02x})"


def _parse(record_type: Any, body: bytes) -> Any:
    return record_type.read(ReadDataStream(io.BytesIO(body)))


def open_mcap(path: str | Path) -> McapLog:
    """Open an MCAP log, with clear errors for a missing, empty or non-MCAP file."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such file")
    if path.is_dir():
        raise McapLogError(f"{path}: is a directory, not an MCAP file")
    size = path.stat().st_size
    if size == 0:
        raise McapLogError(f"{path}: empty file (0 bytes), not an MCAP log")
    raw = path.open("rb")
    start = raw.read(16)
    if start[:8] != MAGIC:
        raw.close()
        if MAGIC.startswith(start):
            raise McapLogError(f"{path}: truncated MCAP file: {size} bytes, cut inside the magic")
        raise McapLogError(f"{path}: not an MCAP file (starts with {start!r})")
    try:
        return McapLog(path, raw, size)
    except BaseException:
        raw.close()
        raise


class McapLog:
    """An open MCAP file: header, summary (if usable) and a log-time ordered message stream.

    While ``iter_messages`` runs it fills ``channels``/``schemas`` (from the summary, or as the
    records appear), ``counts`` and first/last log time per channel id, ``truncated`` (once a
    cut-off tail is reached: ``at_byte`` where the loss starts, ``error``, ``data_complete``
    when only the summary is lost, ``messages_recovered_from_cut_chunk``) and
    ``n_out_of_order`` (messages a linear scan could only yield late, because a chunk started
    earlier than one before it). Iterate once per ``McapLog``.
    """

    def __init__(self, path: Path, raw: BinaryIO, size: int):
        self.path, self.size = path, size
        self._raw = raw
        self.header: Header | None = None
        self.summary: Summary | None = None
        self.index_problem: str | None = None  # why the index is not used (None: it is)
        self.truncated: dict[str, Any] | None = None
        self.n_out_of_order = 0
        self._last_out = -1  # the latest log time yielded (-1: none yet)
        self.channels: dict[int, Channel] = {}
        self.schemas: dict[int, Schema] = {}
        self.counts: dict[int, int] = defaultdict(int)
        self.read_channels: set[int] = set()  # channels whose every message was counted
        self.first_time: dict[int, int] = {}
        self.last_time: dict[int, int] = {}
        self._data_start = 8
        self._read_header()
        self._read_summary()
        raw.seek(self._data_start)

    def __enter__(self) -> McapLog:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        self._raw.close()

    @property
    def indexed(self) -> bool:
        return self.index_problem is None

    @property
    def position(self) -> int:
        """Byte offset reached in the file (for progress bars)."""
        return self._raw.tell()

    def _truncate(self, at: int, error: str, data_complete: bool = False) -> None:
        self.truncated = {"at_byte": at, "error": error, "data_complete": data_complete,
                          "messages_recovered_from_cut_chunk": 0}
        lost = ("only the summary is lost: every message was read" if data_complete
                else "the messages before it were read")
        log.warning("%s: truncated at byte %d of %d: %s; %s", self.path, at, self.size, error,
                    lost)

    def _read_header(self) -> None:
        self._raw.seek(8)
        head = self._raw.read(9)
        if len(head) < 9:
            self._truncate(8, "the file ends inside the Header record")
            return
        opcode, length = _RECORD.unpack(head)
        if opcode != Opcode.HEADER:
            raise McapLogError(f"{self.path}: byte 8: expected the Header record (opcode 0x01), "
                               f"found {_name(opcode)}")
        if 17 + length > self.size:
            self._truncate(8, "the file ends inside the Header record")
            return
        self.header = _parse(Header, self._raw.read(length))
        self._data_start = 17 + length

    def _read_summary(self) -> None:
        if self.truncated is not None:
            self.index_problem = "file truncated"
            return
        self._raw.seek(max(self.size - 8, 0))
        if self.size < 8 + 9 + 29 or self._raw.read(8) != MAGIC:
            self.index_problem = "no footer: the file does not end with the MCAP magic"
            return
        self._raw.seek(0)
        try:
            self.summary = SeekingReader(self._raw).get_summary()
        except Exception as err:  # any garbage where the footer/summary should be
            self.index_problem = f"summary unreadable ({type(err).__name__}: {err})"
            return
        if self.summary is None:
            self.index_problem = "no summary section"
            return
        self.channels.update(self.summary.channels)
        self.schemas.update(self.summary.schemas)
        self.index_problem = self._index_problem(self.summary)

    def _index_problem(self, summary: Summary) -> str | None:
        """Is the chunk index usable? (cheap checks: each entry points at a Chunk record)."""
        if not summary.chunk_indexes:
            return "summary has no chunk index"
        for index in summary.chunk_indexes:
            self._raw.seek(index.chunk_start_offset)
            if (index.chunk_start_offset + index.chunk_length > self.size
                    or self._raw.read(1) != bytes([Opcode.CHUNK])):
                return f"chunk index entry points to byte {index.chunk_start_offset}: no chunk"
            missing = set(index.message_index_offsets) - set(summary.channels)
            if missing:
                return f"chunk index names channels {sorted(missing)} the summary lacks"
        return None

    def iter_messages(self, select: Select) -> Iterator[MessageTuple]:
        """(channel, schema, message) of the selected channels, in log-time order."""
        batches = self.iter_batches(select)
        channels, schemas = self.channels, self.schemas

        def messages() -> Iterator[MessageTuple]:
            for batch in batches:
                for channel_id, message in zip(batch.channel_id.tolist(), batch.messages(),
                                               strict=True):
                    channel = channels[channel_id]
                    yield channel, schemas.get(channel.schema_id), message

        return messages()

    def iter_batches(self, select: Select) -> Iterator[MessageBatch]:
        """The messages of the selected channels in log-time order (the order ``iter_messages``
        yields them), as ``MessageBatch``es: runs of consecutive messages from one buffer,
        normally a whole chunk."""
        wanted: set[int] = set()
        decided: set[int] = set()

        def on_channel(channel: Channel, at: int) -> None:
            if at >= 0 and channel.schema_id and channel.schema_id not in self.schemas:
                raise McapLogError(f"{self.path}: Channel record at byte {at}: topic "
                                   f"{channel.topic} names schema {channel.schema_id}, "
                                   "which no Schema record before it defines")
            self.channels[channel.id] = channel
            if channel.id not in decided:
                decided.add(channel.id)
                if select(channel, self.schemas.get(channel.schema_id)):
                    wanted.add(channel.id)
                if not self.indexed:
                    self.read_channels.add(channel.id)  # a linear scan counts every message

        for channel in list(self.channels.values()):  # from the summary, if any
            on_channel(channel, -1)
        if self.indexed:
            self.read_channels |= wanted  # only chunks holding these are read
            return self._merge(self._indexed_groups(on_channel, wanted))
        return self._merge(self._linear_groups(on_channel, wanted))

    def _merge(self, groups: Iterator[Group]) -> Iterator[MessageBatch]:
        """Messages of (start time, byte offset, batch) groups in (log time, offset, index)
        order, the order of the heap merge ``mcap``'s own readers use; holds only groups that
        overlap in time: before a group starting at time s is added, every held message
        earlier than s goes out, sorted (later groups hold nothing earlier).

        The common case, one held group in log-time order that ends before the next begins,
        goes out whole, as it came.
        """
        held: list[tuple[int, MessageBatch, bool]] = []  # (offset, batch, in log-time order)
        self._last_out = -1
        for start_time, position, batch in groups:
            if held:
                yield from self._release(held, start_time)
            times = batch.log_time
            held.append((position, batch, bool((times[1:] >= times[:-1]).all())))
        if held:
            yield from self._release(held, None)

    def _release(self, held: list[tuple[int, MessageBatch, bool]], limit: int | None
                 ) -> Iterator[MessageBatch]:
        """Yield (and drop from ``held``) the held messages earlier than ``limit`` (all if None),
        in (log time, offset, index) order, as runs of consecutive messages of one group."""
        if len(held) == 1 and held[0][2] and (limit is None or held[0][1].log_time[-1] < limit):
            batch = held.pop()[1]
            self._count_late(batch.log_time)
            yield batch
            return
        times, positions, groups, indexes = [], [], [], []
        for g, (position, batch, _) in enumerate(held):
            t = batch.log_time
            index = np.arange(len(t)) if limit is None else np.flatnonzero(t < limit)
            if len(index):
                times.append(t[index])
                positions.append(np.full(len(index), position, np.uint64))
                groups.append(np.full(len(index), g, np.int64))
                indexes.append(index)
        if not times:
            return
        t, index, group = np.concatenate(times), np.concatenate(indexes), np.concatenate(groups)
        order = np.lexsort((index, np.concatenate(positions), t))
        self._count_late(t[order])
        index, group = index[order], group[order]
        cuts = [0, *(np.flatnonzero(group[1:] != group[:-1]) + 1).tolist(), len(group)]
        for a, b in itertools.pairwise(cuts):
            yield held[int(group[a])][1].take(index[a:b])
        kept = []
        for position, batch, ordered in held:
            if limit is not None:
                rest = np.flatnonzero(batch.log_time >= limit)
                if len(rest):
                    kept.append((position, batch if len(rest) == len(batch) else
                                 batch.take(rest), ordered))
        held[:] = kept

    def _count_late(self, times: np.ndarray) -> None:
        """Count the messages of ``times`` (ascending) that go out after a later one."""
        if self._last_out >= 0:
            self.n_out_of_order += int(np.count_nonzero(times < self._last_out))
        self._last_out = max(self._last_out, int(times[-1]))

    def _indexed_groups(self, on_channel: Callable[[Channel, int], None],
                        wanted: set[int]) -> Iterator[Group]:
        """The chunks that may hold wanted channels, read in start-time order via the index.

        (The same algorithm as ``mcap``'s ``SeekingReader.iter_messages``, which the tests use
        as the reference order; its per-field reads and Python-compared heap entries cost
        ~7 µs a message, against well under 1 µs here.)
        """
        indexes = sorted((i for i in self.summary.chunk_indexes  # (no message index: read it)
                          if not i.message_index_offsets or wanted & i.message_index_offsets.keys()
                          ), key=lambda i: (i.message_start_time, i.chunk_start_offset))
        raw = self._raw
        for index in indexes if wanted else []:
            pos = index.chunk_start_offset
            raw.seek(pos)
            opcode, length = _RECORD.unpack(raw.read(9))  # checked: inside the file, a Chunk
            if pos + 9 + length > self.size:
                raise McapLogError(f"{self.path}: Chunk record at byte {pos} declares {length} "
                                   f"bytes, past the end of the file ({self.size} bytes)")
            body = raw.read(length)
            try:
                group = self._record(Opcode.CHUNK, body, pos, on_channel, wanted)
            except McapLogError:
                raise
            except Exception as err:
                raise McapLogError(f"{self.path}: bad Chunk record at byte {pos}: "
                                   f"{type(err).__name__}: {err}") from err
            if len(group[2]):
                yield index.message_start_time, pos, group[2]

    def _linear_groups(self, on_channel: Callable[[Channel, int], None],
                       wanted: set[int]) -> Iterator[Group]:
        """(earliest log time, byte offset, batch) per chunk or stand-alone message.

        After the DataEnd record come only the summary's copies, which are skipped but read to
        the Footer: a cut there is reported too (with ``data_complete``: no message lost).
        """
        raw, size, pos = self._raw, self.size, self._data_start
        raw.seek(pos)
        in_summary = False
        while self.truncated is None:
            head = raw.read(9)
            opcode, length = _RECORD.unpack(head) if len(head) == 9 else (None, 0)
            end = pos + 9 + length
            if opcode is None or opcode == 0 or end > size:
                if opcode is None:
                    error = (f"the file ends inside a record header ({len(head)} of 9 bytes)"
                             if head else "the file ends without a Footer record")
                elif opcode == 0:
                    error = "a zero byte where a record should start (not fully written?)"
                else:
                    error = (f"{_name(opcode)} record at byte {pos} declares {length} bytes, "
                             f"but the file ends {size - pos - 9} bytes later")
                group = (self._salvage_chunk(raw.read(), pos, on_channel, wanted)
                         if opcode == Opcode.CHUNK and not in_summary else None)
                self._truncate(pos, error, data_complete=in_summary)
                if group and len(group[2]):
                    self.truncated["messages_recovered_from_cut_chunk"] = len(group[2])
                    yield group
                return
            body = raw.read(length)
            if opcode == Opcode.FOOTER:
                return
            if in_summary or opcode == Opcode.DATA_END:
                in_summary, pos = True, end
                continue
            try:
                group = self._record(opcode, body, pos, on_channel, wanted)
            except McapLogError:
                raise
            except Exception as err:
                raise McapLogError(f"{self.path}: bad {_name(opcode)} record at byte {pos}: "
                                   f"{type(err).__name__}: {err}") from err
            if group is not None and len(group[2]):
                yield group
            pos = end

    def _record(self, opcode: int, body: bytes, pos: int, on_channel, wanted) -> Group | None:
        if opcode == Opcode.MESSAGE:
            batch = self._records(body, pos, on_channel, wanted, strict=True, framed=False)
            return (int(batch.log_time[0]) if len(batch) else 0), pos, batch
        if opcode == Opcode.CHUNK:
            chunk = _parse(Chunk, body)
            stream, length = get_chunk_data_stream(chunk, validate_crc=True)  # mcap checks CRC
            data = stream.read(length) if length else b""
            return chunk.message_start_time, pos, self._records(data, pos, on_channel, wanted,
                                                                strict=True)
        if opcode == Opcode.SCHEMA:
            schema = _parse(Schema, body)
            self.schemas[schema.id] = schema
        elif opcode == Opcode.CHANNEL:
            on_channel(_parse(Channel, body), pos)
        return None

    def _records(self, data: bytes, pos: int, on_channel, wanted: set[int], *, strict: bool,
                 framed: bool = True) -> MessageBatch:
        """The selected messages among the records in ``data`` (a chunk's content, or with
        ``framed=False`` the body of one Message record); ``strict=False`` stops quietly at a
        cut-off record (the tail of a truncated chunk).

        The records are walked in Python (each one's offset depends on the one before), but
        when all of them are Messages on known channels, as in nearly every chunk, their
        headers are read at once with numpy and no per-message object is made. (Taking the
        offsets from the chunk's message index instead of walking, checked against the
        chunk, measured no faster.)
        """
        n = len(data)
        offsets, o, plain = _walk(data) if framed else ([], 0, False)
        if not plain or not offsets:
            return self._records_one_by_one(data, pos, on_channel, wanted, strict, framed)
        at = np.array(offsets, np.int64)
        heads = _rows(data, at + 9, _MESSAGE_HEAD.itemsize).view(_MESSAGE_HEAD)[:, 0]
        channel_id = heads["channel_id"]
        ids = channel_ids(channel_id)
        if any(i not in self.channels for i in ids):  # (the error, with its offset)
            return self._records_one_by_one(data, pos, on_channel, wanted, strict, framed)
        if strict and o != n:
            raise McapLogError(f"{self.path}: record at byte {pos}: its content ends in a cut-off "
                               f"record at byte {o} of {n}")
        log_time = heads["log_time"].astype(np.uint64)
        keep = None
        counts, first, last = self.counts, self.first_time, self.last_time
        for i in ids:
            mine = channel_id == i if len(ids) > 1 else None
            times = log_time if mine is None else log_time[mine]
            counts[i] += len(times)
            earliest, latest = int(times.min()), int(times.max())
            if latest > last.get(i, -1):
                last[i] = latest
            if earliest < first.get(i, _NEVER):
                first[i] = earliest
            if i not in wanted:
                keep = (channel_id != i) if keep is None else keep & (channel_id != i)
        end = np.empty_like(at)
        end[:-1] = at[1:]  # (all records are Messages: each ends where the next starts)
        end[-1] = o
        batch = MessageBatch(data, channel_id.astype(np.uint16), heads["sequence"].astype(
            np.uint32), log_time, heads["publish_time"].astype(np.uint64), at + 31, end)
        return batch if keep is None else batch.take(np.flatnonzero(keep))

    def _records_one_by_one(self, data: bytes, pos: int, on_channel, wanted: set[int],
                            strict: bool, framed: bool) -> MessageBatch:
        """``_records`` record by record: chunks holding Schema or Channel records (the first
        ones, usually), and damaged ones (errors name the failing record)."""
        columns: tuple[list[int], ...] = ([], [], [], [], [], [])
        add_channel, add_sequence, add_time, add_publish, add_start, add_end = (
            c.append for c in columns)
        channels, schemas, counts = self.channels, self.schemas, self.counts
        first, last = self.first_time, self.last_time
        o, n = 0, len(data)
        while o < n:
            if framed:
                if o + 9 > n:
                    break
                opcode, length = _RECORD.unpack_from(data, o)
                body_start, end = o + 9, o + 9 + length
            else:
                opcode, body_start, end = Opcode.MESSAGE, 0, n
            if end > n:
                break
            if opcode == Opcode.MESSAGE:
                if end - body_start < _MESSAGE.size:
                    raise McapLogError(f"{self.path}: Message record of {end - body_start} bytes "
                                       f"(under 22) at byte {o} of the record at byte {pos}")
                channel_id, sequence, log_time, publish_time = _MESSAGE.unpack_from(
                    data, body_start)
                if channel_id not in channels:
                    raise McapLogError(f"{self.path}: record at byte {pos}: a message on channel "
                                       f"{channel_id}, which no Channel record before it defines")
                counts[channel_id] += 1
                if log_time > last.get(channel_id, -1):
                    last[channel_id] = log_time
                if log_time < first.get(channel_id, _NEVER):
                    first[channel_id] = log_time
                if channel_id in wanted:
                    add_channel(channel_id)
                    add_sequence(sequence)
                    add_time(log_time)
                    add_publish(publish_time)
                    add_start(body_start + 22)
                    add_end(end)
            elif opcode == Opcode.CHANNEL:
                on_channel(_parse(Channel, data[body_start:end]), pos)
            elif opcode == Opcode.SCHEMA:
                schema = _parse(Schema, data[body_start:end])
                schemas[schema.id] = schema
            o = end
        if strict and o != n:
            raise McapLogError(f"{self.path}: record at byte {pos}: its content ends in a cut-off "
                               f"record at byte {o} of {n}")
        return MessageBatch(data, *(np.array(c, dtype) for c, dtype in zip(
            columns, (np.uint16, np.uint32, np.uint64, np.uint64, np.int64, np.int64),
            strict=True)))

    def _salvage_chunk(self, body: bytes, pos: int, on_channel, wanted):
        """The complete messages at the start of a cut-off Chunk record (best effort)."""
        try:
            start, _, _, _, name_length = _CHUNK_HEAD.unpack_from(body)
            compression = body[32:32 + name_length].decode()
            records = body[32 + name_length + 8:]
            if compression == "zstd":
                import zstandard

                records = zstandard.ZstdDecompressor().decompressobj().decompress(records)
            elif compression == "lz4":
                import lz4.frame

                records = lz4.frame.LZ4FrameDecompressor().decompress(records)
            elif compression:
                return None
            return start, pos, self._records(records, pos, on_channel, wanted, strict=False)
        except Exception as err:  # a salvage attempt must not hide the truncation report
            log.debug("%s: nothing recovered from the cut-off chunk at byte %d: %s",
                      self.path, pos, err)
            return None
