"""Live-sniffing filters: which received frames the console prints.

A filter has three optional sets -- nodes, groups, properties. A frame passes when it passes
every set that is not empty (AND across kinds, OR within one): a node matches the frame's
sender or its directed destination, a group its group destination, a property the property
the frame carries (a packed position counts as ``P``, a packed torque as ``T``).
"""

from __future__ import annotations

from dataclasses import dataclass, replace


@dataclass(frozen=True, slots=True)
class FrameView:
    """What the filter needs to know about a frame (filled from the puck codec's decode)."""

    sender: int
    node: int | None
    group: int | None
    prop: str | None


@dataclass(frozen=True, slots=True)
class SniffFilter:
    """Whether sniffing is on, and the node/group/property sets (empty = any)."""

    on: bool = False
    nodes: frozenset[int] = frozenset()
    groups: frozenset[int] = frozenset()
    props: frozenset[str] = frozenset()

    def matches(self, view: FrameView) -> bool:
        if not self.on:
            return False
        if self.nodes and view.sender not in self.nodes and view.node not in self.nodes:
            return False
        if self.groups and view.group not in self.groups:
            return False
        return not self.props or view.prop in self.props

    def with_nodes(self, nodes: frozenset[int]) -> SniffFilter:
        return replace(self, on=True, nodes=self.nodes | nodes)

    def with_groups(self, groups: frozenset[int]) -> SniffFilter:
        return replace(self, on=True, groups=self.groups | groups)

    def with_props(self, props: frozenset[str]) -> SniffFilter:
        return replace(self, on=True, props=self.props | props)

    def describe(self) -> str:
        if not self.on:
            return "sniffing off"
        parts = []
        if self.nodes:
            parts.append("node " + " ".join(str(n) for n in sorted(self.nodes)))
        if self.groups:
            parts.append("group " + " ".join(str(g) for g in sorted(self.groups)))
        if self.props:
            parts.append("prop " + " ".join(sorted(self.props)))
        return "sniffing " + (", ".join(parts) if parts else "all frames")
