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

Either way at most the messages of chunks overlapping in time are held. Damage *inside* the file
(bad CRC, undecodable chunk, malformed record) is a ``McapLogError`` naming the file and the
record's byte offset: unlike a cut-off tail it cannot be reported as "the rest is missing".
"""

from __future__ import annotations

import heapq
import io
import logging
import struct
from collections import defaultdict
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any, BinaryIO

from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.reader import SeekingReader
from mcap.records import Channel, Chunk, Header, Message, Schema
from mcap.stream_reader import get_chunk_data_stream
from mcap.summary import Summary

MAGIC = b"\x89MCAP0\r\n"
_RECORD = struct.Struct("<BQ")  # opcode, length
_MESSAGE = struct.Struct("<HIQQ")  # channel id, sequence, log time, publish time
_CHUNK_HEAD = struct.Struct("<QQQII")  # start, end, uncompressed size, crc, compression length
_NEVER = 1 << 64  # after every uint64 log time

log = logging.getLogger(__name__)

#: ``select(channel, schema)``: should the messages of this channel be yielded?
Select = Callable[[Channel, Schema | None], bool]
MessageTuple = tuple[Channel, Schema | None, Message]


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

    def _merge(self, groups: Iterator[tuple[int, int, list[MessageTuple]]]
               ) -> Iterator[MessageTuple]:
        """Messages of (start time, byte offset, messages) groups in (log time, offset, index)
        order, the order ``mcap``'s own readers use; holds only groups that overlap in time.

        The common case, a group already in log-time order that ends before the next begins,
        bypasses the heap.
        """
        heap: list = []
        held: list[MessageTuple] = []  # an ordered group, kept off the (then empty) heap
        held_at = held_end = 0
        last = -1
        pop, push = heapq.heappop, heapq.heappush
        for start_time, position, items in groups:
            if held and start_time <= held_end:  # overlaps what comes next: merge after all
                for i, item in enumerate(held):
                    push(heap, (item[2].log_time, held_at, i, item))
                held = []
            for item in held:
                if item[2].log_time < last:
                    self.n_out_of_order += 1
                last = max(last, item[2].log_time)
                yield item
            held = []
            # Later groups hold nothing earlier than start_time: what is earlier can go out.
            while heap and heap[0][0] < start_time:
                t, _, _, item = pop(heap)
                if t < last:
                    self.n_out_of_order += 1
                last = max(last, t)
                yield item
            times = [item[2].log_time for item in items]
            if not heap and times == sorted(times):
                held, held_at, held_end = items, position, times[-1]
            else:
                for i, item in enumerate(items):
                    push(heap, (times[i], position, i, item))
        for item in held:  # (held and heap are never both non-empty)
            if item[2].log_time < last:
                self.n_out_of_order += 1
            last = max(last, item[2].log_time)
            yield item
        while heap:
            t, _, _, item = pop(heap)
            if t < last:
                self.n_out_of_order += 1
            last = max(last, t)
            yield item

    def _indexed_groups(self, on_channel: Callable[[Channel, int], None],
                        wanted: set[int]) -> Iterator[tuple[int, int, list[MessageTuple]]]:
        """The chunks that may hold wanted channels, read in start-time order via the index.

        (The same algorithm as ``mcap``'s ``SeekingReader.iter_messages``, which the tests use
        as the reference order; its per-field reads and Python-compared heap entries cost
        ~7 µs a message, a third of the whole ingest, against ~3 µs here.)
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
            if group[2]:
                yield index.message_start_time, pos, group[2]

    def _linear_groups(self, on_channel: Callable[[Channel, int], None],
                       wanted: set[int]) -> Iterator[tuple[int, int, list[MessageTuple]]]:
        """(earliest log time, byte offset, messages) per chunk or stand-alone message.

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
                if group and group[2]:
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
            if group is not None and group[2]:
                yield group
            pos = end

    def _record(self, opcode: int, body: bytes, pos: int, on_channel, wanted):
        if opcode == Opcode.MESSAGE:
            items = self._records(body, pos, on_channel, wanted, strict=True, framed=False)
            return (items[0][2].log_time if items else 0), pos, items
        if opcode == Opcode.CHUNK:
            chunk = _parse(Chunk, body)
            stream, length = get_chunk_data_stream(chunk, validate_crc=True)  # mcap checks CRC
            data = stream.read(length) if length else b""
            items = self._records(data, pos, on_channel, wanted, strict=True)
            return chunk.message_start_time, pos, items
        if opcode == Opcode.SCHEMA:
            schema = _parse(Schema, body)
            self.schemas[schema.id] = schema
        elif opcode == Opcode.CHANNEL:
            on_channel(_parse(Channel, body), pos)
        return None

    def _records(self, data: bytes, pos: int, on_channel, wanted: set[int], *, strict: bool,
                 framed: bool = True) -> list[MessageTuple]:
        """The selected messages among the records in ``data`` (a chunk's content, or with
        ``framed=False`` the body of one Message record); ``strict=False`` stops quietly at a
        cut-off record (the tail of a truncated chunk)."""
        items: list[MessageTuple] = []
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
                channel = channels.get(channel_id)
                if channel is None:
                    raise McapLogError(f"{self.path}: record at byte {pos}: a message on channel "
                                       f"{channel_id}, which no Channel record before it defines")
                counts[channel_id] += 1
                if log_time > last.get(channel_id, -1):
                    last[channel_id] = log_time
                if log_time < first.get(channel_id, _NEVER):
                    first[channel_id] = log_time
                if channel_id in wanted:  # (positional: twice as fast as keywords)
                    message = Message(channel_id, log_time, data[body_start + 22:end],
                                      publish_time, sequence)
                    items.append((channel, schemas.get(channel.schema_id), message))
            elif opcode == Opcode.CHANNEL:
                on_channel(_parse(Channel, data[body_start:end]), pos)
            elif opcode == Opcode.SCHEMA:
                schema = _parse(Schema, data[body_start:end])
                schemas[schema.id] = schema
            o = end
        if strict and o != n:
            raise McapLogError(f"{self.path}: record at byte {pos}: its content ends in a cut-off "
                               f"record at byte {o} of {n}")
        return items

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
