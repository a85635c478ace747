"""bag_tools: look into a bag of this graph, or recover one cut short by a hard kill.

    python -m ftc_recording.bag_tools info bags/<run>
    python -m ftc_recording.bag_tools recover bags/<run>

``info`` prints what ``ros2 bag info`` prints (duration, start, per-topic type and count)
from metadata.yaml.  ``recover`` rebuilds the MCAP index and metadata.yaml of a bag whose
recorder was killed (SIGKILL, power loss): every chunk the recorder flushed (once a second)
is kept, an interrupted last chunk is dropped (:func:`ftc_recording.bag.recover`).  If the
recovered bag cannot be written (a full disk, a read-only file system) the bag is left as it
was, nothing else stays behind, and one line says why (exit code 5).

Exit codes (:mod:`ftc_common.exit_codes`): 0 done, 2 not a bag this tool can read or
recover, 5 a disk error.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ftc_common.exit_codes import EXIT_DISK, EXIT_OK, EXIT_USAGE
from ftc_recording.bag import BagDiskError, disk_error_cause, read_metadata, recover


def info(path: Path) -> str:
    m = read_metadata(path)  # a ValueError says what is missing
    lines = [
        f"Files:             {', '.join(m['relative_file_paths'])}",
        f"Storage id:        {m['storage_identifier']} (metadata version {m['version']})",
        f"Duration:          {m['duration']['nanoseconds'] * 1e-9:.3f} s",
        f"Start:             {m['starting_time']['nanoseconds_since_epoch'] * 1e-9:.3f} s "
        "(Unix time)",
        f"Messages:          {m['message_count']}",
        f"Custom data:       {', '.join(sorted(m.get('custom_data') or {})) or '-'}",
        "Topic information:",
    ]
    for t in m["topics_with_message_count"]:
        md = t["topic_metadata"]
        lines.append(f"  {md['name']:<32} {md['type']:<40} {t['message_count']:>8}")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="bag_tools", description=__doc__.split("\n\n")[0])
    ap.add_argument("command", choices=("info", "recover"))
    ap.add_argument("bag", type=Path, help="rosbag2 directory")
    args = ap.parse_args(argv)
    try:
        if args.command == "recover":
            meta = recover(args.bag)
            m = meta["rosbag2_bagfile_information"]
            print(
                f"recovered {args.bag}: {m['message_count']} messages, "
                f"{m['duration']['nanoseconds'] * 1e-9:.3f} s"
            )
            if "recovery_stopped" in meta:
                s = meta["recovery_stopped"]
                print(
                    f"  the file was read up to byte {s['byte']} of {s['file_bytes']} "
                    f"({s['reason']}): later data, if any, is lost"
                )
        print(info(args.bag))
    except (FileNotFoundError, FileExistsError, ValueError) as err:
        print(f"bag_tools: {err}", file=sys.stderr)
        return EXIT_USAGE
    except BagDiskError as err:
        print(f"bag_tools: {err}", file=sys.stderr)
        return EXIT_DISK
    except BrokenPipeError:
        raise  # our own output cut short (| head): not the bag's business
    except OSError as err:
        print(f"bag_tools: {args.bag}: {disk_error_cause(err)}", file=sys.stderr)
        return EXIT_DISK
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
