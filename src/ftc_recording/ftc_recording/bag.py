"""rosbag2 directories (metadata.yaml version 9 + one MCAP file), written from raw CDR bytes.

The MCAP file follows the ``ros2`` profile that rosbag2's MCAP storage plugin writes:
schemas in ``ros2msg`` encoding holding the full message definition (dependencies after
``====`` separators), channels with ``cdr`` message encoding and the publishers' offered QoS
in their metadata, and a ``rosbag2`` metadata record.  ``ros2 bag info``, Foxglove,
PlotJuggler, ``rosbags`` and the ``mcap`` readers open it.

Each message keeps two times, as rosbag2 (Jazzy) stores them: ``log_time`` when the recorder
received it and ``publish_time`` when its publisher sent it (the middleware's source
timestamp); the MCAP ``sequence`` is the publisher's publication sequence number when the
middleware gives one (a gap in it is a message the recorder did not get).

Files that say how the run was made (the scenario parameter file every node was given) go
into the bag twice: as an MCAP attachment, written at once so that it survives a hard kill
and :func:`recover`, and as an entry of ``custom_data`` in metadata.yaml (a string map in
rosbag2's metadata version 9), which rosbag2's own API reads (:meth:`BagWriter.attach`).

Durability: :meth:`BagWriter.flush` closes the chunk in progress and hands it to the OS;
the recorder calls it once a second, so a hard kill loses at most the last second, and
:func:`recover` rebuilds ``metadata.yaml`` (and a readable index) from what is on disk.
"""

from __future__ import annotations

import errno
import os
import shutil
from pathlib import Path

import yaml
from mcap.writer import CompressionType, Writer

COMPRESSION = {
    "none": CompressionType.NONE,
    "zstd": CompressionType.ZSTD,
    "lz4": CompressionType.LZ4,
}

_TYPESTORE = None
#: The first bytes of every MCAP file.
MCAP_MAGIC = b"\x89MCAP0\r\n"

_INFINITE = {"sec": 9223372036, "nsec": 854775807}
#: Defaults of a QoS profile entry in metadata.yaml version 9 (rosbag2's for unknown fields).
QOS_DEFAULTS = {
    "history": "unknown",
    "depth": 0,
    "reliability": "reliable",
    "durability": "volatile",
    "deadline": _INFINITE,
    "lifespan": _INFINITE,
    "liveliness": "automatic",
    "liveliness_lease_duration": _INFINITE,
    "avoid_ros_namespace_conventions": False,
}


#: Media types of attachments that are text (their content also goes to custom_data).
TEXT_MEDIA_TYPES = ("application/yaml", "application/json")
#: Name and media type of the attached scenario parameter file.
SCENARIO_ATTACHMENT = ("scenario.yaml", "application/yaml")

#: What a disk error means, for a one-line report (errno -> words).
DISK_ERRORS = {
    errno.ENOSPC: "no space left on device",
    errno.EDQUOT: "disk quota exceeded",
    errno.EROFS: "read-only file system",
    errno.EACCES: "permission denied",
    errno.EPERM: "operation not permitted",
    errno.EIO: "input/output error",
}


def disk_error_cause(err: OSError) -> str:
    """``"no space left on device (ENOSPC)"`` and the like, for an OSError of a write."""
    code = err.errno
    if code is None:
        return str(err)
    words = DISK_ERRORS.get(code) or os.strerror(code).lower()
    name = errno.errorcode.get(code, str(code))
    where = f": {err.filename}" if err.filename else ""
    return f"{words} ({name}){where}"


def typestore():
    """The rosbags type store of ROS 2 Jazzy (message definitions and RIHS01 hashes)."""
    global _TYPESTORE
    if _TYPESTORE is None:
        from rosbags.typesys import Stores, get_typestore

        _TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
    return _TYPESTORE


def message_definition(msgtype: str) -> str:
    """Full ``ros2msg`` definition of e.g. ``sensor_msgs/msg/JointState``; KeyError if unknown."""
    store = typestore()
    if msgtype not in store.types:
        raise KeyError(f"no message definition known for {msgtype}")
    return store.generate_msgdef(msgtype, ros_version=2)[0]


def type_hash(msgtype: str) -> str:
    """RIHS01 type description hash of a message type."""
    return typestore().hash_rihs01(msgtype)


def check_new_bag(path: Path, compression: str) -> None:
    """Raise what :class:`BagWriter` would raise for ``path`` and ``compression``: a bag goes
    into a new (or empty) directory, with one of :data:`COMPRESSION`."""
    if compression not in COMPRESSION:
        raise ValueError(f"compression must be one of {', '.join(COMPRESSION)}")
    if path.exists() and any(path.iterdir()):
        raise FileExistsError(f"bag directory {path} exists and is not empty")


class BagWriter:
    """Writes one rosbag2 directory: ``<path>/metadata.yaml`` and ``<path>/<name>_0.mcap``."""

    def __init__(
        self,
        path,
        compression: str = "none",
        chunk_size: int = 1 << 20,
        file_name: str | None = None,
    ):
        self.path = Path(path)
        check_new_bag(self.path, compression)
        self.path.mkdir(parents=True, exist_ok=True)
        self.file_name = file_name or f"{self.path.name}_0.mcap"
        self._stream = open(self.path / self.file_name, "wb")
        self._mcap = Writer(
            self._stream, chunk_size=chunk_size, compression=COMPRESSION[compression]
        )
        self._mcap.start(profile="ros2", library="ftc_recording")
        self.compression = compression
        self.topics: dict[str, dict] = {}  # name -> {type, qos, hash, channel, count}
        self._schemas: dict[str, int] = {}
        self.custom_data: dict[str, str] = {}
        self.attachments: list[str] = []
        self.start_ns: int | None = None
        self.end_ns = 0
        self.closed = False

    def add_topic(
        self,
        topic: str,
        msgtype: str,
        offered_qos: list[dict],
        type_description_hash: str | None = None,
    ) -> int:
        """Register a topic before its first message; returns its channel id."""
        if topic in self.topics:
            return self.topics[topic]["channel"]
        if msgtype not in self._schemas:
            self._schemas[msgtype] = self._mcap.register_schema(
                name=msgtype, encoding="ros2msg", data=message_definition(msgtype).encode()
            )
        digest = type_description_hash or type_hash(msgtype)
        offered_qos = [{**QOS_DEFAULTS, **q} for q in offered_qos]
        qos_text = yaml.safe_dump(offered_qos, default_flow_style=False, sort_keys=False)
        channel = self._mcap.register_channel(
            topic=topic,
            message_encoding="cdr",
            schema_id=self._schemas[msgtype],
            metadata={"offered_qos_profiles": qos_text, "topic_type_hash": digest},
        )
        self.topics[topic] = {
            "type": msgtype,
            "qos": offered_qos,
            "hash": digest,
            "channel": channel,
            "count": 0,
        }
        return channel

    def write(
        self,
        topic: str,
        log_time_ns: int,
        data: bytes,
        publish_time_ns: int | None = None,
        sequence: int | None = None,
    ) -> None:
        """Append one serialized (CDR) message received at ``log_time_ns``, sent at
        ``publish_time_ns`` (default: the receive time) with the publisher's ``sequence``
        number (default: the topic's message count)."""
        t = self.topics[topic]
        self._mcap.add_message(
            channel_id=t["channel"],
            log_time=log_time_ns,
            publish_time=log_time_ns if publish_time_ns is None else publish_time_ns,
            data=bytes(data),
            sequence=t["count"] if sequence is None else sequence & 0xFFFFFFFF,
        )
        t["count"] += 1
        if self.start_ns is None or log_time_ns < self.start_ns:
            self.start_ns = log_time_ns
        self.end_ns = max(self.end_ns, log_time_ns)

    def attach(self, name: str, media_type: str, data: bytes, log_time_ns: int = 0) -> None:
        """Store a file in the bag: an MCAP attachment now, and (text media types) the entry
        ``name`` of metadata.yaml's ``custom_data`` when the bag is closed."""
        data = bytes(data)
        self._mcap.add_attachment(
            create_time=log_time_ns,
            log_time=log_time_ns,
            name=name,
            media_type=media_type,
            data=data,
        )
        self.attachments.append(name)
        if media_type in TEXT_MEDIA_TYPES or media_type.startswith("text/"):
            self.custom_data[name] = data.decode("utf-8", errors="replace")

    @property
    def message_count(self) -> int:
        return sum(t["count"] for t in self.topics.values())

    def flush(self) -> None:
        """Close the chunk in progress and hand everything to the OS (survives SIGKILL)."""
        self._mcap.flush()
        self._stream.flush()
        os.fsync(self._stream.fileno())

    def close(self) -> None:
        """Finish the MCAP (summary and index) and write metadata.yaml."""
        if self.closed:
            return
        meta = self.metadata()
        self._mcap.add_metadata(
            "rosbag2",
            {
                "serialized_metadata": yaml.safe_dump(
                    meta["rosbag2_bagfile_information"], sort_keys=False
                )
            },
        )
        self._mcap.finish()
        self._stream.close()
        _write_metadata(self.path, meta)
        self.closed = True

    def abandon(self) -> None:
        """Close the file without finishing it (after a write error); never raises."""
        self.closed = True
        try:
            self._stream.close()
        except OSError:
            pass

    def metadata(self) -> dict:
        counts = {name: t["count"] for name, t in self.topics.items()}
        topics = [(name, t["type"], t["qos"], t["hash"]) for name, t in self.topics.items()]
        return bag_metadata(
            self.file_name,
            topics,
            counts,
            self.start_ns or 0,
            self.end_ns,
            self.compression,
            self.custom_data,
        )


def bag_metadata(
    file_name, topics, counts, start_ns, end_ns, compression="none", custom_data=None
) -> dict:
    """metadata.yaml content (rosbag2 format version 9) for one MCAP file."""
    duration = max(0, end_ns - start_ns)
    total = sum(counts.values())
    return {
        "rosbag2_bagfile_information": {
            "version": 9,
            "storage_identifier": "mcap",
            "duration": {"nanoseconds": duration},
            "starting_time": {"nanoseconds_since_epoch": start_ns},
            "message_count": total,
            "topics_with_message_count": [
                {
                    "topic_metadata": {
                        "name": name,
                        "type": msgtype,
                        "serialization_format": "cdr",
                        "offered_qos_profiles": qos,
                        "type_description_hash": digest,
                    },
                    "message_count": counts.get(name, 0),
                }
                for name, msgtype, qos, digest in topics
            ],
            # compression inside MCAP chunks is the storage's business, as with rosbag2's
            # storage preset profiles: the bag-level compression fields stay empty.
            "compression_format": "",
            "compression_mode": "",
            "relative_file_paths": [file_name],
            "files": [
                {
                    "path": file_name,
                    "starting_time": {"nanoseconds_since_epoch": start_ns},
                    "duration": {"nanoseconds": duration},
                    "message_count": total,
                }
            ],
            "custom_data": {"chunk_compression": compression, **(custom_data or {})},
            "ros_distro": "jazzy",
        }
    }


class BagMetadataError(ValueError):
    """A bag directory whose rosbag2 metadata cannot be read; the message says why."""


def read_metadata(path) -> dict:
    """The ``rosbag2_bagfile_information`` of the bag directory ``path`` (its metadata.yaml):
    the one reader of a bag's metadata, for the analysis, the player and the tools.

    BagMetadataError (a ValueError) when ``path`` is not a directory, has no metadata.yaml
    (the message gives the command that rebuilds it) or one that is not rosbag2 metadata
    (no ``relative_file_paths``)."""
    path = Path(path)
    if not path.is_dir():
        raise BagMetadataError(f"{path}: not a bag directory")
    meta = path / "metadata.yaml"
    if not meta.is_file():
        raise BagMetadataError(
            f"{path}: no metadata.yaml (a bag cut short by a hard kill? "
            f"recover it: python -m ftc_recording.bag_tools recover {path})"
        )
    try:
        info = yaml.safe_load(meta.read_text())["rosbag2_bagfile_information"]
        info["relative_file_paths"]
    except (yaml.YAMLError, KeyError, TypeError) as err:
        raise BagMetadataError(f"{meta}: not rosbag2 metadata ({err})") from None
    return info


def mcap_messages(path, log_time_order: bool = True):
    """(schema, channel, message) of every message of the finished MCAP file ``path``, in
    log-time order or, with ``log_time_order`` False, in file order (mcap's reader:
    ``mcap.reader.make_reader``).  With :func:`mcap_attachments`, the one way the project
    reads an MCAP file; :func:`recover` alone scans the records of one cut short."""
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        yield from make_reader(f).iter_messages(log_time_order=log_time_order)


def mcap_attachments(path):
    """The attachments (name, media type, data, times) of the finished MCAP file ``path``."""
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        yield from make_reader(f).iter_attachments()


class BagDiskError(OSError):
    """A bag could not be written (full disk, read-only file system...); says which."""


def _write_metadata(path: Path, meta: dict) -> None:
    tmp = path / "metadata.yaml.tmp"
    tmp.write_text(yaml.safe_dump(meta, sort_keys=False))
    tmp.replace(path / "metadata.yaml")


def recover(path) -> dict:
    """Rebuild a bag cut short by a hard kill: re-index its MCAP and write metadata.yaml.

    Reads every complete chunk of ``<path>/*.mcap`` in order (an interrupted last chunk is
    dropped), writes them to a new, finished MCAP file in place of the old one, and writes
    metadata.yaml.  Returns the metadata.
    """
    from mcap.exceptions import McapError
    from mcap.records import Attachment, Channel, Message, Schema
    from mcap.stream_reader import StreamReader

    path = Path(path)
    files = sorted(path.glob("*.mcap"))
    if len(files) != 1:
        raise FileNotFoundError(f"{path}: expected one .mcap file, found {len(files)}")
    src = files[0]
    with open(src, "rb") as f:
        if f.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
            # Not ours to rewrite: replacing it with an empty bag would destroy the evidence.
            raise ValueError(
                f"{src}: not an MCAP file (no MCAP magic at its start); left as it is"
            )
    schemas, channels, messages, attachments = {}, {}, [], []
    stopped = None
    with open(src, "rb") as f:
        try:
            for record in StreamReader(f, skip_magic=False).records:
                if isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    channels[record.id] = record
                elif isinstance(record, Message):
                    messages.append(
                        (
                            record.channel_id,
                            record.log_time,
                            record.data,
                            record.publish_time,
                            record.sequence,
                        )
                    )
                elif isinstance(record, Attachment):
                    attachments.append(record)
        except (McapError, EOFError, ValueError, OverflowError, MemoryError) as err:
            # the interrupted tail, or damage (a garbage length reads as 2^64 - 1):
            # everything complete before it is kept
            stopped = {
                "byte": f.tell(),
                "file_bytes": src.stat().st_size,
                "reason": str(err) or type(err).__name__,
            }
    tmpdir = path.parent / (path.name + ".recovering")
    if tmpdir.exists():  # left by a recover that was killed: ours, and incomplete
        shutil.rmtree(tmpdir)
    writer = None
    try:
        writer = BagWriter(tmpdir, file_name=src.name)
        for a in attachments:
            writer.attach(a.name, a.media_type, a.data, a.log_time)
        for ch in channels.values():
            qos = yaml.safe_load(ch.metadata.get("offered_qos_profiles", "[]")) or []
            writer.add_topic(
                ch.topic,
                schemas[ch.schema_id].name,
                qos,
                ch.metadata.get("topic_type_hash") or None,
            )
        for cid, t, payload, sent, seq in messages:
            writer.write(channels[cid].topic, t, payload, sent, seq)
        writer.close()
    except OSError as err:
        # A full or read-only disk: nothing of the bag is touched, nothing is left behind.
        if writer is not None:
            writer.abandon()
        shutil.rmtree(tmpdir, ignore_errors=True)
        raise BagDiskError(
            f"{path}: cannot write the recovered bag ({disk_error_cause(err)}); "
            "the bag is left as it was"
        ) from None
    (tmpdir / src.name).replace(src)
    (tmpdir / "metadata.yaml").replace(path / "metadata.yaml")
    tmpdir.rmdir()
    meta = writer.metadata()
    if stopped is not None:
        meta["recovery_stopped"] = stopped  # not part of metadata.yaml: for the report
    return meta
