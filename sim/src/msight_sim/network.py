"""SUMO network from the twin's map: plain XML (nodes, edges with shapes, connections, roundabout) + netconvert.

Field-notes pitfalls handled here: netconvert shifts coordinates unless told not to
(``--offset.disable-normalization true``), so the network is in site ENU metres as given; lane
connections are written explicitly so that the inner ring lane feeds the left exit lane and the
outer ring lane the right one (the paper's 270-degree trips use the inner lane, 90-degree the outer).
"""

from __future__ import annotations

import shutil
import subprocess
import tempfile
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from msight_sim.roadmap import RoadMap

SPEED_LIMIT_MPS = {"entry": 13.4, "exit": 13.4, "ring": 8.9}  # 30 mph legs, 20 mph ring


class SumoUnavailable(RuntimeError):
    """eclipse-sumo / libsumo are not installed (they are the optional ``sumo`` extra)."""


class NetworkBuildError(RuntimeError):
    """netconvert failed; the message carries its log."""


def sumo_binary(name: str) -> Path:
    """Path of a SUMO tool (netconvert, sumo) from the eclipse-sumo wheel."""
    try:
        import sumo  # type: ignore[import-not-found]
    except ImportError:
        raise SumoUnavailable("SUMO is not installed: pip install 'msight-sim[sumo]' (eclipse-sumo + libsumo)") from None
    path = Path(sumo.SUMO_HOME) / "bin" / name
    if not path.exists():
        raise SumoUnavailable(f"{path} not found in the eclipse-sumo package")
    return path


def _shape(xy: np.ndarray) -> str:
    return " ".join(f"{x:.3f},{y:.3f}" for x, y in xy)


def plain_xml(rm: RoadMap) -> dict[str, str]:
    """The four plain-XML files (nodes, edges, connections) as text, keyed by suffix."""
    nodes = ['<nodes>']
    for nid, (xy, role) in sorted(rm.nodes.items()):
        kind = "dead_end" if role == "leg_end" else "priority"
        nodes.append(f'  <node id={quoteattr(nid)} x="{xy[0]:.3f}" y="{xy[1]:.3f}" type="{kind}"/>')
    nodes.append("</nodes>")
    edges = ["<edges>"]
    ring_edges, ring_nodes = [], []
    for e in sorted(rm.edges.values(), key=lambda e: e.id):
        prio = 3 if e.role == "ring" else 1
        edges.append(
            f'  <edge id={quoteattr(e.id)} from={quoteattr(e.from_node)} to={quoteattr(e.to_node)} priority="{prio}" '
            f'numLanes="{e.lanes}" speed="{SPEED_LIMIT_MPS[e.role]}" width="{e.width_m:.2f}" spreadType="center" '
            f'shape="{_shape(e.xy)}"/>'
        )
        if e.role == "ring":
            ring_edges.append(e.id)
            ring_nodes.append(e.from_node)
    edges.append(f'  <roundabout nodes="{" ".join(sorted(ring_nodes))}" edges="{" ".join(sorted(ring_edges))}"/>')
    edges.append("</edges>")
    cons = ["<connections>"]
    by_from = {e.from_node: e for e in rm.edges.values() if e.role == "ring"}
    for e in sorted(rm.edges.values(), key=lambda e: e.id):
        if e.role == "exit":
            continue
        nxt = by_from[e.to_node]  # the ring edge leaving the node this edge ends at
        for i in range(min(e.lanes, nxt.lanes)):
            cons.append(f'  <connection from="{e.id}" to="{nxt.id}" fromLane="{i}" toLane="{i}"/>')
        if e.role == "ring":
            for x in rm.edges.values():
                if x.role == "exit" and x.from_node == e.to_node:
                    for i in range(min(e.lanes, x.lanes)):
                        cons.append(f'  <connection from="{e.id}" to="{x.id}" fromLane="{i}" toLane="{i}"/>')
    cons.append("</connections>")
    return {"nod.xml": "\n".join(nodes) + "\n", "edg.xml": "\n".join(edges) + "\n", "con.xml": "\n".join(cons) + "\n"}


def build_network(rm: RoadMap, out_net: Path) -> Path:
    """Write the plain XML and run netconvert into ``out_net``; nothing is left behind on failure."""
    exe = sumo_binary("netconvert")
    files = plain_xml(rm)
    with tempfile.TemporaryDirectory(prefix="msight-net-") as tmp:
        t = Path(tmp)
        for suffix, text in files.items():
            (t / f"twin.{suffix}").write_text(text, encoding="utf-8")
        net_tmp = t / "twin.net.xml"
        cmd = [str(exe), "--node-files", str(t / "twin.nod.xml"), "--edge-files", str(t / "twin.edg.xml"),
               "--connection-files", str(t / "twin.con.xml"), "--output-file", str(net_tmp),
               "--offset.disable-normalization", "true", "--no-turnarounds", "true", "--geometry.remove", "false",
               "--roundabouts.guess", "false", "--junctions.corner-detail", "5", "--default.junctions.radius", "2",
               "--no-warnings", "true"]  # fmt: skip
        res = subprocess.run(cmd, capture_output=True, text=True, timeout=120, check=False)
        if res.returncode != 0 or not net_tmp.exists():
            raise NetworkBuildError(f"netconvert failed ({res.returncode}): {res.stderr.strip()[-2000:]}")
        out_net.parent.mkdir(parents=True, exist_ok=True)
        shutil.move(str(net_tmp), str(out_net))
    return out_net


def read_lane_shapes(net_xml: Path) -> dict[str, np.ndarray]:
    """Lane id -> shape (ENU metres), internal junction lanes included (ids starting with ':')."""
    import xml.etree.ElementTree as ET

    out = {}
    for lane in ET.parse(net_xml).getroot().iter("lane"):
        pts = [tuple(map(float, p.split(","))) for p in lane.get("shape", "").split()]
        if len(pts) >= 2:
            out[lane.get("id")] = np.array(pts)[:, :2]
    return out
