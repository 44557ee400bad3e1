"""ROS 2 rmw_zenoh's layout of the zenoh telemetry (``--zenoh-ros2``, or ``[telemetry] ros2 = true``).

ROS 2 nodes on ``rmw_zenoh_cpp`` find topics by key expression and liveliness token, not by our
``hil/...`` keys. With this layout on, every CDR copy the zenoh peer publishes also goes out as
rmw_zenoh publishes it (rmw_zenoh ``docs/design.md``, "Topic" and "Graph cache"; the same layout
as ``../shared/specs/interfaces.md`` notes):

* data key ``<domain>/<topic>/<pkg>::msg::dds_::<Type>_/<RIHS01 type hash>``, the topic without its
  leading ``/``; the topics are ``/<rig>/<vehicle>/<sensor>/<kind>`` (the sample's message, as
  :mod:`hil_bridge.record.msgs` names it) and ``/<rig>/<vehicle>/state`` (nav_msgs/Odometry), with
  characters a ROS name may not hold (``-``) as ``_``;
* attachment (little-endian): int64 sequence number (1, 2, ... per publisher), int64 source
  timestamp (ns, the sample's UTC), then the publisher's 16-byte GID with its length (one byte, 16);
* liveliness tokens: the node ``@ros2_lv/<domain>/<zid>/<node id>/<node id>/NN/%/%/<node>`` and one per
  publisher ``@ros2_lv/<domain>/<zid>/<node id>/<entity id>/MP/%/%/<node>/<mangled topic>/<dds
  type>/<type hash>/<qos>``, names mangled (``/`` as ``%``), QoS best effort, keep last 10
  (``2::,10:,:,:,,``: what the peer's drop-when-congested puts are).

The type hashes are the typestore's (rosbags ``hash_rihs01``, REP 2011) of the definitions the bags
store. Pure key and attachment builders here; :class:`RmwPublishers` holds the zenoh objects.
"""

from __future__ import annotations

import contextlib
import hashlib
import re
import struct
from typing import Any

__all__ = ["QOS", "RmwPublishers", "attachment", "dds_type", "mangle", "node_token", "publisher_token",
           "ros_name", "topic_key"]

ADMIN = "@ros2_lv"
QOS = "2::,10:,:,:,,"
"""rmw_zenoh's QoS token: best effort, volatile, keep last 10, default deadline, lifespan and liveliness."""


def dds_type(msgtype: str) -> str:
    """``sensor_msgs/msg/NavSatFix`` as DDS names it: ``sensor_msgs::msg::dds_::NavSatFix_``."""
    pkg, kind, name = msgtype.split("/")
    return f"{pkg}::{kind}::dds_::{name}_"


def mangle(name: str) -> str:
    """A name in a liveliness token: ``/`` as ``%`` (the root namespace is ``%``)."""
    return "%" if name in ("", "/") else name.replace("/", "%")


def ros_name(text: str) -> str:
    """A name chunk ROS accepts (letters, digits, ``_``; not starting with a digit)."""
    out = re.sub(r"[^A-Za-z0-9_]", "_", text)
    return f"_{out}" if out[:1].isdigit() else out


def topic_key(domain: int, topic: str, msgtype: str, type_hash: str) -> str:
    return f"{domain}/{topic.lstrip('/')}/{dds_type(msgtype)}/{type_hash}"


def attachment(seq: int, t_ns: int, gid: bytes) -> bytes:
    if len(gid) != 16:
        raise ValueError("an rmw_zenoh GID has 16 bytes")
    return struct.pack("<qqB", seq, t_ns, len(gid)) + gid


def node_token(domain: int, zid: str, node_id: int, node: str, namespace: str = "/") -> str:
    return f"{ADMIN}/{domain}/{zid}/{node_id}/{node_id}/NN/%/{mangle(namespace)}/{node}"


def publisher_token(domain: int, zid: str, *, node_id: int, entity_id: int, node: str, topic: str, msgtype: str,
                    type_hash: str, namespace: str = "/", qos: str = QOS) -> str:
    return (f"{ADMIN}/{domain}/{zid}/{node_id}/{entity_id}/MP/%/{mangle(namespace)}/{node}/{mangle(topic)}/"
            f"{dds_type(msgtype)}/{type_hash}/{qos}")


class RmwPublishers:
    """The rmw_zenoh side of one zenoh session: a node, then a publisher (and its token) per topic."""

    def __init__(self, session: Any, typestore: Any, node: str, domain: int = 0) -> None:
        self.session = session
        self.ts = typestore
        self.node = ros_name(node)
        self.domain = domain
        self.zid = str(session.info.zid())
        self.node_id = 0
        self._tokens = [session.liveliness().declare_token(node_token(domain, self.zid, self.node_id, self.node))]
        self._pubs: dict[str, tuple[Any, bytes, list[int]]] = {}
        self._hashes: dict[str, str] = {}
        self.published = 0

    def type_hash(self, msgtype: str) -> str:
        h = self._hashes.get(msgtype)
        if h is None:
            h = self._hashes[msgtype] = str(self.ts.hash_rihs01(msgtype))
        return h

    def put(self, topic: str, msgtype: str, cdr: bytes, t_ns: int) -> None:
        """Publish ``cdr`` (a serialized ``msgtype``) on ROS topic ``topic`` stamped ``t_ns`` (UTC ns)."""
        entry = self._pubs.get(topic)
        if entry is None:
            import zenoh

            h = self.type_hash(msgtype)
            entity = len(self._pubs) + 1
            gid = hashlib.sha256(f"{self.zid}/{entity}".encode()).digest()[:16]
            pub = self.session.declare_publisher(topic_key(self.domain, topic, msgtype, h),
                                                 encoding=zenoh.Encoding.APPLICATION_CDR,
                                                 congestion_control=zenoh.CongestionControl.DROP, express=True)
            self._tokens.append(self.session.liveliness().declare_token(
                publisher_token(self.domain, self.zid, node_id=self.node_id, entity_id=entity, node=self.node,
                                topic=topic, msgtype=msgtype, type_hash=h)))
            entry = self._pubs[topic] = (pub, gid, [0])
        pub, gid, seq = entry
        seq[0] += 1
        pub.put(cdr, attachment=attachment(seq[0], t_ns, gid))
        self.published += 1

    def close(self) -> None:
        for pub, _gid, _seq in self._pubs.values():
            with contextlib.suppress(Exception):
                pub.undeclare()
        for tok in self._tokens:
            with contextlib.suppress(Exception):
                tok.undeclare()
        self._pubs.clear()
        self._tokens.clear()
