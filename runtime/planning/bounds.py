"""Admissible lower bounds on the time a label of the native planner still needs.

A label's remaining plan is a walk from its (waypoint, heading, next target) state to the mission's end, made of
moves (turn then drive, each in one configuration), reconfigurations and charging. Write ``u = q - floor`` for
the charge it may still spend freely and ``s`` for its charging slack (what it may still charge, retroactively,
at the last station it passed). Two facts give every bound here:

- *Energy has a price of at most 1 / r.* Energy ``E`` beyond ``u`` is charged at ``1 / r`` s per mWh, so for
  any ``lam`` in ``[0, 1/r]`` the remaining time is at least ``time + lam * (E - u)``. A walk that never
  arrives at a station can only charge its slack, so it also needs ``E <= u + s``; any ``nu >= 0`` then gives
  ``time + nu * E - nu * u - max(0, nu - 1/r) * s``. Splitting walks into those that arrive at a station and
  those that do not is what makes the bound see detours to stations.
- *Each move is in one configuration.* Relaxing "the configuration in use" to "any configuration, move by
  move, for free" turns ``min over walks of (time + lam * E)`` into a shortest path over (waypoint, heading,
  next target) with edge cost ``min_c (turn + d / v_c) * (1 + lam * P_c)``. Staying in one configuration ``c``
  makes time ``g(1 / v_c)`` and energy ``P_c * g(1 / v_c)`` with ``g(w) = min over walks of turns + w * d``,
  a concave function of ``w``, tabulated on a grid and bounded between grid points by its chords.

A label in configuration ``c`` with ``k`` reconfigurations left needs at least ``stay(c)`` when it never
reconfigures, and at least ``reconf_time * (1 + lam * P_min) + mix`` when it does; the bound is the smaller.
Every table is a vectorised Bellman-Ford over the (waypoint, heading, next target) states, computed once per
problem.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from arcus.runtime.planning.problem import PlanningProblem
from arcus.runtime.planning.tables import Tables

__all__ = ["Bounds"]

Array = npt.NDArray[np.float64]

#: Energy prices tried for walks that may arrive at a station, as fractions of 1 / charge_rate.
_PRICES = (0.0, 0.25, 0.5, 0.7, 0.85, 0.95, 1.0)
#: Extra prices for walks that never arrive at a station (the charge they hold must suffice).
_STEEP = (1.5, 3.0, 10.0, 100.0)
#: Indices of the prices a configuration's own tables use (1/r first, then steep ones for the no-station walks).
_OWN = [len(_PRICES) - 1, len(_PRICES) + 1, len(_PRICES) + 3]
#: Points of the inverse-speed grid on which g(w) is tabulated.
_GRID = 9


class Bounds:
    """Lower bounds on the remaining time of a label, per (waypoint, heading, next target) state."""

    def __init__(self, problem: PlanningProblem, tables: Tables) -> None:
        self.r = problem.charge_rate
        self.t_r = problem.reconf_time
        self.can_charge = bool(problem.map.stations)
        configs = problem.configs
        self.inv_v = np.array([1.0 / c.speed for c in configs])
        self.drain = np.array([c.drain for c in configs])
        self.inv_v_list: list[float] = self.inv_v.tolist()
        self.drain_list: list[float] = self.drain.tolist()
        n_targets = len(tables.targets)
        self.n_targets = n_targets
        states = [(n, h, i) for n in range(len(tables.nodes)) for h in tables.arrive[n] for i in range(n_targets + 1)]
        self.index = {s: k for k, s in enumerate(states)}
        # Transitions (state -> next state); each is one of a few distinct moves (turn seconds, length).
        src: list[int] = []
        dst: list[int] = []
        pair: list[int] = []
        pairs: dict[tuple[float, float], int] = {}
        for a, h, i in states:
            if i == n_targets:
                continue
            for b, d, g in tables.out[a]:
                src.append(self.index[(a, h, i)])
                dst.append(self.index[(b, g, tables.advance(i, b))])
                pair.append(pairs.setdefault((tables.turn[h][g], d), len(pairs)))
        self._src = np.array(src, dtype=np.intp)
        self._dst = np.array(dst, dtype=np.intp)
        self._pair = np.array(pair, dtype=np.intp)
        # Transitions are grouped by source state (ascending): where each group starts, and its state.
        src_arr = self._src
        self._starts = np.flatnonzero(np.r_[True, src_arr[1:] != src_arr[:-1]]) if src else np.zeros(0, np.intp)
        self._heads = src_arr[self._starts]
        self._goal = np.array([i == n_targets for _, _, i in states])
        self._to_station = np.array([tables.station[states[d][0]] for d in dst], dtype=bool)
        turn_arr = np.array([k[0] for k in pairs], dtype=np.float64)
        len_arr = np.array([k[1] for k in pairs], dtype=np.float64)
        self.quantum = problem.quantum

        # Mixed configurations: per-move cost min_c (turn + d / v_c) + nu * energy_c at each price nu.
        prices = _PRICES + _STEEP
        self.nu = np.array(prices) / self.r
        self.n_cheap = len(_PRICES)  # the first n_cheap prices are <= 1 / r
        self._move_s = turn_arr[:, None] + len_arr[:, None] * self.inv_v[None, :]  # (moves, configs)
        move_e = self._energy(self._move_s * self.drain[None, :])
        mix_cost = np.empty((len(pairs), len(prices)))
        for j, nu in enumerate(self.nu):
            mix_cost[:, j] = (self._move_s + nu * move_e).min(axis=1)
        mix_ns, mix_st = self._walks(mix_cost)
        reconf = self.t_r + self.nu * float(self._energy(self.drain * self.t_r).min())
        self.mix_ns: list[list[float]] = (mix_ns + reconf[None, :]).tolist()
        self.mix_st: list[list[float]] = (mix_st[:, : self.n_cheap] + reconf[None, : self.n_cheap]).tolist()
        self.nu_list: list[float] = self.nu.tolist()
        self.excess = np.maximum(self.nu - 1.0 / self.r, 0.0)
        self.excess_list: list[float] = self.excess.tolist()
        self.mix_ns_np = np.array(self.mix_ns)
        self.mix_st_np = np.array(self.mix_st)
        self.own_nu: list[float] = self.nu[_OWN].tolist()
        self.own_excess: list[float] = self.excess[_OWN].tolist()
        #: Per configuration (on a battery grid only): its own walk tables, computed when first asked for.
        self._own: dict[int, tuple[list[list[float]], list[list[float]]]] = {}

        # One configuration: g(w) = min over walks of turns + w * length, on a grid of w.
        lo, hi = float(self.inv_v.min()), float(self.inv_v.max())
        grid = np.linspace(lo, hi, _GRID) if hi > lo else np.array([lo])
        g_cost = turn_arr[:, None] + len_arr[:, None] * grid[None, :]
        g_ns, g_st = self._walks(g_cost)
        self.g_ns = g_ns
        self.g_st = g_st
        self.g_ns_list: list[list[float]] = g_ns.tolist()
        self.g_st_list: list[list[float]] = g_st.tolist()
        # Which grid cell each configuration's inverse speed falls in, and where in it.
        cell = np.clip(np.searchsorted(grid, self.inv_v, side="right") - 1, 0, max(len(grid) - 2, 0))
        self.cell = cell
        width = grid[cell + 1] - grid[cell] if len(grid) > 1 else np.ones(1)
        frac = (self.inv_v - grid[cell]) / width if len(grid) > 1 else np.zeros_like(self.inv_v)
        self.frac = np.clip(frac, 0.0, 1.0)
        self.cell_list: list[int] = cell.tolist()
        self.frac_list: list[float] = self.frac.tolist()

    def _energy(self, mwh: Array) -> Array:
        """Energies as the battery counts them: rounded up to the quantum when there is one."""
        if self.quantum <= 0:
            return mwh
        rounded: Array = np.ceil(mwh / self.quantum - 1e-9) * self.quantum
        return rounded

    def _own_tables(self, cfg: int) -> tuple[list[list[float]], list[list[float]]]:
        """Walk tables of one configuration on the battery grid: min over walks of time + nu * energy."""
        tables = self._own.get(cfg)
        if tables is None:
            move_s = self._move_s[:, cfg]
            move_e = self._energy(move_s * self.drain_list[cfg])
            cost = move_s[:, None] + move_e[:, None] * self.nu[None, _OWN]
            ns, st = self._walks(cost)
            tables = (ns.tolist(), st[:, :1].tolist())
            self._own[cfg] = tables
        return tables

    def _walks(self, cost: Array) -> tuple[Array, Array]:
        """Least cost to finish from each state over walks that never / at least once arrive at a station.

        ``cost`` is (distinct moves, columns); each column is solved independently. Unreachable is ``inf``.
        """
        cost = cost[self._pair]
        n_states = len(self._goal)
        cols = cost.shape[1]
        ns = np.full((n_states, cols), math.inf)
        st = np.full((n_states, cols), math.inf)
        ns[self._goal] = 0.0
        dst, starts, heads = self._dst, self._starts, self._heads
        to_station = self._to_station[:, None]
        for _ in range(n_states + 1):
            ns_dst, st_dst = ns[dst], st[dst]
            cand_ns = np.where(to_station, math.inf, cost + ns_dst)
            cand_st = cost + np.where(to_station, np.minimum(ns_dst, st_dst), st_dst)
            new_ns = np.minimum(ns[heads], np.minimum.reduceat(cand_ns, starts, axis=0))
            new_st = np.minimum(st[heads], np.minimum.reduceat(cand_st, starts, axis=0))
            if np.array_equal(new_ns, ns[heads]) and np.array_equal(new_st, st[heads]):
                break
            ns[heads], st[heads] = new_ns, new_st
        if not self.can_charge:
            st[:] = math.inf
        return ns, st

    def _g(self, table: list[list[float]], state: int, cfg: int) -> float:
        """Lower bound on min over walks of turns + length / v_cfg (the chord of the concave g)."""
        row = table[state]
        j = self.cell_list[cfg]
        if len(row) == 1:
            return row[0]
        a, b = row[j], row[j + 1]
        if math.isinf(a) or math.isinf(b):
            return math.inf
        f = self.frac_list[cfg]
        return a + (b - a) * f

    def stay(self, state: int, cfg: int, u: float, s: float) -> float:
        """Bound for finishing in configuration ``cfg`` without reconfiguring, ``u`` mWh free, slack ``s``.

        On a battery grid, each move's energy is rounded up: the configuration's own walk tables see that.
        """
        p = self.drain_list[cfg]
        ns = st = math.inf
        g = self._g(self.g_ns_list, state, cfg)
        if g * p <= u + s + 1e-9 * (1.0 + abs(u + s)):
            ns = g + max(0.0, g * p - u) / self.r
        if self.can_charge:
            g = self._g(self.g_st_list, state, cfg)
            st = g + max(0.0, g * p - u) / self.r
        if self.quantum > 0:
            own_ns, own_st = self._own_tables(cfg)
            nu, excess = self.own_nu, self.own_excess
            if not math.isinf(ns):
                row = own_ns[state]
                ns = max(ns, *(row[j] - nu[j] * u - excess[j] * s for j in range(len(row))))
            if not math.isinf(st):
                st = max(st, own_st[state][0] - nu[0] * u)
        return min(ns, st)

    def _lagrange(self, row: list[float], u: float, s: float) -> float:
        """max over prices nu of ``row[nu] - nu * u - max(0, nu - 1/r) * s``."""
        nu, excess = self.nu_list, self.excess_list
        return max(row[j] - nu[j] * u - excess[j] * s for j in range(len(row)))

    def mix(self, state: int, u: float, s: float) -> float:
        """Bound for finishing after at least one reconfiguration, ``u`` mWh free, slack ``s``."""
        best = self._lagrange(self.mix_ns[state], u, s)
        if self.can_charge:
            best = min(best, self._lagrange(self.mix_st[state], u, 0.0))
        return best

    def bound(self, state: int, cfg: int, k: int, u: float, s: float) -> float:
        """Bound for a label in ``cfg`` with ``k`` reconfigurations left (turning included)."""
        one = self.stay(state, cfg, u, s)
        if k <= 0:
            return one
        return min(one, self.mix(state, u, s))

    def bound_all(self, state: int, k: int, u: Array, s: Array) -> Array:
        """Vectorised :meth:`bound` over every configuration, each with its own ``u`` and ``s``.

        On a battery grid this is the rougher bound (without each configuration's own tables); the planner
        tightens it with :meth:`bound` when the label comes up.
        """
        p = self.drain
        r = self.r
        frac, cell = self.frac, self.cell
        one = np.full(len(p), math.inf)
        for table, needs_fit in ((self.g_ns, True), (self.g_st, False)):
            if not needs_fit and not self.can_charge:
                continue
            row = table[state]
            if len(row) == 1:
                g = np.full(len(p), row[0])
            else:
                a, b = row[cell], row[cell + 1]
                with np.errstate(invalid="ignore"):
                    g = np.where(np.isinf(a) | np.isinf(b), math.inf, a + (b - a) * frac)
            with np.errstate(invalid="ignore"):
                value = g + np.maximum(0.0, g * p - u) / r
                if needs_fit:
                    value = np.where(g * p <= u + s + 1e-9 * (1.0 + np.abs(u + s)), value, math.inf)
            one = np.minimum(one, np.nan_to_num(value, nan=math.inf))
        if k <= 0:
            return one
        rows = self.mix_ns_np[state][:, None]
        ns: Array = (rows - self.nu[:, None] * u[None, :] - self.excess[:, None] * s[None, :]).max(axis=0)
        mixed: Array = ns
        if self.can_charge:
            st: Array = (self.mix_st_np[state][:, None] - self.nu[: self.n_cheap, None] * u[None, :]).max(axis=0)
            mixed = np.minimum(ns, st)
        result: Array = np.minimum(one, mixed)
        return result
