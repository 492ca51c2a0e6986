"""Read and deserialize every message of a log with the rosbags library, timed: the baseline of
`hrc bench read --rosbags PYTHON`. Prints one JSON object: messages, seconds, bytes.

    python rosbags_read.py BAG
"""

import json
import sys
import time
from pathlib import Path

from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore


def main(bag):
    store = get_typestore(Stores.ROS2_HUMBLE)
    start = time.perf_counter()
    count = 0
    size = 0
    # AnyReader registers the log's own definitions (hrc_msgs included) into the store.
    with AnyReader([Path(bag)], default_typestore=store) as reader:
        for conn, _, raw in reader.messages():
            reader.deserialize(raw, conn.msgtype)
            count += 1
            size += len(raw)
    seconds = time.perf_counter() - start
    print(json.dumps({"messages": count, "seconds": seconds, "bytes": size}))


if __name__ == "__main__":
    main(sys.argv[1])
