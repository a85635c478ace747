"""bag_pipe: a bag written by a process of its own, fed through a pipe.

The recorder node appends each message it receives to a buffer (:class:`BagPipe`); a timer
hands the buffer to the writer process (``python -m ftc_recording.bag_pipe``), which owns the
:class:`~ftc_recording.bag.BagWriter`.  Why a process and not a thread: in Python a writer
thread holds the interpreter lock for every message it writes (about 4 µs each with the
mcap library, in bursts of one hand-over), and a recorder hosted in the graph's process
then delays the loop's callbacks by that much.  Measured in real time at 1 kHz (15 s runs,
docs/decisions.md): with a writer thread 1.7-3.1 % of the ticks were late, with this
writer process 0.4-0.5 %.

What the pipe carries (native byte order; one writer, one reader on one host)::

    b"T" u32 n  <n bytes: JSON [topic, type, offered QoS list, type hash or null]>
    b"M" u16 topic index  u64 receive time ns  u64 send time ns (0: unknown)
         u64 publication sequence number (0: unknown)  u32 n  <n bytes: the serialized message>
    b"A" u32 m  u32 n  <m bytes: JSON [name, media type]>  <n bytes: a file to attach>
    b"F"        flush to disk (what a hard kill of both processes can lose is after it)

End of file finishes the bag (summary, index, metadata.yaml), so a recorder killed hard
still leaves a finished bag of everything it had handed over.  The writer ignores SIGINT:
a Ctrl-C in a terminal reaches the whole process group, and the writer must outlive the
recorder's last hand-over.

A disk error (full disk, read-only file system) stops the writer: it prints one line,
``bag_pipe: <bag>: disk error, recording stopped: <cause>; ...`` on its standard error and
exits with ``EXIT_DISK`` (5, :mod:`ftc_common.exit_codes`).  The recorder's end captures
that standard error:
:meth:`BagPipe.hand_over` then raises :class:`WriterFailed` whose message ends with that line.
"""

from __future__ import annotations

import fcntl
import json
import os
import signal
import struct
import subprocess
import sys
from pathlib import Path

from ftc_common.exit_codes import EXIT_DISK, EXIT_OK, EXIT_USAGE
from ftc_recording.bag import check_new_bag, disk_error_cause

_TOPIC = struct.Struct("=cI")
_MESSAGE = struct.Struct("=cHQQQI")
_ATTACHMENT = struct.Struct("=cII")
_FLUSH = b"F"


class WriterFailed(RuntimeError):
    """The writer process has exited or closed its pipe; the message says why (its last line
    of standard error, e.g. the disk error)."""


#: Pipe capacity asked for (Linux F_SETPIPE_SZ; the default is 64 KiB): about 0.8 s of
#: this graph's traffic, so a writer that pauses does not make the recorder buffer.
PIPE_BYTES = 1 << 20


class BagPipe:
    """The recorder's end: ``add_topic``, ``write`` and ``flush`` as
    :class:`~ftc_recording.bag.BagWriter` has them, but only buffered; :meth:`hand_over` sends
    the buffer without ever blocking, :meth:`close` sends the rest and waits for the bag."""

    def __init__(self, path, compression: str = "none"):
        self.path = Path(path)
        check_new_bag(self.path, compression)  # here, so that a bad path fails at start-up
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "ftc_recording.bag_pipe", str(path), compression],
            stdin=subprocess.PIPE,
            stderr=subprocess.PIPE,  # a few lines at most: read once it has exited
        )
        fd = self.proc.stdin.fileno()
        try:
            fcntl.fcntl(fd, getattr(fcntl, "F_SETPIPE_SZ", 1031), PIPE_BYTES)
        except OSError:
            pass  # a smaller pipe only means more buffering here
        os.set_blocking(fd, False)
        self._fd = fd
        self._index: dict[str, int] = {}
        self.counts: dict[str, int] = {}  # messages handed over (or buffered) per topic
        self._parts: list[bytes] = []
        self._unsent = bytearray()

    @property
    def message_count(self) -> int:
        return sum(self.counts.values())

    def add_topic(
        self, topic: str, msgtype: str, offered_qos: list, type_description_hash: str | None = None
    ) -> None:
        if topic in self._index:
            return
        self._index[topic] = len(self._index)
        self.counts[topic] = 0
        blob = json.dumps([topic, msgtype, offered_qos, type_description_hash]).encode()
        self._parts += [_TOPIC.pack(b"T", len(blob)), blob]

    def write(
        self,
        topic: str,
        log_time_ns: int,
        data: bytes,
        publish_time_ns: int | None = None,
        sequence: int | None = None,
    ) -> None:
        self._parts += [
            _MESSAGE.pack(
                b"M",
                self._index[topic],
                log_time_ns,
                publish_time_ns or 0,
                sequence or 0,
                len(data),
            ),
            data,
        ]
        self.counts[topic] += 1

    def attach(self, name: str, media_type: str, data: bytes, log_time_ns: int = 0) -> None:
        """Attach a file to the bag (:meth:`ftc_recording.bag.BagWriter.attach`)."""
        blob = json.dumps([name, media_type, log_time_ns]).encode()
        self._parts += [_ATTACHMENT.pack(b"A", len(blob), len(data)), blob, bytes(data)]

    def flush(self) -> None:
        self._parts.append(_FLUSH)

    def hand_over(self) -> None:
        """Send what the pipe takes now; the rest waits for the next call.  Raises
        RuntimeError if the writer process has exited (a recorder that cannot write must
        not look healthy)."""
        if self.proc.poll() is not None:
            raise WriterFailed(self.failure())
        if self._parts:
            self._unsent += b"".join(self._parts)
            self._parts = []
        if self._unsent:
            try:
                n = os.write(self._fd, self._unsent)
            except BlockingIOError:
                return
            except BrokenPipeError:
                self.proc.wait(10)
                raise WriterFailed(self.failure()) from None
            del self._unsent[:n]  # cheap: bytearray drops its front in place

    def errors(self) -> list[str]:
        """The writer's standard error, as lines, once it has exited (read once, then kept)."""
        if not hasattr(self, "_errors"):
            if self.proc.poll() is None:
                return []
            text = self.proc.stderr.read().decode(errors="replace") if self.proc.stderr else ""
            self._errors = [line for line in text.splitlines() if line.strip()]
        return self._errors

    def failure(self) -> str:
        """One line: how the writer exited, and its last line of standard error."""
        lines = self.errors()
        why = f": {lines[-1]}" if lines else ""
        return f"the writer of {self.path} exited with {self.proc.returncode}{why}"

    def close(self, timeout: float = 60.0, relay: bool = True) -> int:
        """Send everything, end the pipe, wait for the finished bag; the writer's exit code.
        What the writer said on its standard error is printed on ours (``relay``)."""
        if self._parts:
            self._unsent += b"".join(self._parts)
            self._parts = []
        try:
            os.set_blocking(self._fd, True)
            if self._unsent:
                self.proc.stdin.write(self._unsent)
            self.proc.stdin.close()
        except (BrokenPipeError, ValueError):
            pass  # the writer is gone: its exit code says so
        self._unsent = bytearray()
        try:
            code = self.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            code = self.proc.wait()
        for line in self.errors() if relay else ():  # where the recorder's output goes
            print(line, file=sys.stderr)
        return code


def _read_exact(stream, n: int) -> bytes:
    data = stream.read(n)
    if len(data) != n:
        raise EOFError
    return data


def serve(stream, path, compression: str) -> int:
    """The writer process: apply the records of ``stream`` to a new bag at ``path`` until
    end of file, then finish the bag; 0, or ``EXIT_DISK`` after a disk error."""
    try:
        return _serve(stream, path, compression)
    except OSError as err:
        _say(
            f"bag_pipe: {path}: disk error, recording stopped: {disk_error_cause(err)}; "
            f"what was flushed before it is on disk "
            f"(python -m ftc_recording.bag_tools recover {path})"
        )
        return EXIT_DISK


def _serve(stream, path, compression: str) -> int:
    from ftc_recording.bag import BagWriter

    bag = BagWriter(path, compression=compression)
    topics: list[str] = []
    try:
        while True:
            kind = stream.read(1)
            if not kind:
                break
            if kind == b"M":
                index, t, sent, seq, n = struct.unpack(
                    "=HQQQI", _read_exact(stream, _MESSAGE.size - 1)
                )
                bag.write(topics[index], t, _read_exact(stream, n), sent or None, seq or None)
            elif kind == b"A":
                m, n = struct.unpack("=II", _read_exact(stream, _ATTACHMENT.size - 1))
                name, media_type, t = json.loads(_read_exact(stream, m))
                bag.attach(name, media_type, _read_exact(stream, n), t)
            elif kind == b"T":
                (n,) = struct.unpack("=I", _read_exact(stream, _TOPIC.size - 1))
                topic, msgtype, qos, digest = json.loads(_read_exact(stream, n))
                bag.add_topic(topic, msgtype, qos, digest)
                topics.append(topic)
            elif kind == _FLUSH:
                bag.flush()
            else:
                raise ValueError(f"bag_pipe: unknown record {kind!r}")
    except EOFError:
        _say(f"bag_pipe: {path}: the pipe ended inside a record; that record is dropped")
    except OSError:
        bag.abandon()  # finishing it would write again to the disk that failed
        raise
    except BaseException:
        bag.close()
        raise
    bag.close()
    return EXIT_OK


def _say(line: str) -> None:
    """One line on standard error, which the recorder reads; if the recorder is gone (killed
    hard), nobody reads it and the line is dropped: finishing the bag comes first."""
    try:
        print(line, file=sys.stderr, flush=True)
    except OSError:
        pass


def main(argv=None) -> int:
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 2:
        _say("usage: python -m ftc_recording.bag_pipe <bag directory> <compression>")
        return EXIT_USAGE
    return serve(sys.stdin.buffer, args[0], args[1])


if __name__ == "__main__":
    sys.exit(main())
