"""The formation graph (networkx): who follows whom, and each follower's setpoint.

Where each robot starts is :mod:`snakeform.spawn`'s.

The graph is directed, with an edge from each predecessor to its follower. Node 0 is the leader
(robot_0). The default is a chain 0 -> 1 -> ... -> N; a scenario may give an ``edges`` list for a
tree, where several followers share one leader.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace

import networkx as nx

from snakeform.agents.params import FollowerParams, k_alpha_bound
from snakeform.errors import InputError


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

    @property
    def kind(self) -> str:
        """``chain`` when no robot has two followers, whatever the numbering; else ``tree``."""
        return "chain" if max(dict(self.graph.out_degree()).values()) <= 1 else "tree"

    def to_metadata(self) -> dict[str, str]:
        edges = sorted(self.graph.edges())
        return {
            "nodes": ",".join(str(n) for n in sorted(self.graph.nodes())),
            "edges": ";".join(f"{a}->{b}" for a, b in edges),
            "kind": self.kind,
        }

    @classmethod
    def from_metadata(cls, meta: Mapping[str, str], source: str) -> Formation:
        """The formation back from its :meth:`to_metadata` record (its ``edges``, which must not
        be empty). InputError, naming ``source``, for a malformed edge or an invalid graph."""
        edges = []
        for part in meta.get("edges", "").split(";"):
            try:
                a, b = (int(x) for x in part.split("->"))
            except ValueError:
                raise InputError(source, "metadata.formation.edges", f"bad edge {part!r}") from None
            edges.append((a, b))
        return from_edges(edges, f"{source}: metadata.formation")


def is_chain(f: Formation) -> bool:
    """Whether f is the chain numbered in order, 0 -> 1 -> ... -> N (what ``along_route``
    places). :attr:`Formation.kind` calls any formation in which no robot has two followers a
    chain, whatever its numbering."""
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
    negative = [x for x in nodes if x < 0]
    if negative:
        raise InputError(source, field, f"node ids must be 0..N: negative ids {negative}")
    if nodes != list(range(n)):
        present, top = set(nodes), max(nodes)
        # The first few only: an id of 10**12 must not build a list of all the missing ones.
        first = list(itertools.islice((i for i in range(top) if i not in present), 5))
        more = ", ..." if top + 1 - n > len(first) else ""
        missing = ", ".join(map(str, first)) + more
        raise InputError(
            source,
            field,
            f"node ids must be 0..{top} with none skipped: missing ids [{missing}]",
        )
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


@dataclass(frozen=True, slots=True)
class Setpoint:
    """A follower's desired distance rho_d (m) and bearing alpha_d (rad) to its predecessor."""

    rho_d: float
    alpha_d: float


def setpoints(formation: Formation, rho_d: float, spread: float) -> tuple[Setpoint | None, ...]:
    """The setpoint of each follower (None for the leader).

    A follower that is its predecessor's only follower keeps the scenario's (rho_d, 0), as in
    the paper. Siblings sharing a predecessor fan out: sibling i of m is given the bearing
    alpha_d = (i - (m - 1) / 2) * spread (rad), and rho_d / cos(alpha_d) so that they all stay
    level behind their predecessor, side by side.
    """
    out: list[Setpoint | None] = [None] * formation.size
    for k in range(1, formation.size):
        siblings = formation.followers_of(formation.predecessor[k])
        m = len(siblings)
        if m == 1:
            out[k] = Setpoint(rho_d, 0.0)
            continue
        alpha_d = (siblings.index(k) - (m - 1) / 2) * spread
        out[k] = Setpoint(rho_d / math.cos(alpha_d), alpha_d)
    return tuple(out)


# A sibling's k_alpha is lowered to this share of its design bound (10) when its offset
# bearing alpha_d makes the paper's k_alpha too large.
SIBLING_K_ALPHA_SHARE = 0.95


def follower_params(base: FollowerParams, sp: Setpoint) -> FollowerParams:
    """The controller parameters of a follower with setpoint ``sp``.

    A lone follower runs ``base`` unchanged. A sibling with alpha_d != 0 has its barrier (8)
    centred off-axis, so G_alpha grows and the bound (10) on k_alpha shrinks: k_alpha is then
    lowered to SIBLING_K_ALPHA_SHARE of the new bound, so that check_design still passes.
    """
    if sp.rho_d == base.rho_d and sp.alpha_d == base.alpha_d:
        return base
    p = replace(base, rho_d=sp.rho_d, alpha_d=sp.alpha_d)
    bound = k_alpha_bound(p)
    if p.k_alpha > bound:
        p = replace(p, k_alpha=SIBLING_K_ALPHA_SHARE * bound)
    return p
