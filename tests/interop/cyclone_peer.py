#!/usr/bin/env python3
"""A foreign DDS peer for our ROS 2 nodes: Eclipse Cyclone DDS (PyPI `cyclonedds`, pinned by
scripts/setup-test-deps), which nobody here wrote, with its message types built at run time from
our .msg files (msgs/turbine_msgs/msg/*.msg) by the ROS 2 rules: DDS topic `rt/<name>`, DDS type
`<pkg>::msg::dds_::<Type>_`, final structs in CDR_LE (XCDR1).

Modes:

  observe  Join the domain while the four nodes run (wind_replay, regime_controller,
           generator_plant, energy_accountant in namespace --ns) and check every message on
           every topic: wind samples equal the CSV rows, sequence numbers complete and unique,
           states/commands/energies sane and consistent, /clock stamps equal wind stamps,
           study_progress reaches `complete`.
  replay   Be the wind replay: publish the first --samples rows of --csv as WindSample on
           rt/<ns>/wind and /clock, in lockstep with the accountant's StudyProgress (window
           --window), until StudyProgress.complete. Faults: `--drop SEQ` never publishes wind
           sample SEQ, `--repeat SEQ` publishes it twice in a row (both repeatable); the run
           then must NOT complete: it ends well (exit 0) once every wind reader has left after
           the fault (the plant and the controller stopped on it), and fails (exit 1) if the
           study completes all the same.
  graph    Watch the ROS graph as `ros2 node list` / `ros2 node info` and `/rosout` see it:
           read `ros_discovery_info` (rmw_dds_common/ParticipantEntitiesInfo, Gid of
           --gid-size bytes: 16 from Iron on, ros2-client's default `jazzy`; 24 up to Humble)
           and `rt/rosout` (rcl_interfaces/Log), and the data topics only to learn their writers'
           GUIDs. Each --node (default the four in --ns) must appear with its namespace and name,
           its participant's GUID as gid, at least one writer gid, every writer discovered from
           its participant listed in some node's writer_gid_seq (its rosout writer and the writers
           of the topics it publishes in particular), and must log its start line (START_LINES)
           at INFO as logger `<ns with dots>.<name>`. Ends when all have done so, or with
           --until-left once all have left the graph again (withdrawn from ros_discovery_info, or
           gone with their participant).

Standard output carries machine-readable lines for the test driver, everything else goes to
standard error:
  EVENT ready                          all entities exist
  EVENT matched <dds topic> <n>        the number of matched remote endpoints changed
  EVENT published <n>                  (replay) the first window is written
  EVENT dropped|repeated <seq>         (replay) the fault is injected
  EVENT node <fqn> <writers>           (graph) a node appears in ros_discovery_info
  EVENT log <logger> <level>           (graph) a logger's first /rosout entry at that level
  EVENT started <fqn>                  (graph) a node is in the graph and logged its start line
  EVENT left <fqn> withdrawn|gone      (graph) a node left the graph
  SUMMARY {json}                       the result, also on success
Exit status: 0 all checks passed, 1 a check failed, 2 usage or set-up error, 3 timeout.

Cyclone on loopback: unless CYCLONEDDS_URI is set, the peer configures Cyclone for 127.0.0.1
only (`--cyclone-config loopback`, see LOOPBACK_CONFIG): this host's `lo` has no MULTICAST flag,
so Cyclone is told to use `lo` without multicast and to send its SPDP by unicast to 127.0.0.1
(ParticipantIndex auto: it takes a unicast port like RustDDS's participants, which send their
SPDP to 127.0.0.1 for participant ids 0..11). `--cyclone-config default` keeps Cyclone's own
default (multicast on the best interface; that also works here over eth0).

Usage (the venv comes from scripts/setup-test-deps; tests/integration/interop.rs drives both modes):
  target/pyenv/bin/python tests/interop/cyclone_peer.py types      # the types built from .msg
  ROS_DOMAIN_ID=42 target/pyenv/bin/python tests/interop/cyclone_peer.py observe \
      --csv WIND.csv --samples 500 --ns /t          # then start the four nodes on domain 42
  ROS_DOMAIN_ID=42 target/pyenv/bin/python tests/interop/cyclone_peer.py replay \
      --csv WIND.csv --samples 300 --window 16      # with controller, plant and accountant
  ROS_DOMAIN_ID=42 target/pyenv/bin/python tests/interop/cyclone_peer.py replay \
      --csv WIND.csv --samples 100 --drop 40        # they must stop on sample 41
  ROS_DOMAIN_ID=42 target/pyenv/bin/python tests/interop/cyclone_peer.py garbage \
      --ns /turbine --rate 50 --timeout 30          # undecodable samples the nodes must drop
  ROS_DOMAIN_ID=42 target/pyenv/bin/python tests/interop/cyclone_peer.py graph --until-left

Cyclone details that matter here (cyclonedds 11.0.1):
* A TRANSIENT_LOCAL writer keeps for late-joining readers what its DURABILITY_SERVICE history
  says (default KEEP_LAST 1), not its HISTORY depth: set it to the depth as rmw_cyclonedds does
  (see Dds.qos), or a node that matches after the first samples gets only the last one.
* Readers of the built-in topics (DCPSParticipant/Publication/Subscription) segfault in `take`
  in this version; matched endpoints are inspected with get_subscription_matched_status() and
  (graph) get_matched_publications()/get_matched_publication_data() instead, whose `key` and
  `participant_key` are the remote GUIDs (16 bytes, the same byte order as a Gid).
  DataWriter.wait_for_acks raises AttributeError on timeout; it is not used.

What ros2-client 0.12.1 does differently from rcl/rmw (seen with graph, tolerated here because
`ros2 node list`/`ros2 topic echo /rosout` accept it):
* its own /rosout writer is KEEP_LAST 1 (rcl: 1000, lifespan 10 s); our nodes replace it with
  one of rcl's QoS (turbine_ros::node::rosout_qos), so a late reader gets the start line too;
* a node's writer_gid_seq also lists the participant's ros_discovery_info writer (a topic
  without the `rt/` prefix, which the ROS tools do not show as a ROS topic);
* at exit the final, empty ros_discovery_info is sometimes not delivered: the node then leaves
  the graph with its participant (`gone`), as the ROS graph cache handles it too.
"""

from __future__ import annotations

import argparse
import csv
import datetime as _dt
import json
import math
import os
import re
import sys
import time
from collections import Counter
from pathlib import Path
from typing import Any, Dict, List, Optional, Tuple

LOOPBACK_CONFIG = (
    '<CycloneDDS><Domain id="any">'
    "<General><Interfaces><NetworkInterface name=\"lo\"/></Interfaces>"
    "<AllowMulticast>false</AllowMulticast></General>"
    "<Discovery><Peers><Peer address=\"127.0.0.1\"/></Peers>"
    "<ParticipantIndex>auto</ParticipantIndex>"
    "<MaxAutoParticipantIndex>20</MaxAutoParticipantIndex></Discovery>"
    "</Domain></CycloneDDS>"
)

REPO = Path(__file__).resolve().parents[2]
DEFAULT_MSGS = REPO / "msgs"

# The standard interfaces our messages use, as their upstream .msg definitions (comments left
# out). They are parsed by the same parser as our own files; a package directory given with
# --msg-path overrides them.
STANDARD_MSGS = {
    "builtin_interfaces/Time": "int32 sec\nuint32 nanosec\n",
    "builtin_interfaces/Duration": "int32 sec\nuint32 nanosec\n",
    "std_msgs/Header": "builtin_interfaces/Time stamp\nstring frame_id\n",
    "rosgraph_msgs/Clock": "builtin_interfaces/Time clock\n",
    # /rosout (rcl_interfaces/msg/Log)
    "rcl_interfaces/Log": (
        "byte DEBUG=10\nbyte INFO=20\nbyte WARN=30\nbyte ERROR=40\nbyte FATAL=50\n"
        "builtin_interfaces/Time stamp\nuint8 level\nstring name\nstring msg\nstring file\n"
        "string function\nuint32 line\n"
    ),
    # ros_discovery_info (rmw_dds_common/msg); Gid.msg depends on the distribution (GID_MSG).
    "rmw_dds_common/NodeEntitiesInfo": (
        "string<=256 node_namespace\nstring<=256 node_name\n"
        "Gid[] reader_gid_seq\nGid[] writer_gid_seq\n"
    ),
    "rmw_dds_common/ParticipantEntitiesInfo": "Gid gid\nNodeEntitiesInfo[] node_entities_info_seq\n",
}
# rmw_dds_common/msg/Gid: `char[24] data` up to Humble, `char[16] data` from Iron on (rmw_dds_common
# 2.0.0); ros2-client takes the size from its distribution feature (ours: jazzy, 16).
GID_MSG = {16: "char[16] data\n", 24: "char[24] data\n"}


def log(msg: str) -> None:
    print(f"[cyclone_peer] {msg}", file=sys.stderr, flush=True)


def emit(line: str) -> None:
    print(line, flush=True)


class SetupError(Exception):
    """Bad arguments, .msg files or CSV (exit 2)."""


# --------------------------------------------------------------------------------------------
# .msg grammar (ros2-conventions.md 2.2)

PRIMITIVES = {
    "bool", "byte", "char", "int8", "uint8", "int16", "uint16", "int32", "uint32",
    "int64", "uint64", "float32", "float64", "string", "wstring",
}
TYPE_RE = re.compile(
    r"^(?P<base>[A-Za-z][A-Za-z0-9_]*(?:/(?:msg/)?[A-Za-z][A-Za-z0-9_]*)?)"
    r"(?:<=(?P<strbound>\d+))?"
    r"(?:\[(?P<arr>(?:<=)?\d*)\])?$"
)
FIELD_NAME_RE = re.compile(r"^[a-z][a-z0-9_]*$")
CONST_RE = re.compile(r"^(?P<type>[^\s=]+)\s+(?P<name>[A-Za-z][A-Za-z0-9_]*)\s*=(?P<value>.*)$")


def strip_comment(line: str) -> str:
    """Drops a `#` comment that is not inside a quoted string."""
    quote = None
    for i, c in enumerate(line):
        if quote:
            if c == "\\":
                continue
            if c == quote:
                quote = None
        elif c in "'\"":
            quote = c
        elif c == "#":
            return line[:i]
    return line


class FieldSpec:
    def __init__(self, type_: str, name: str, base: str, str_bound: Optional[int],
                 array: Optional[Tuple[str, Optional[int]]]):
        self.type, self.name, self.base, self.str_bound, self.array = type_, name, base, str_bound, array

    def __repr__(self) -> str:
        return f"{self.type} {self.name}"


class MsgSpec:
    def __init__(self, full_name: str, fields: List[FieldSpec], constants: Dict[str, Any]):
        self.full_name, self.fields, self.constants = full_name, fields, constants


def parse_type(text: str, where: str) -> Tuple[str, Optional[int], Optional[Tuple[str, Optional[int]]]]:
    m = TYPE_RE.match(text)
    if not m:
        raise SetupError(f"{where}: cannot parse type `{text}`")
    base = m.group("base").replace("/msg/", "/")
    sb = m.group("strbound")
    if sb is not None and base not in ("string", "wstring"):
        raise SetupError(f"{where}: `<=N` only bounds strings, got `{text}`")
    arr = m.group("arr")
    array = None
    if arr is not None:
        if arr == "":
            array = ("sequence", None)
        elif arr.startswith("<="):
            array = ("bounded", int(arr[2:]))
        else:
            array = ("fixed", int(arr))
    return base, int(sb) if sb else None, array


def parse_constant_value(type_: str, value: str) -> Any:
    value = value.strip()
    if type_.startswith("string") or type_.startswith("wstring"):
        if len(value) >= 2 and value[0] == value[-1] and value[0] in "'\"":
            return value[1:-1]
        return value
    if type_ == "bool":
        return value.lower() in ("true", "1")
    if type_.startswith("float"):
        return float(value)
    return int(value, 0)


def parse_msg(full_name: str, text: str, where: str) -> MsgSpec:
    fields: List[FieldSpec] = []
    constants: Dict[str, Any] = {}
    for lineno, raw in enumerate(text.splitlines(), 1):
        line = strip_comment(raw).strip()
        if not line:
            continue
        at = f"{where}:{lineno}"
        parts = line.split(None, 1)
        if len(parts) < 2:
            raise SetupError(f"{at}: expected `TYPE name`, got `{line}`")
        c = CONST_RE.match(line)
        if c:
            # TYPE NAME=VALUE (a field default has no `=` after the name): no place in the layout.
            if c.group("type") not in PRIMITIVES and not c.group("type").startswith("string"):
                raise SetupError(f"{at}: constants must have a primitive type: `{line}`")
            constants[c.group("name")] = parse_constant_value(c.group("type"), c.group("value"))
            continue
        type_text, rest = parts
        rest_parts = rest.split(None, 1)
        name = rest_parts[0]
        # rest_parts[1], if any, is a default value: it does not change the layout.
        if not FIELD_NAME_RE.match(name) or "__" in name or name.endswith("_"):
            raise SetupError(f"{at}: bad field name `{name}`")
        base, sb, array = parse_type(type_text, at)
        if base not in PRIMITIVES and "/" not in base:
            # `Type` alone: a type of the same package (`Header` is not special in ROS 2).
            base = f"{full_name.split('/')[0]}/{base}"
        fields.append(FieldSpec(type_text, name, base, sb, array))
    return MsgSpec(full_name, fields, constants)


class TypeRegistry:
    """Builds cyclonedds IdlStruct classes from .msg definitions, on demand."""

    def __init__(self, msg_paths: List[Path], gid_size: int = 16):
        from cyclonedds.idl import types as T
        self.T = T
        self.paths = msg_paths
        self.standard = dict(STANDARD_MSGS, **{"rmw_dds_common/Gid": GID_MSG[gid_size]})
        self.specs: Dict[str, MsgSpec] = {}
        self.classes: Dict[str, Any] = {}
        self.sources: Dict[str, str] = {}
        self.prim = {
            "bool": bool, "byte": T.byte, "char": T.uint8, "int8": T.int8, "uint8": T.uint8,
            "int16": T.int16, "uint16": T.uint16, "int32": T.int32, "uint32": T.uint32,
            "int64": T.int64, "uint64": T.uint64, "float32": T.float32, "float64": T.float64,
        }

    def spec(self, full_name: str) -> MsgSpec:
        if full_name in self.specs:
            return self.specs[full_name]
        pkg, name = full_name.split("/")
        text = None
        for root in self.paths:
            candidate = root / pkg / "msg" / f"{name}.msg"
            if candidate.is_file():
                text, where = candidate.read_text(encoding="utf-8"), str(candidate)
                break
        if text is None and full_name in self.standard:
            text, where = self.standard[full_name], f"<standard {full_name}>"
        if text is None:
            raise SetupError(f"no definition of {full_name} under {', '.join(map(str, self.paths))}")
        s = parse_msg(full_name, text, where)
        self.specs[full_name] = s
        self.sources[full_name] = where
        return s

    def dds_type_name(self, full_name: str) -> str:
        pkg, name = full_name.split("/")
        return f"{pkg}::msg::dds_::{name}_"

    def idl_type(self, f: FieldSpec, stack: Tuple[str, ...]):
        T = self.T
        if f.base == "string":
            elem = T.bounded_str[f.str_bound] if f.str_bound else str
        elif f.base == "wstring":
            raise SetupError(f"wstring is not supported ({f})")
        elif f.base in self.prim:
            elem = self.prim[f.base]
        else:
            elem = self.cls(f.base, stack)
        if f.array is None:
            return elem
        kind, n = f.array
        if kind == "fixed":
            return T.array[elem, n]
        if kind == "bounded":
            return T.sequence[elem, n]
        return T.sequence[elem]

    def cls(self, full_name: str, stack: Tuple[str, ...] = ()):
        if full_name in self.classes:
            return self.classes[full_name]
        if full_name in stack:
            raise SetupError(f"recursive message definition: {' -> '.join(stack + (full_name,))}")
        from cyclonedds.idl import make_idl_struct
        s = self.spec(full_name)
        fields = {f.name: self.idl_type(f, stack + (full_name,)) for f in s.fields}
        if not fields:
            fields = {"structure_needs_at_least_one_member": self.T.uint8}
        # ROS 2 types are final structs (rmw_cyclonedds); the default of cyclonedds-python.
        c = make_idl_struct(full_name.split("/")[1] + "_", self.dds_type_name(full_name), fields)
        self.classes[full_name] = c
        return c

    def constants(self, full_name: str) -> Dict[str, Any]:
        return self.spec(full_name).constants


# --------------------------------------------------------------------------------------------
# The wind file (same rules as turbine_core::wind for what the nodes see)

MISSING = {"", "NaN", "NA", "-999", "-9999"}


def parse_time(cell: str) -> float:
    cell = cell.strip()
    try:
        return float(cell)
    except ValueError:
        pass
    text = cell[:-1] + "+00:00" if cell.endswith("Z") else cell
    t = _dt.datetime.fromisoformat(text)
    if t.tzinfo is None:
        t = t.replace(tzinfo=_dt.timezone.utc)
    return t.timestamp()


class Row:
    __slots__ = ("seq", "t", "value")

    def __init__(self, seq: int, t: float, value: Optional[float]):
        self.seq, self.t, self.value = seq, t, value


def read_rows(path: Path, limit: int, time_column: Optional[str], speed_column: Optional[str]):
    with open(path, newline="", encoding="utf-8") as f:
        reader = csv.reader(f)
        try:
            header = [h.strip() for h in next(reader)]
        except StopIteration:
            raise SetupError(f"{path}: empty file")
        ti = header.index(time_column) if time_column else 0
        vi = header.index(speed_column) if speed_column else (1 if len(header) > 1 else None)
        if vi is None:
            raise SetupError(f"{path}: no wind-speed column")
        rows: List[Row] = []
        for r in reader:
            if not r or all(not c.strip() for c in r):
                continue
            if limit and len(rows) >= limit:
                break
            cell = r[vi].strip() if vi < len(r) else ""
            value = None if cell in MISSING else float(cell)
            rows.append(Row(len(rows), parse_time(r[ti]), value))
    if len(rows) < 2:
        raise SetupError(f"{path}: {len(rows)} data row(s); need at least 2")
    steps = Counter(round((b.t - a.t) * 1000) for a, b in zip(rows, rows[1:]))
    # The most common step, the smallest on a tie (as turbine_core's modal_step).
    best = max(steps.values())
    step_ms = min(s for s, n in steps.items() if n == best)
    return rows, step_ms / 1000.0


def split_time(t: float) -> Tuple[int, int]:
    """builtin_interfaces/Time of seconds, as the nodes' Time::from_secs_f64."""
    sec = math.floor(t)
    ns = round((t - sec) * 1e9)
    if ns >= 1_000_000_000:
        ns -= 1_000_000_000
        sec += 1
    return int(sec), int(ns)


# --------------------------------------------------------------------------------------------
# DDS

# DDS QoS policy ids (DDS 1.4 / Cyclone dds_qos_policy_id_t), for incompatible-QoS reports.
POLICY_NAMES = {
    1: "USER_DATA", 2: "DURABILITY", 3: "PRESENTATION", 4: "DEADLINE", 5: "LATENCY_BUDGET",
    6: "OWNERSHIP", 7: "OWNERSHIP_STRENGTH", 8: "LIVELINESS", 9: "TIME_BASED_FILTER",
    10: "PARTITION", 11: "RELIABILITY", 12: "DESTINATION_ORDER", 13: "HISTORY",
    14: "RESOURCE_LIMITS", 21: "LIFESPAN", 22: "DURABILITY_SERVICE", 23: "DATA_REPRESENTATION",
    24: "TYPE_CONSISTENCY",
}


class Dds:
    def __init__(self, args):
        if args.cyclone_config == "loopback" and not os.environ.get("CYCLONEDDS_URI"):
            os.environ["CYCLONEDDS_URI"] = LOOPBACK_CONFIG
        elif args.cyclone_config == "default":
            os.environ.pop("CYCLONEDDS_URI", None)
        from cyclonedds.domain import DomainParticipant
        from cyclonedds.util import duration
        from cyclonedds.qos import Policy, Qos
        self.Policy, self.Qos, self.duration = Policy, Qos, duration
        self.domain = args.domain
        self.dp = DomainParticipant(args.domain)
        self.topics: Dict[str, Any] = {}
        self.readers: Dict[str, Any] = {}
        self.writers: Dict[str, Any] = {}
        self.matched: Dict[str, int] = {}
        # Incompatible-QoS matches seen (they also explain a topic that never matches).
        self.problems: List[str] = []
        # With track_publications (graph mode): every remote writer ever matched by one of our
        # readers, per DDS topic: {writer GUID hex: participant GUID hex} (16 bytes each).
        self.track_publications = False
        self.publications: Dict[str, Dict[str, str]] = {}
        # ... and those matched now: {DDS topic: set of writer GUID hex}
        self.current_publications: Dict[str, set] = {}

    def incompatible(self, what: str, name: str, status, peers: str) -> None:
        if status.total_count_change:
            pol = POLICY_NAMES.get(status.last_policy_id, f"policy {status.last_policy_id}")
            msg = (f"incompatible QoS on {name}: {what} {pol} "
                   f"({status.total_count} remote {peers} so far)")
            log(msg)
            if msg not in self.problems:
                self.problems.append(msg)

    def qos(self, durability: str, depth: Optional[int], writer: bool):
        P = self.Policy
        pol = [
            P.Reliability.Reliable(max_blocking_time=self.duration(seconds=1)),
            P.Durability.TransientLocal if durability == "transient_local" else P.Durability.Volatile,
            P.History.KeepLast(depth) if depth else P.History.KeepAll,
        ]
        if writer:
            # What ROS 2 puts on the wire: CDR_LE (XCDR1).
            pol.append(P.DataRepresentation(use_cdrv0_representation=True))
            if durability == "transient_local":
                # Cyclone keeps for late joiners only what DURABILITY_SERVICE says (default
                # KEEP_LAST 1!), not the writer's history depth; rmw_cyclonedds sets it to the
                # depth, and so must we, or a node joining after the first samples gets the
                # last one only.
                pol.append(P.DurabilityService(
                    cleanup_delay=0, history=P.History.KeepLast(depth),
                    max_samples=-1, max_instances=-1, max_samples_per_instance=-1))
        return self.Qos(*pol)

    def topic(self, name: str, cls):
        from cyclonedds.topic import Topic
        if name not in self.topics:
            self.topics[name] = Topic(self.dp, name, cls)
        return self.topics[name]

    def reader(self, name: str, cls, durability: str):
        from cyclonedds.sub import DataReader
        # Same reliability and durability as the writers; KEEP_ALL so that this observer itself
        # drops nothing (history depth does not take part in matching).
        r = DataReader(self.dp, self.topic(name, cls), qos=self.qos(durability, None, False))
        self.readers[name] = r
        self.matched[name] = 0
        return r

    def writer(self, name: str, cls, durability: str, depth: int):
        from cyclonedds.pub import DataWriter
        w = DataWriter(self.dp, self.topic(name, cls), qos=self.qos(durability, depth, True))
        self.writers[name] = w
        self.matched["w:" + name] = 0
        return w

    def poll_matches(self) -> None:
        for name, r in self.readers.items():
            n = r.get_subscription_matched_status().current_count
            if n != self.matched[name]:
                self.matched[name] = n
                emit(f"EVENT matched {name} {n}")
                if self.track_publications:
                    self.record_publications(name, r)
            self.incompatible("we request what the writer does not offer:", name,
                              r.get_requested_incompatible_qos_status(), "writer(s)")
        for name, w in self.writers.items():
            n = w.get_publication_matched_status().current_count
            if n != self.matched["w:" + name]:
                self.matched["w:" + name] = n
                emit(f"EVENT matched {name} {n}")
            self.incompatible("a reader requests more than we offer:", name,
                              w.get_offered_incompatible_qos_status(), "reader(s)")

    def record_publications(self, name: str, r) -> None:
        """Notes the GUIDs of the writers `r` is matched with (and their participants')."""
        seen = self.publications.setdefault(name, {})
        try:
            handles = r.get_matched_publications()
        except Exception as e:
            log(f"cannot list the writers matched on {name}: {type(e).__name__}: {e}")
            return
        now = set()
        for h in handles:
            try:
                d = r.get_matched_publication_data(h)
            except Exception:  # gone in the meantime
                continue
            if d is not None:
                seen[d.key.bytes.hex()] = d.participant_key.bytes.hex()
                now.add(d.key.bytes.hex())
        self.current_publications[name] = now

    def describe_matches(self) -> str:
        out = []
        for name, r in self.readers.items():
            out.append(f"{name}: {r.get_subscription_matched_status().current_count} writer(s)")
        for name, w in self.writers.items():
            out.append(f"{name}: {w.get_publication_matched_status().current_count} reader(s)")
        return "; ".join(out)

    def waitset(self):
        from cyclonedds.core import ReadCondition, ViewState, InstanceState, SampleState, WaitSet
        ws = WaitSet(self.dp)
        self._conds = []
        for r in self.readers.values():
            c = ReadCondition(r, SampleState.Any | ViewState.Any | InstanceState.Any)
            ws.attach(c)
            self._conds.append(c)
        return ws


def topic_names(ns: str) -> Dict[str, str]:
    ns = "/" + ns.strip("/") if ns.strip("/") else ""
    t = lambda n: f"rt{ns}/{n}"
    return {
        "wind": t("wind"),
        "generator_state": t("generator_state"),
        "torque_command": t("torque_command"),
        "sample_energy": t("sample_energy"),
        "energy": t("energy"),
        "study_progress": t("study_progress"),
        "clock": "rt/clock",
    }


# Type, durability and writer depth of each topic (README / turbine_nodes::*_qos).
TOPICS = {
    "wind": ("turbine_msgs/WindSample", "transient_local", 48),
    "generator_state": ("turbine_msgs/GeneratorState", "transient_local", 48),
    "torque_command": ("turbine_msgs/TorqueCommand", "transient_local", 48),
    "sample_energy": ("turbine_msgs/SampleEnergy", "transient_local", 48),
    "energy": ("turbine_msgs/EnergyReport", "volatile", 10),
    "study_progress": ("turbine_msgs/StudyProgress", "transient_local", 1),
    "clock": ("rosgraph_msgs/Clock", "volatile", 1),
}


def finite(*xs) -> bool:
    return all(isinstance(x, (int, float)) and math.isfinite(x) for x in xs)


def close(a: float, b: float, rel: float = 1e-9) -> bool:
    return a == b or abs(a - b) <= rel * max(abs(a), abs(b))


# --------------------------------------------------------------------------------------------
# observe

class Observer:
    def __init__(self, args, reg: TypeRegistry, rows: List[Row], step_s: float):
        self.args, self.reg, self.rows, self.step_s = args, reg, rows, step_s
        self.n = len(rows)
        self.errors: List[str] = []
        self.wind: Dict[int, Any] = {}
        self.states: Dict[Tuple[int, int], Any] = {}
        self.commands: Dict[Tuple[int, int], Any] = {}
        self.energies: Dict[int, Any] = {}
        self.reports: List[Any] = []
        self.progress: List[Any] = []
        self.clocks: List[Tuple[int, int]] = []
        self.counts = Counter()
        tc = reg.constants("turbine_msgs/TorqueCommand")
        self.regimes = {v for k, v in tc.items() if k.startswith("REGIME_")}
        self.unknown = tc.get("REGIME_UNKNOWN", 0)
        self.pitch_modes = {v for k, v in tc.items() if k.startswith("PITCH_")}
        self.complete_at: Optional[float] = None
        self.stamps = {split_time(r.t) for r in rows}

    def err(self, msg: str) -> None:
        if len(self.errors) < 200:
            self.errors.append(msg)

    def on_wind(self, m) -> None:
        self.counts["wind"] += 1
        s = m.sequence
        if not 0 <= s < self.n:
            return self.err(f"wind: sequence {s} outside 0..{self.n - 1}")
        if s in self.wind:
            return self.err(f"wind: sample {s} received twice")
        self.wind[s] = m
        r = self.rows[s]
        valid = r.value is not None
        v = r.value if valid else 0.0
        if m.total != self.n:
            self.err(f"wind {s}: total {m.total}, expected {self.n}")
        if m.valid != valid:
            self.err(f"wind {s}: valid {m.valid}, the file row says {valid}")
        if m.measured_speed != v or m.true_speed != v:
            self.err(f"wind {s}: speeds {m.measured_speed}/{m.true_speed}, file row {r.value}")
        if (m.header.stamp.sec, m.header.stamp.nanosec) != split_time(r.t):
            self.err(f"wind {s}: stamp {m.header.stamp.sec}.{m.header.stamp.nanosec:09d}, file row {r.t}")
        if m.duration != self.step_s:
            self.err(f"wind {s}: duration {m.duration}, file step {self.step_s}")

    def on_state(self, m) -> None:
        self.counts["generator_state"] += 1
        key = (m.sequence, m.step)
        if not 0 <= m.sequence < self.n:
            return self.err(f"generator_state: sequence {m.sequence} outside 0..{self.n - 1}")
        if key in self.states:
            return self.err(f"generator_state {key}: received twice")
        self.states[key] = m
        r = self.rows[m.sequence]
        if r.value is None:
            self.err(f"generator_state {key}: for a missing sample")
        if not finite(m.generator_speed, m.machine_torque, m.pitch, m.power):
            self.err(f"generator_state {key}: non-finite values {m}")
        elif m.generator_speed < 0 or m.machine_torque > 0 or m.power < -1e-6:
            self.err(f"generator_state {key}: not generating: {m}")
        if r.value and not finite(m.tip_speed_ratio, m.power_coefficient):
            self.err(f"generator_state {key}: non-finite lambda/c_P at {r.value} m/s: {m}")
        if m.step == 0 and (m.header.stamp.sec, m.header.stamp.nanosec) != split_time(r.t):
            self.err(f"generator_state {key}: stamp is not the wind sample's")
        # Steady-state: the starting state (step 0) and, after the command, the settled one
        # (step 1, stamped at the sample's end: the 10-min record a SCADA system keeps).
        if self.args.method == "steady-state" and m.step not in (0, 1):
            self.err(f"generator_state {key}: step {m.step} in steady-state")
        if self.args.method == "steady-state" and m.step == 1 and not m.commanded:
            self.err(f"generator_state {key}: a settled state that is not commanded")

    def on_command(self, m) -> None:
        self.counts["torque_command"] += 1
        key = (m.sequence, m.step)
        if not 0 <= m.sequence < self.n:
            return self.err(f"torque_command: sequence {m.sequence} outside 0..{self.n - 1}")
        if key in self.commands:
            return self.err(f"torque_command {key}: received twice")
        self.commands[key] = m
        if m.regime not in self.regimes - {self.unknown}:
            self.err(f"torque_command {key}: regime code {m.regime} not one of {sorted(self.regimes)}")
        if m.pitch_mode not in self.pitch_modes:
            self.err(f"torque_command {key}: pitch mode {m.pitch_mode} not one of {sorted(self.pitch_modes)}")
        if not finite(m.torque_ref, m.hold_speed) or m.torque_ref > 0 or m.hold_speed < 0:
            self.err(f"torque_command {key}: insane values {m}")

    def on_energy(self, m) -> None:
        self.counts["sample_energy"] += 1
        s = m.sequence
        if not 0 <= s < self.n:
            return self.err(f"sample_energy: sequence {s} outside 0..{self.n - 1}")
        if s in self.energies:
            return self.err(f"sample_energy {s}: received twice")
        self.energies[s] = m
        valid = self.rows[s].value is not None
        if m.valid != valid:
            self.err(f"sample_energy {s}: valid {m.valid}, the file row says {valid}")
        if valid and m.regime not in self.regimes - {self.unknown}:
            self.err(f"sample_energy {s}: regime code {m.regime}")
        if not valid and (m.regime != self.unknown or m.energy != 0.0):
            self.err(f"sample_energy {s}: missing sample with regime {m.regime}, energy {m.energy}")
        if not finite(m.energy, m.duration, m.gamma, m.fast_forwarded) or m.energy < 0 \
                or not 0 < m.gamma <= 1.5 or m.fast_forwarded < 0:
            self.err(f"sample_energy {s}: insane values {m}")
        if m.duration != self.step_s:
            self.err(f"sample_energy {s}: duration {m.duration}, file step {self.step_s}")
        if self.args.method == "steady-state" and (m.control_steps != 0 or not m.settled):
            self.err(f"sample_energy {s}: control_steps {m.control_steps}, settled {m.settled} in steady-state")

    def on_report(self, m) -> None:
        self.counts["energy"] += 1
        self.reports.append(m)
        e = list(m.energy_by_regime)
        if len(e) != 4 or not finite(m.energy, m.earnings, m.gamma, *e):
            return self.err(f"energy: insane report {m}")
        if not close(sum(e), m.energy, 1e-9):
            self.err(f"energy: regimes sum to {sum(e)}, total {m.energy}")
        if m.samples_total != self.n or m.samples_accounted > self.n:
            self.err(f"energy: {m.samples_accounted}/{m.samples_total} samples, expected total {self.n}")
        if self.args.ns and m.turbine != "/" + self.args.ns.strip("/"):
            self.err(f"energy: turbine `{m.turbine}`, expected `/{self.args.ns.strip('/')}`")

    def on_progress(self, m) -> None:
        self.counts["study_progress"] += 1
        if self.progress and m.samples_done < self.progress[-1].samples_done:
            self.err(f"study_progress went back from {self.progress[-1].samples_done} to {m.samples_done}")
        self.progress.append(m)
        if m.samples_total != self.n or m.samples_done > self.n:
            self.err(f"study_progress: {m.samples_done}/{m.samples_total}, expected total {self.n}")
        if m.complete and self.complete_at is None:
            self.complete_at = time.monotonic()
            if m.samples_done != self.n:
                self.err(f"study_progress complete at {m.samples_done}/{self.n}")

    def on_clock(self, m) -> None:
        self.counts["clock"] += 1
        st = (m.clock.sec, m.clock.nanosec)
        if st not in self.stamps:
            self.err(f"clock {st[0]}.{st[1]:09d} is no wind sample's stamp")
        if self.clocks and st < self.clocks[-1]:
            self.err(f"clock went back from {self.clocks[-1]} to {st}")
        self.clocks.append(st)

    def final_checks(self) -> None:
        n = self.n
        missing = [i for i in range(n) if i not in self.wind]
        if missing:
            self.err(f"wind: {len(missing)} of {n} samples never arrived (first {missing[:10]})")
        valid = {r.seq for r in self.rows if r.value is not None}
        s0 = {s for (s, k) in self.states if k == 0}
        if s0 != valid:
            self.err(f"generator_state step 0: {len(s0)} samples, expected the {len(valid)} valid ones "
                     f"(missing {sorted(valid - s0)[:10]}, extra {sorted(s0 - valid)[:10]})")
        # Every state is answered, but the steady-state method's settled ones (step 1).
        answered = {k for k in self.states
                    if not (self.args.method == "steady-state" and k[1] == 1)}
        if set(self.commands) != answered:
            a, b = answered - set(self.commands), set(self.commands) - answered
            self.err(f"torque_command/generator_state keys differ: {len(a)} states unanswered "
                     f"(e.g. {sorted(a)[:5]}), {len(b)} commands without state (e.g. {sorted(b)[:5]})")
        lost = [i for i in range(n) if i not in self.energies]
        if lost:
            self.err(f"sample_energy: {len(lost)} of {n} samples never arrived (first {lost[:10]})")
        if self.args.method == "steady-state":
            for s, e in self.energies.items():
                c = self.commands.get((s, 0))
                if e.valid and c is not None and c.regime != e.regime:
                    self.err(f"sample {s}: command regime {c.regime}, energy regime {e.regime}")
        if self.complete_at is None:
            self.err("study_progress never reached complete")
        if not self.clocks:
            self.err("no /clock received")
        elif self.clocks[-1] != split_time(self.rows[-1].t):
            self.err(f"last /clock {self.clocks[-1]} is not the last sample's stamp {split_time(self.rows[-1].t)}")
        final = [r for r in self.reports if r.samples_accounted == n]
        total_wh = sum(e.energy for e in self.energies.values() if e.valid) / 3600.0
        if not final:
            self.err(f"energy: no report with all {n} samples accounted ({len(self.reports)} reports)")
        elif not close(final[-1].energy, total_wh, 1e-9):
            self.err(f"energy: final report {final[-1].energy} Wh, the sample energies sum to {total_wh} Wh")
        gammas = {e.gamma for e in self.energies.values() if e.valid}
        if len(gammas) > 1:
            self.err(f"sample_energy: several gammas {sorted(gammas)}")
        for r in self.reports:
            if gammas and r.gamma not in gammas:
                self.err(f"energy: gamma {r.gamma}, samples say {sorted(gammas)}")

    def done(self) -> bool:
        return (self.complete_at is not None and len(self.wind) == self.n
                and len(self.energies) == self.n
                and any(r.samples_accounted == self.n for r in self.reports))

    def summary(self) -> Dict[str, Any]:
        final = [r for r in self.reports if r.samples_accounted == self.n]
        return {
            "mode": "observe",
            "samples": self.n,
            "valid": sum(r.value is not None for r in self.rows),
            "received": dict(self.counts),
            "wind_unique": len(self.wind),
            "states": len(self.states),
            "commands": len(self.commands),
            "sample_energies": len(self.energies),
            "regimes": dict(Counter(str(e.regime) for e in self.energies.values())),
            "clock_last": list(self.clocks[-1]) if self.clocks else None,
            "complete": self.complete_at is not None,
            "energy_wh": final[-1].energy if final else None,
            "energy_by_regime_wh": list(final[-1].energy_by_regime) if final else None,
            "sample_energy_sum_wh": sum(e.energy for e in self.energies.values() if e.valid) / 3600.0,
            "gamma": next((e.gamma for e in self.energies.values() if e.valid), None),
            "errors": self.errors,
        }


def observe(args, reg: TypeRegistry) -> int:
    rows, step_s = read_rows(Path(args.csv), args.samples, args.time_column, args.speed_column)
    names = topic_names(args.ns)
    dds = Dds(args)
    ob = Observer(args, reg, rows, step_s)
    handlers = {
        "wind": ob.on_wind, "generator_state": ob.on_state, "torque_command": ob.on_command,
        "sample_energy": ob.on_energy, "energy": ob.on_report, "study_progress": ob.on_progress,
        "clock": ob.on_clock,
    }
    readers = []
    for key, (typ, durability, _depth) in TOPICS.items():
        readers.append((key, dds.reader(names[key], reg.cls(typ), durability), handlers[key]))
    ws = dds.waitset()
    emit("EVENT ready")
    log(f"observing {', '.join(names.values())} on domain {dds.domain}, {len(rows)} rows of {args.csv}")
    start = time.monotonic()
    deadline = start + args.timeout
    timed_out = False
    while True:
        ws.wait(dds.duration(milliseconds=50))
        dds.poll_matches()
        for key, r, h in readers:
            while True:
                batch = r.take(N=256)
                if not batch:
                    break
                for m in batch:
                    if getattr(m, "sample_info", None) is not None and not m.sample_info.valid_data:
                        continue
                    try:
                        h(m)
                    except Exception as e:  # a message our types cannot even be checked with
                        ob.err(f"{key}: cannot check {m!r}: {type(e).__name__}: {e}")
        now = time.monotonic()
        if ob.complete_at is not None and (ob.done() or now - ob.complete_at > args.grace):
            break
        if now > deadline:
            timed_out = True
            break
    ob.final_checks()
    summary = ob.summary()
    summary["wall_s"] = round(time.monotonic() - start, 3)
    summary["matched"] = dds.describe_matches()
    summary["errors"].extend(dds.problems)
    if timed_out:
        summary["errors"].insert(0, f"timeout after {args.timeout} s ({dds.describe_matches()})")
    emit("SUMMARY " + json.dumps(summary, sort_keys=True))
    if args.summary:
        Path(args.summary).write_text(json.dumps(summary, indent=2, sort_keys=True) + "\n")
    for e in summary["errors"][:30]:
        log("FAIL: " + e)
    log(f"observed: {json.dumps(summary['received'], sort_keys=True)}; "
        f"{len(summary['errors'])} error(s); final energy {summary['energy_wh']} Wh")
    if timed_out:
        return 3
    return 1 if summary["errors"] else 0


# --------------------------------------------------------------------------------------------
# graph

# The line each node logs at INFO once its entities exist (nodes/turbine_nodes/src/bin/*.rs).
START_LINES = {
    "wind_replay": "replaying ",
    "regime_controller": "controller ready",
    "generator_plant": "plant ready",
    "energy_accountant": "accounting ",
}
# What each node publishes (keys of topic_names; README, "The ROS 2 node set").
NODE_TOPICS = {
    "wind_replay": ["wind", "clock"],
    "regime_controller": ["torque_command"],
    "generator_plant": ["generator_state", "sample_energy"],
    "energy_accountant": ["energy", "study_progress"],
}
DISCOVERY_INFO = "ros_discovery_info"
ROSOUT = "rt/rosout"
# The RTPS entity id of a participant: the last 4 of its 16 GUID bytes.
PARTICIPANT_ENTITY_ID = "000001c1"


def split_fq(fq: str) -> Tuple[str, str]:
    if not fq.startswith("/"):
        raise SetupError(f"--node wants a fully qualified name (/ns/name), got `{fq}`")
    ns, _, name = fq.rpartition("/")
    return ns or "/", name


def fq_name(ns: str, name: str) -> str:
    return f"{ns.rstrip('/')}/{name}"


def logger_name(ns: str, name: str) -> str:
    """rcl's logger name of a node: /t/regime_controller -> t.regime_controller."""
    return ".".join([p for p in ns.split("/") if p] + [name])


def gid_hex(g) -> str:
    return bytes(g.data).hex()


class Graph:
    """What `ros2 node list` / `ros2 node info` (ros_discovery_info, matched with DDS discovery)
    and `ros2 topic echo /rosout` would show of the nodes."""

    def __init__(self, args, reg: TypeRegistry, dds: Dds, names: Dict[str, str]):
        self.args, self.dds, self.names = args, dds, names
        self.ns = "/" + args.ns.strip("/") if args.ns.strip("/") else "/"
        fqs = args.node or [fq_name(self.ns, n) for n in START_LINES]
        self.expected = [split_fq(f) for f in fqs]
        self.log_levels = reg.constants("rcl_interfaces/Log")
        self.info_level = self.log_levels["INFO"]
        dds.track_publications = True
        self.info_r = dds.reader(DISCOVERY_INFO, reg.cls("rmw_dds_common/ParticipantEntitiesInfo"),
                                 "transient_local")
        self.log_r = dds.reader(ROSOUT, reg.cls("rcl_interfaces/Log"), "transient_local")
        self.start = time.monotonic()
        # participant gid -> the nodes in its latest ros_discovery_info sample
        self.participants: Dict[str, set] = {}
        # (ns, name) -> what was announced for it
        self.nodes: Dict[Tuple[str, str], Dict[str, Any]] = {}
        # logger -> [(level, msg, stamp s, wall s at receipt, file, function, line)]
        self.logs: Dict[str, List[Tuple[int, str, float, float, str, str, int]]] = {}
        self.updates = 0
        self.errors: List[str] = []
        self.started: set = set()

    def err(self, msg: str) -> None:
        if msg not in self.errors and len(self.errors) < 100:
            self.errors.append(msg)

    def poll(self) -> None:
        for topic, r, h in ((DISCOVERY_INFO, self.info_r, self.on_info), (ROSOUT, self.log_r, self.on_log)):
            while True:
                try:
                    batch = r.take(N=64)
                except Exception as e:  # a sample our type cannot read (e.g. a 24-byte Gid)
                    self.err(f"cannot read {topic}: {type(e).__name__}: {e}")
                    break
                if not batch:
                    break
                for m in batch:
                    if getattr(m, "sample_info", None) is not None and not m.sample_info.valid_data:
                        continue  # a writer went away (the instance is no longer alive)
                    h(m)
        self.check_gone()
        for key in self.expected:
            if key not in self.started and key in self.nodes and self.start_line(key):
                self.started.add(key)
                emit(f"EVENT started {fq_name(*key)}")

    def on_info(self, m) -> None:
        self.updates += 1
        gid = gid_hex(m.gid)
        if not gid.endswith(PARTICIPANT_ENTITY_ID):
            self.err(f"ros_discovery_info: participant gid {gid} does not end in the participant "
                     f"entity id {PARTICIPANT_ENTITY_ID} (a Gid of another size? --gid-size)")
        present = set()
        for n in m.node_entities_info_seq:
            key = (n.node_namespace, n.node_name)
            present.add(key)
            readers = [gid_hex(g) for g in n.reader_gid_seq]
            writers = [gid_hex(g) for g in n.writer_gid_seq]
            rec = self.nodes.get(key)
            if rec is None:
                rec = self.nodes[key] = {
                    "participant": gid, "first_s": round(time.monotonic() - self.start, 3),
                    "updates": 0, "left": None, "left_s": None,
                    "writers_ever": set(), "readers_ever": set(),
                }
                emit(f"EVENT node {fq_name(*key)} {len(writers)}")
            elif rec["participant"] != gid:
                self.err(f"node {fq_name(*key)} announced by participants {rec['participant']} "
                         f"and {gid}: `ros2 node list` would list it twice")
            rec["updates"] += 1
            rec["readers"], rec["writers"] = readers, writers
            rec["readers_ever"].update(readers)
            rec["writers_ever"].update(writers)
            rec["left"] = None
        for key in self.participants.get(gid, set()) - present:
            self.leave(key, "withdrawn")
        self.participants[gid] = present

    def leave(self, key: Tuple[str, str], how: str) -> None:
        """A node leaves the graph: `withdrawn` from its participant's ros_discovery_info, or
        `gone` with its participant (its ros_discovery_info writer is no longer discovered; the
        ROS graph cache then drops the participant's nodes too)."""
        rec = self.nodes[key]
        if rec["left"] is None:
            rec["left"], rec["left_s"] = how, round(time.monotonic() - self.start, 3)
            emit(f"EVENT left {fq_name(*key)} {how}")

    def check_gone(self) -> None:
        current = self.dds.current_publications.get(DISCOVERY_INFO)
        if current is None:
            return
        known = self.dds.publications[DISCOVERY_INFO]
        alive = {known[w] for w in current}
        for key, rec in self.nodes.items():
            # (a participant whose writer we never listed is not taken for gone)
            if rec["left"] is None and rec["participant"] in known.values() \
                    and rec["participant"] not in alive:
                self.leave(key, "gone")

    def on_log(self, m) -> None:
        entries = self.logs.setdefault(m.name, [])
        if not any(e[0] == m.level for e in entries):
            emit(f"EVENT log {m.name} {m.level}")
        if len(entries) < 50:
            entries.append((m.level, m.msg, m.stamp.sec + m.stamp.nanosec * 1e-9, time.time(),
                            m.file, m.function, m.line))

    def start_line(self, key: Tuple[str, str]):
        prefix = START_LINES.get(key[1], "")
        for e in self.logs.get(logger_name(*key), []):
            if e[0] == self.info_level and e[1].startswith(prefix):
                return e
        return None

    def done(self) -> bool:
        if len(self.started) < len(self.expected):
            return False
        return not self.args.until_left or all(self.nodes[k]["left"] for k in self.expected)

    def final_checks(self) -> None:
        if not self.updates:
            writers = len(self.dds.publications.get(DISCOVERY_INFO, {}))
            self.err(f"no ros_discovery_info sample read from {writers} writer(s) discovered, "
                     f"Gid read as {self.args.gid_size} bytes (Cyclone drops samples it cannot "
                     f"read: a build for a distribution with the other Gid size?)")
        by_participant: Dict[str, set] = {}
        for rec in self.nodes.values():
            by_participant.setdefault(rec["participant"], set()).update(rec["writers_ever"])
        for key in self.expected:
            fq = fq_name(*key)
            rec = self.nodes.get(key)
            if rec is None:
                seen = sorted(fq_name(*k) for k in self.nodes)
                self.err(f"{fq} never appeared in ros_discovery_info: `ros2 node list` would not "
                         f"show it (nodes seen: {seen})")
            else:
                p = rec["participant"]
                if not rec["writers_ever"]:
                    self.err(f"{fq}: no writer gid in ros_discovery_info")
                for g in sorted(rec["writers_ever"] | rec["readers_ever"]):
                    if g[:24] != p[:24]:
                        self.err(f"{fq}: gid {g} is not an entity of its participant {p}")
                # The DDS writers of this participant, as discovered: each must be some node's.
                for topic, pubs in sorted(self.dds.publications.items()):
                    for w, wp in sorted(pubs.items()):
                        if wp == p and w not in by_participant.get(p, set()):
                            self.err(f"{fq}: its participant's writer {w} on {topic} is in no node's "
                                     f"writer_gid_seq (`ros2 node info` would not list it)")
                topics = [ROSOUT]
                if key[0] == self.ns:
                    topics += [self.names[t] for t in NODE_TOPICS.get(key[1], [])]
                for topic in topics:
                    ws = [w for w, wp in self.dds.publications.get(topic, {}).items() if wp == p]
                    if not ws:
                        self.err(f"{fq}: no writer on {topic} from its participant {p} was discovered")
                    elif not any(w in rec["writers_ever"] for w in ws):
                        self.err(f"{fq}: its writer on {topic} ({ws[0]}) is not in its writer_gid_seq")
            logger = logger_name(*key)
            if self.start_line(key) is None:
                got = [(e[0], e[1][:50]) for e in self.logs.get(logger, [])][:5]
                self.err(f"{fq}: no INFO ({self.info_level}) log `{START_LINES.get(key[1], '')}...` "
                         f"from logger `{logger}` on /rosout (its logs: {got}; loggers seen: "
                         f"{sorted(self.logs)})")

    def summary(self) -> Dict[str, Any]:
        nodes = {}
        for key, rec in sorted(self.nodes.items()):
            start = self.start_line(key)
            nodes[fq_name(*key)] = {
                "namespace": key[0], "name": key[1], "participant": rec["participant"],
                "readers": len(rec.get("readers", [])), "writers": len(rec.get("writers", [])),
                "max_writers": len(rec["writers_ever"]), "updates": rec["updates"],
                "first_s": rec["first_s"], "left": rec["left"], "left_s": rec["left_s"],
                "logger": logger_name(*key),
                "start_line": start[1] if start else None, "level": start[0] if start else None,
                # stamp - wall clock at receipt: ~0 on system time, large with use_sim_time
                "stamp_lag_s": round(start[3] - start[2], 3) if start else None,
                "source": f"{start[4]}:{start[6]} {start[5]}" if start else None,
            }
        warnings = [f"{lg}: [{e[0]}] {e[1]}" for lg, es in sorted(self.logs.items())
                    for e in es if e[0] >= self.log_levels["WARN"]]
        return {
            "gid_bytes": self.args.gid_size, "updates": self.updates,
            "participants": len(self.participants), "nodes": nodes,
            "expected": [fq_name(*k) for k in self.expected],
            "loggers": {lg: len(es) for lg, es in sorted(self.logs.items())},
            "warnings": warnings[:20],
            "discovered_writers": {t: len(p) for t, p in sorted(self.dds.publications.items())},
        }


def graph(args, reg: TypeRegistry) -> int:
    names = topic_names(args.ns)
    dds = Dds(args)
    g = Graph(args, reg, dds, names)
    # Readers of the data topics, only for their writers' GUIDs (the data is checked by observe).
    data = [dds.reader(names[k], reg.cls(typ), dur) for k, (typ, dur, _) in TOPICS.items()]
    ws = dds.waitset()
    emit("EVENT ready")
    log(f"watching ros_discovery_info and /rosout on domain {dds.domain} for "
        f"{', '.join(fq_name(*k) for k in g.expected)}")
    deadline = g.start + args.timeout
    timed_out = False
    while not g.done():
        ws.wait(dds.duration(milliseconds=50))
        dds.poll_matches()
        g.poll()
        for r in data:
            while r.take(N=256):
                pass
        if time.monotonic() > deadline:
            timed_out = True
            break
    g.final_checks()
    summary = {"mode": "graph", "graph": g.summary(), "wall_s": round(time.monotonic() - g.start, 3),
               "matched": dds.describe_matches(), "errors": g.errors + dds.problems}
    if timed_out:
        missing = [fq_name(*k) for k in g.expected if k not in g.started]
        stay = [fq_name(*k) for k in g.expected if k in g.nodes and not g.nodes[k]["left"]]
        summary["errors"].insert(0, f"timeout after {args.timeout} s: not started {missing}, "
                                    f"not left {stay if args.until_left else '(not waited for)'}")
    emit("SUMMARY " + json.dumps(summary, sort_keys=True))
    if args.summary:
        Path(args.summary).write_text(json.dumps(summary, indent=2, sort_keys=True) + "\n")
    for e in summary["errors"]:
        log("FAIL: " + e)
    log(f"graph: {len(g.nodes)} node(s) in {g.updates} ros_discovery_info update(s), "
        f"loggers {json.dumps(summary['graph']['loggers'])}; {len(summary['errors'])} error(s)")
    if timed_out:
        return 3
    return 1 if summary["errors"] else 0


# --------------------------------------------------------------------------------------------
# replay

def replay(args, reg: TypeRegistry) -> int:
    rows, step_s = read_rows(Path(args.csv), args.samples, args.time_column, args.speed_column)
    if not 1 <= args.window <= 24:
        raise SetupError("--window must be between 1 and 24 (below RustDDS's 64-sample cache)")
    names = topic_names(args.ns)
    dds = Dds(args)
    Wind = reg.cls("turbine_msgs/WindSample")
    Clock = reg.cls("rosgraph_msgs/Clock")
    Header = reg.cls("std_msgs/Header")
    Time = reg.cls("builtin_interfaces/Time")
    wind_w = dds.writer(names["wind"], Wind, *TOPICS["wind"][1:])
    clock_w = dds.writer(names["clock"], Clock, *TOPICS["clock"][1:])
    progress_r = dds.reader(names["study_progress"], reg.cls("turbine_msgs/StudyProgress"), "transient_local")
    total = len(rows)
    drop, repeat = set(args.drop), set(args.repeat)
    for seq in sorted(drop | repeat):
        if not 0 <= seq < total:
            raise SetupError(f"--drop/--repeat {seq}: not a sample of 0..{total - 1}")
    if drop & repeat:
        raise SetupError(f"samples {sorted(drop & repeat)} both dropped and repeated")
    faults = bool(drop or repeat)
    ws = dds.waitset()
    emit("EVENT ready")
    log(f"replaying {total} rows of {args.csv} (step {step_s} s) on {names['wind']}, "
        f"domain {dds.domain}, window {args.window}"
        + (f"; dropping {sorted(drop)}, repeating {sorted(repeat)}" if faults else ""))
    dropped: List[int] = []
    repeated: List[int] = []

    def publish(i: int) -> None:
        if i in drop:
            dropped.append(i)
            emit(f"EVENT dropped {i}")
            return
        r = rows[i]
        sec, ns = split_time(r.t)
        v = r.value if r.value is not None else 0.0
        clock_w.write(Clock(clock=Time(sec=sec, nanosec=ns)))
        m = Wind(header=Header(stamp=Time(sec=sec, nanosec=ns), frame_id=""),
                 sequence=i, total=total, valid=r.value is not None,
                 measured_speed=v, true_speed=v, duration=step_s,
                 turbulence_intensity=0.0, turbulence_seed=0)
        wind_w.write(m)
        if i in repeat:
            wind_w.write(m)
            repeated.append(i)
            emit(f"EVENT repeated {i}")

    start = time.monotonic()
    deadline = start + args.timeout
    nxt = 0
    while nxt < min(total, args.window):
        publish(nxt)
        nxt += 1
    emit(f"EVENT published {nxt}")
    done, progress_seen, errors, complete = 0, 0, [], False
    # With faults: the wind readers that have matched at most, and whether they all left after
    # a fault was published (the nodes noticed it and stopped: the expected end).
    readers_max, readers_left = 0, False
    last_note = start
    while not complete:
        ws.wait(dds.duration(milliseconds=50))
        dds.poll_matches()
        readers = dds.matched["w:" + names["wind"]]
        readers_max = max(readers_max, readers)
        if faults and (dropped or repeated) and readers_max and readers == 0:
            readers_left = True
            log(f"all {readers_max} wind reader(s) left after the fault")
            break
        for m in progress_r.take(N=64):
            if getattr(m, "sample_info", None) is not None and not m.sample_info.valid_data:
                continue
            progress_seen += 1
            if m.samples_total != total:
                errors.append(f"study_progress says {m.samples_total} samples, we replay {total}")
            if m.samples_done < done:
                errors.append(f"study_progress went back from {done} to {m.samples_done}")
            done = max(done, m.samples_done)
            if m.complete:
                complete = True
                break
            while nxt < total and nxt < done + args.window:
                publish(nxt)
                nxt += 1
        now = time.monotonic()
        if now - last_note > 5:
            last_note = now
            log(f"... published {nxt}/{total}, accounted {done}; {dds.describe_matches()}")
        if now > deadline:
            break
    summary = {
        "mode": "replay", "samples": total, "published": nxt, "samples_done": done,
        "progress_messages": progress_seen, "complete": complete,
        "wall_s": round(time.monotonic() - start, 3), "matched": dds.describe_matches(),
        "errors": errors + dds.problems,
    }
    if faults:
        summary.update(dropped=dropped, repeated=repeated, readers_left=readers_left,
                       wind_readers_max=readers_max)
    if faults and complete:
        summary["errors"].insert(0, f"the study completed although samples {sorted(drop)} were "
                                    f"dropped and {sorted(repeat)} repeated: nobody noticed")
    elif faults and readers_left:
        pass  # the expected end of a fault run
    elif not complete:
        summary["errors"].insert(0, f"timeout after {args.timeout} s: published {nxt}/{total}, "
                                    f"accounted {done} ({dds.describe_matches()})")
    elif nxt != total:
        summary["errors"].append(f"complete after publishing only {nxt}/{total}")
    emit("SUMMARY " + json.dumps(summary, sort_keys=True))
    if args.summary:
        Path(args.summary).write_text(json.dumps(summary, indent=2, sort_keys=True) + "\n")
    for e in summary["errors"]:
        log("FAIL: " + e)
    log(f"replayed {nxt}/{total}, complete {complete}, {summary['wall_s']} s")
    if not complete and not readers_left:
        return 3
    return 1 if summary["errors"] else 0


# --------------------------------------------------------------------------------------------
# garbage

# Layouts published under our type names that cannot decode as them, one per hostile topic:
# a string length beyond the sample (the header's frame_id), a sample cut short, and another
# struct altogether (three doubles: the "header" then claims an absurd frame_id length).
GARBAGE = {
    "wind": ("absurd_length", {"sec": "int32", "nanosec": "uint32", "frame_id_length": "uint32"},
             lambda i: {"sec": i, "nanosec": 0, "frame_id_length": 0xFFFFFF00}),
    "generator_state": ("truncated", {"b": "uint8"}, lambda i: {"b": i % 256}),
    "torque_command": ("wrong_layout", {"x": "float64", "y": "float64", "z": "float64"},
                       lambda i: {"x": -1e300, "y": float(i), "z": 7.5}),
}


def garbage(args, reg: TypeRegistry) -> int:
    """Publishes undecodable samples under our type names at --rate Hz on each topic of
    --topics (in --ns) until --timeout; a foreign participant nobody in the study knows."""
    from cyclonedds.idl import make_idl_struct
    import cyclonedds.idl.types as T
    dds = Dds(args)
    names = topic_names(args.ns)
    writers = []
    for topic in [t for t in args.topics.split(",") if t]:
        if topic not in GARBAGE:
            raise SetupError(f"--topics: no garbage for `{topic}` (known: {', '.join(GARBAGE)})")
        kind, fields, value = GARBAGE[topic]
        type_name = reg.dds_type_name(TOPICS[topic][0])
        cls = make_idl_struct(f"Garbage_{topic}", type_name,
                              {k: getattr(T, v) for k, v in fields.items()})
        _, durability, depth = TOPICS[topic]
        writers.append((topic, kind, cls, value, dds.writer(names[topic], cls, durability, depth)))
    emit("EVENT ready")
    sent = Counter()
    period = 1.0 / args.rate
    start = time.monotonic()
    nxt = start
    i = 0
    while time.monotonic() - start < args.timeout:
        for topic, kind, cls, value, w in writers:
            w.write(cls(**value(i)))
            sent[topic] += 1
        i += 1
        dds.poll_matches()
        nxt += period
        time.sleep(max(0.0, nxt - time.monotonic()))
    summary = {"mode": "garbage", "sent": dict(sent), "rate_hz": args.rate,
               "kinds": {t: GARBAGE[t][0] for t in sent}, "matched": dds.describe_matches(),
               "errors": dds.problems}
    emit("SUMMARY " + json.dumps(summary, sort_keys=True))
    return 0


# --------------------------------------------------------------------------------------------

def main(argv: Optional[List[str]] = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("mode", choices=["observe", "replay", "graph", "garbage", "types"])
    p.add_argument("--csv", default=str(REPO / "data" / "la_haute_borne_R80711_2014_10min.csv"),
                   help="wind file (the one the nodes replay, or the one to replay)")
    p.add_argument("--samples", type=int, default=0, help="first N rows (0: all), = max_samples")
    p.add_argument("--time-column")
    p.add_argument("--speed-column")
    p.add_argument("--ns", default="/t", help="the nodes' namespace (default /t)")
    p.add_argument("--domain", type=int, default=int(os.environ.get("ROS_DOMAIN_ID") or 0),
                   help="DDS domain (default $ROS_DOMAIN_ID or 0)")
    p.add_argument("--msg-path", action="append", default=[],
                   help="directory holding <pkg>/msg/*.msg (repeatable; default msgs/ of the repo)")
    p.add_argument("--method", default="steady-state", choices=["steady-state", "dynamic"])
    p.add_argument("--window", type=int, default=16, help="replay: samples ahead of the accountant")
    p.add_argument("--timeout", type=float, default=60.0, help="give up after this many seconds")
    p.add_argument("--grace", type=float, default=2.0,
                   help="observe: seconds to keep reading after `complete` for late messages")
    p.add_argument("--drop", type=int, action="append", default=[], metavar="SEQ",
                   help="replay: never publish wind sample SEQ (repeatable)")
    p.add_argument("--repeat", type=int, action="append", default=[], metavar="SEQ",
                   help="replay: publish wind sample SEQ twice in a row (repeatable)")
    p.add_argument("--node", action="append", default=[], metavar="FQN",
                   help="graph: a node to expect, /ns/name (repeatable; default the four in --ns)")
    p.add_argument("--gid-size", type=int, choices=[16, 24], default=16,
                   help="graph: Gid bytes in ros_discovery_info (16 from Iron on, 24 up to Humble)")
    p.add_argument("--until-left", action="store_true",
                   help="graph: once all nodes are seen, wait until they withdraw from the graph")
    p.add_argument("--topics", default="wind,generator_state,torque_command",
                   help="garbage: the topics (in --ns) to publish undecodable samples on")
    p.add_argument("--rate", type=float, default=50.0, help="garbage: samples per second per topic")
    p.add_argument("--summary", help="also write the summary JSON here")
    p.add_argument("--cyclone-config", default="loopback", choices=["loopback", "default"],
                   help="loopback (unless CYCLONEDDS_URI is set) or Cyclone's own default")
    args = p.parse_args(argv)
    try:
        reg = TypeRegistry([Path(x) for x in args.msg_path] + [DEFAULT_MSGS], args.gid_size)
        if args.mode == "types":
            graph_types = ["rcl_interfaces/Log", "rmw_dds_common/ParticipantEntitiesInfo",
                           "rmw_dds_common/NodeEntitiesInfo", "rmw_dds_common/Gid"]
            for t in sorted({t for t, _, _ in TOPICS.values()}) + graph_types:
                c = reg.cls(t)
                print(f"{reg.dds_type_name(t)}  ({reg.sources[t]})")
                for f in reg.spec(t).fields:
                    print(f"    {f.name}: {c.__annotations__[f.name]}")
                for k, v in reg.constants(t).items():
                    print(f"    const {k} = {v!r}")
            return 0
        modes = {"observe": observe, "replay": replay, "graph": graph, "garbage": garbage}
        return modes[args.mode](args, reg)
    except SetupError as e:
        log(f"error: {e}")
        return 2


if __name__ == "__main__":
    sys.exit(main())
