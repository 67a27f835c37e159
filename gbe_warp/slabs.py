"""The slab decomposition of a distributed solve: which axis-0 layers each rank owns, the window
of layers it holds (its slab and a halo each side), and the halo transfers between ranks.

Axis 0 is split because its layers are contiguous in the row-major node order: a slab, a window
and every halo piece are one contiguous run of nodes. A rank computes V at the nodes of its slab
and holds V on its window; the halo is as wide as the step reads (kernels/halo.py, exact), so a
rank's step reads only its window. A periodic axis 0 wraps its windows round the axis; a halo
wider than a neighbour's slab is taken from every rank that owns a piece of it; a window that
would cover the whole axis holds it unwrapped."""

from __future__ import annotations

from dataclasses import dataclass

from .errors import ProblemError
from .grid import Grid


@dataclass(frozen=True)
class Window:
    """Axis-0 layers [`start`, `start` + `layers`) of the grid (mod the axis when periodic), each
    of `layer_nodes` nodes; the rank owns `owned` of them from local layer `owned_start`."""

    start: int
    layers: int
    owned_start: int
    owned: int
    layer_nodes: int

    @property
    def nodes(self) -> int:
        return self.layers * self.layer_nodes

    @property
    def offset(self) -> int:
        """The grid index of the window's node 0 (negative when a periodic window wraps)."""
        return self.start * self.layer_nodes

    @property
    def owned_nodes(self) -> tuple[int, int]:
        """(first, count) of the owned nodes in the window's node order."""
        return self.owned_start * self.layer_nodes, self.owned * self.layer_nodes

    def local_layer(self, layer: int, points: int) -> int:
        """Where grid layer `layer` is in the window (as kernels/interpolation.window_layer maps it)."""
        local = layer - self.start
        return local % points if local < 0 or local >= points else local


@dataclass(frozen=True)
class Transfer:
    """`layers` consecutive layers sent from rank `source` (from its local layer `source_layer`)
    to rank `dest` (into its local layer `dest_layer`)."""

    source: int
    dest: int
    source_layer: int
    dest_layer: int
    layers: int


def slab_layers(points: int, ranks: int) -> list[tuple[int, int]]:
    """[begin, end) of the axis-0 layers each rank owns: as even as the layers allow (sizes differ
    by at most one, the larger slabs first)."""
    if ranks > points:
        raise ProblemError("states.points", f"{ranks} ranks for {points} layers of axis 0: each rank needs at "
                                            "least one layer (use fewer ranks or more points on axis 0)")
    base, extra = divmod(points, ranks)
    bounds, begin = [], 0
    for r in range(ranks):
        end = begin + base + (1 if r < extra else 0)
        bounds.append((begin, end))
        begin = end
    return bounds


def window_of(grid: Grid, begin: int, end: int, behind: int, ahead: int) -> Window:
    """The window of the slab [begin, end) with `behind` and `ahead` layers of halo."""
    points, periodic = grid.points[0], grid.periodic[0]
    layer_nodes = grid.size // points
    if periodic:
        if (end - begin) + behind + ahead >= points:  # the halo covers the axis: hold it all, unwrapped
            return Window(0, points, begin, end - begin, layer_nodes)
        return Window(begin - behind, (end - begin) + behind + ahead, behind, end - begin, layer_nodes)
    start, stop = max(0, begin - behind), min(points, end + ahead)
    return Window(start, stop - start, begin - start, end - begin, layer_nodes)


def transfers(grid: Grid, slabs: list[tuple[int, int]], windows: list[Window]) -> list[Transfer]:
    """Every halo transfer after a step: each window layer a rank does not own comes from its
    owner, in runs of consecutive layers (the same list on every rank)."""
    points = grid.points[0]
    owner = [0] * points
    for r, (begin, end) in enumerate(slabs):
        for layer in range(begin, end):
            owner[layer] = r
    out: list[Transfer] = []
    for dest, window in enumerate(windows):
        for local in range(window.layers):
            if window.owned_start <= local < window.owned_start + window.owned:
                continue
            layer = (window.start + local) % points
            source = owner[layer]
            source_layer = windows[source].local_layer(layer, points)
            last = out[-1] if out else None
            if (last is not None and last.dest == dest and last.source == source
                    and last.dest_layer + last.layers == local and last.source_layer + last.layers == source_layer):
                out[-1] = Transfer(source, dest, last.source_layer, last.dest_layer, last.layers + 1)
            else:
                out.append(Transfer(source, dest, source_layer, local, 1))
    return out


def step_transfers(grid: Grid, slabs: list[tuple[int, int]], windows: list[Window], moves: list[Transfer],
                   reaches: list[tuple[int, int]]) -> list[Transfer]:
    """The part of `moves` (the transfers that fill every window) one step needs, when rank d's
    step reads only `reaches[d]` = (behind, ahead) layers beyond its slab — fewer than its window
    holds when f varies with t (the window is as wide as the widest step)."""
    points, periodic = grid.points[0], grid.periodic[0]
    needed = []
    for (begin, end), window, (behind, ahead) in zip(slabs, windows, reaches):
        layers = range(begin - behind, end + ahead)
        layers = [layer % points for layer in layers] if periodic else [k for k in layers if 0 <= k < points]
        needed.append({window.local_layer(layer, points) for layer in layers})
    out: list[Transfer] = []
    for move in moves:
        run = None
        for i in range(move.layers + 1):
            if i < move.layers and move.dest_layer + i in needed[move.dest]:
                run = (i, 1) if run is None else (run[0], run[1] + 1)
            elif run is not None:
                first, count = run
                out.append(Transfer(move.source, move.dest, move.source_layer + first, move.dest_layer + first, count))
                run = None
    return out
