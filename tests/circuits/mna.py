"""Test oracle: modified nodal analysis of an element list at complex frequencies.

Independent of the closed-form stage formulas: the circuit's node equations
are built from the elements (R, C, op-amps as VCVS of gain ``gain``) and
solved numerically at each s.  Used to check every stage formula and the
wiring of whole designs (nodal analysis of the netlist, ideal op-amps).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping

import numpy as np


def mna_response(
    elements: Iterable[tuple[str, tuple[str, ...], float]],
    s: np.ndarray,
    sources: Mapping[str, float],
    probe: str,
    *,
    gain: float = 1e10,
) -> np.ndarray:
    """V(probe) for unit-phasor input voltages ``sources`` (node -> amplitude).

    ``elements`` are (kind, nodes, value): ``("R", (a, b), ohm)``, ``("C", (a, b), farad)``,
    ``("OPAMP", (inp, inn, out), 0)``; node ``"0"`` is ground.
    """
    els = list(elements)
    nodes = sorted(({n for _, ns, _ in els for n in ns} | set(sources) | {probe}) - {"0"})
    idx = {n: i for i, n in enumerate(nodes)}
    n_src = len(sources)
    n_op = sum(1 for k, _, _ in els if k == "OPAMP")
    size = len(nodes) + n_src + n_op
    out = np.empty(s.shape, dtype=complex)
    for j, sj in enumerate(np.ravel(s)):
        A = np.zeros((size, size), dtype=complex)
        b = np.zeros(size, dtype=complex)
        extra = len(nodes)

        for kind, ns, val in els:
            if kind not in ("R", "C"):
                continue
            y = 1.0 / val if kind == "R" else sj * val
            a, c = ns
            for x, z, sign in ((a, a, 1), (c, c, 1), (a, c, -1), (c, a, -1)):
                if x != "0" and z != "0":
                    A[idx[x], idx[z]] += sign * y
        for node, amp in sources.items():  # ideal voltage sources to ground
            A[idx[node], extra] += 1
            A[extra, idx[node]] += 1
            b[extra] = amp
            extra += 1
        for kind, ns, _ in els:  # VCVS: v(out) = gain (v(inp) - v(inn)), branch current into out
            if kind != "OPAMP":
                continue
            inp, inn, o = ns
            A[idx[o], extra] += 1
            A[extra, idx[o]] += 1
            for x, sign in ((inp, -gain), (inn, gain)):
                if x != "0":
                    A[extra, idx[x]] += sign
            extra += 1
        x = np.linalg.solve(A, b)
        out.flat[j] = x[idx[probe]]
    return out


def stage_elements(stage) -> list[tuple[str, tuple[str, ...], float]]:  # type: ignore[no-untyped-def]
    """The stage's elements with circuit (global) node names."""
    return [(e.kind, tuple(stage.global_node(n) for n in e.nodes), e.value) for e in stage.elements]


def design_elements(design) -> list[tuple[str, tuple[str, ...], float]]:  # type: ignore[no-untyped-def]
    """Every part of a design as (kind, nodes, value)."""
    return [(p.kind, p.nodes, p.value) for p in design.parts]
