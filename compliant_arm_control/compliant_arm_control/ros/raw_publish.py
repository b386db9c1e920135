"""`raw_publisher(publisher)`: publisher.publish for serialized bytes, without rclpy's per-call dispatch.

rclpy's Publisher.publish looks up its handle, checks the argument against the message class and then
bytes before the raw publish (about 0.6 µs of a 3 µs publish on a 2-core machine); the 1 kHz loop
publishes four such messages a cycle. The handle is still held for the call, as rclpy holds it, so the
publisher cannot be destroyed under it.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any


def raw_publisher(publisher: Any) -> Callable[[bytes], None]:
    """A function publishing CDR bytes (a serialized message of the publisher's type) on `publisher`."""
    handle = publisher.handle
    publish_raw = handle.publish_raw

    def publish(data: bytes) -> None:
        with handle:
            publish_raw(data)

    return publish
