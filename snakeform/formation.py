"""The formation graph (networkx): who follows whom, and where each robot starts.

The graph is directed, with an edge from each predecessor to its follower. Node 0 is the leader
(robot_0). The default is a chain 0 -> 1 -> ... -> N; a scenario may give an ``edges`` list for a
tree, where several followers share one leader.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import networkx as nx

from snakeform.errors import InputError
from snakeform.types import Pose2D, wrap_angle


@dataclass(frozen=True, slots=True)
class Formation:
    """A validated formation: ``predecessor[k]`` is robot k's leader (None for robot_0);
    ``order`` lists the robots root first, each after its predecessor (a topological order)."""

    graph: nx.DiGraph
    predecessor: tuple[int | None, ...]
    order: tuple[int, ...]

    @property
    def size(self) -> int:
        return len(self.predecessor)

    def followers_of(self, k: int) -> tuple[int, ...]:
        return tuple(sorted(self.graph.successors(k)))

    def depth(self, k: int) -> int:
        """Number of edges from the leader to robot k."""
        d = 0
        while self.predecessor[k] is not None:
            k = self.predecessor[k]
            d += 1
        return d

    def to_metadata(self) -> dict[str, str]:
        edges = sorted(self.graph.edges())
        return {
            "nodes": ",".join(str(n) for n in sorted(self.graph.nodes())),
            "edges": ";".join(f"{a}->{b}" for a, b in edges),
            "kind": "chain" if is_chain(self) else "tree",
        }


def is_chain(f: Formation) -> bool:
    return all(f.predecessor[k] == k - 1 for k in range(1, f.size))


def chain(followers: int) -> Formation:
    """A snake: robot_0 -> robot_1 -> ... -> robot_N."""
    return from_edges([(k, k + 1) for k in range(followers)], "<chain>", "formation.followers")


def from_edges(edges: Sequence[Sequence[int]], source: str, field: str = "formation.edges"):
    """Validate an edge list (predecessor, follower) and build the formation.

    There must be exactly one root (node 0, the leader), every follower has exactly one
    predecessor, the graph is acyclic and connected, and the nodes are 0..N. Anything else is an
    InputError naming the offending nodes or edges.
    """
    g = nx.DiGraph()
    g.add_node(0)
    for i, e in enumerate(edges):
        if len(e) != 2 or not all(isinstance(n, int) and not isinstance(n, bool) for n in e):
            raise InputError(
                source, f"{field}[{i}]", f"must be [predecessor, follower] ids, got {e!r}"
            )
        a, b = e
        if a == b:
            raise InputError(source, f"{field}[{i}]", f"self-loop {a}->{b}")
        if g.has_edge(a, b):
            raise InputError(source, f"{field}[{i}]", f"duplicate edge {a}->{b}")
        g.add_edge(a, b)
    n = g.number_of_nodes()
    nodes = sorted(g.nodes())
    if any(x < 0 for x in nodes) or nodes != list(range(n)):
        missing = sorted(set(range(max(max(nodes) + 1, n))) - set(nodes))
        bad = [x for x in nodes if x < 0]
        detail = f"missing ids {missing}" if missing else f"negative ids {bad}"
        raise InputError(source, field, f"node ids must be 0..{n - 1} with none skipped: {detail}")
    if not nx.is_directed_acyclic_graph(g):
        cycle = nx.find_cycle(g)
        raise InputError(
            source, field, "contains a cycle: " + ", ".join(f"{a}->{b}" for a, b, *_ in cycle)
        )
    multi = {b: sorted(g.predecessors(b)) for b in g.nodes() if g.in_degree(b) > 1}
    if multi:
        desc = "; ".join(f"robot {b} has predecessors {p}" for b, p in sorted(multi.items()))
        raise InputError(source, field, f"every follower needs exactly one predecessor: {desc}")
    roots = sorted(x for x in g.nodes() if g.in_degree(x) == 0)
    if roots != [0]:
        others = [r for r in roots if r != 0]
        if 0 not in roots:
            raise InputError(source, field, "robot 0 is the leader and cannot follow anyone")
        raise InputError(
            source,
            field,
            f"exactly one root (robot 0) is allowed; also without a predecessor: {others}",
        )
    if not nx.is_weakly_connected(g):  # pragma: no cover - implied by the checks above
        raise InputError(source, field, "the formation graph is not connected")
    pred: list[int | None] = [None] * n
    for a, b in g.edges():
        pred[b] = a
    order = tuple(nx.topological_sort(g))
    return Formation(g, tuple(pred), order)


def spawn_poses(
    formation: Formation,
    leader: Pose2D,
    rho_d: float,
    is_free: Callable[[float, float], bool],
    robot_radius: float,
    source: str = "<scenario>",
    sibling_spread: float = math.radians(32.0),
) -> tuple[Pose2D, ...]:
    """Place each follower at distance rho_d (m) from its predecessor, facing it.

    A follower goes straight behind its predecessor when that spot is free; otherwise the
    direction swings in 10 degree steps, alternately left and right, up to 90 degrees, so that a
    chain can curl around clutter. Siblings sharing a predecessor start ``sibling_spread`` (rad)
    apart around the behind direction. Each follower faces its predecessor, so rho = rho_d and
    alpha = 0 at t = 0 and the constraints (4) hold. Every pose is checked with ``is_free`` (a
    disc of ``robot_radius`` clear of obstacles and inside the floor) and against the robots
    already placed; when no direction works the error says where there is no room.
    """
    poses: dict[int, Pose2D] = {0: leader}
    swings = [0.0] + [s * math.radians(d) for d in range(10, 91, 10) for s in (1, -1)]
    for k in formation.order[1:]:
        p = formation.predecessor[k]
        siblings = formation.followers_of(p)
        m = len(siblings)
        offset = (siblings.index(k) - (m - 1) / 2) * sibling_spread
        pp = poses[p]
        chosen = None
        for swing in swings:
            direction = pp.theta + math.pi + offset + swing
            x = pp.x + rho_d * math.cos(direction)
            y = pp.y + rho_d * math.sin(direction)
            if not is_free(x, y):
                continue
            if any(math.hypot(q.x - x, q.y - y) < 2 * robot_radius for q in poses.values()):
                continue
            chosen = Pose2D(x, y, wrap_angle(direction - math.pi))
            break
        if chosen is None:
            raise InputError(
                source,
                "formation",
                f"no room to spawn robot_{k} at {rho_d} m from robot_{p} "
                f"({pp.x:.2f}, {pp.y:.2f}): every direction within 90 degrees of straight "
                "behind is blocked by an obstacle, the floor's edge or another robot; "
                "move leader.start or use fewer followers",
            )
        poses[k] = chosen
    return tuple(poses[k] for k in range(formation.size))
