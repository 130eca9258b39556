"""A deliberately naive, independent implementation of model §3–5 for cross-checks.

Plain Python loops over nodes, a recursive AND-OR tree of dicts and its own
predictive CDF (exact trapezoid integration of a piecewise-linear integrand).
It shares no code with ``pacs.gate.planner`` or ``pacs.sensing``; only the scenario
values are read from :class:`pacs.Scenario`.
"""

from __future__ import annotations

import itertools
import math

from pacs.gate.scenario import Scenario


def _cross(o, a, p):
    return (a[0] - o[0]) * (p[1] - o[1]) - (a[1] - o[1]) * (p[0] - o[0])


def _inside(a, b, c, p):
    c1, c2, c3 = _cross(a, b, p), _cross(b, c, p), _cross(c, a, p)
    return (c1 >= -1e-9 and c2 >= -1e-9 and c3 >= -1e-9) or (
        c1 <= 1e-9 and c2 <= 1e-9 and c3 <= 1e-9
    )


def ref_cdf(t, a, b, e):
    """P(M ≤ t) by exact trapezoid integration over the integrand's breakpoints."""

    def g(w):
        return min(1.0, max(0.0, (t - w + e) / (2 * e)))

    xs = sorted({a, b, *(x for x in (t - e, t + e) if a < x < b)})
    total = 0.0
    for x0, x1 in itertools.pairwise(xs):
        total += (g(x0) + g(x1)) / 2 * (x1 - x0)
    return total / (b - a)


class RefWorld:
    def __init__(self, s: Scenario):
        self.s = s
        self.S, self.G, self.E, self.D = s.start, s.gate, s.detour_entrance, s.destination
        self.v = s.robot.max_speed
        self.a = s.robot.accel  # inf: the paper's robot
        self.w = s.robot.width
        self.L = s.detour_length
        self.t_obs = s.sensor.observation_time
        self.k = s.sensor.error_coefficient
        h = s.planner.grid_spacing
        xs = [p[0] for p in (self.S, self.G, self.E)]
        ys = [p[1] for p in (self.S, self.G, self.E)]
        pts = []
        for i in range(math.floor(min(xs) / h) - 1, math.ceil(max(xs) / h) + 2):
            for j in range(math.floor(min(ys) / h) - 1, math.ceil(max(ys) / h) + 2):
                p = (i * h, j * h)
                if _inside(self.S, self.G, self.E, p):
                    pts.append(p)
        for extra in (self.G, self.E):
            if not any(math.dist(p, extra) <= 1e-9 for p in pts):
                pts.append(extra)
        self.points = sorted(pts)

    def T(self, d):
        """A leg of ``d`` cm, rest to rest: d/v, or the trapezoid (model §6.3)."""
        v, a = self.v, self.a
        if a == math.inf:
            return d / v
        if d <= v * v / a:  # the triangle (the two forms meet at d = v²/a)
            return 2 * math.sqrt(d / a)
        return d / v + v / a

    def gate(self, p):
        if self.a == math.inf:
            return (math.dist(p, self.G) + math.dist(self.G, self.D)) / self.v
        return self.T(math.dist(p, self.G)) + self.T(math.dist(self.G, self.D))

    def detour(self, p):
        if self.a == math.inf:
            return (math.dist(p, self.E) + self.L) / self.v
        return self.T(math.dist(p, self.E)) + self.T(self.L)

    def err(self, p):
        if math.dist(p, self.G) <= 1e-9:
            return 0.0
        return self.k * math.dist(p, self.G) ** 2

    def dline(self, p):
        return abs(_cross(self.G, self.E, p)) / math.dist(self.G, self.E)

    def successors(self, x):
        out = []
        for z in self.points:
            if math.dist(z, x) <= 1e-9:
                continue
            if math.dist(z, self.G) <= 1e-9:
                out.append(z)
                continue
            if self.dline(x) <= 1e-9:
                continue
            if (
                _inside(x, self.G, self.E, z)
                and self.dline(z) < self.dline(x) - 1e-9
                and self.err(z) <= self.s.planner.reobserve_ratio * self.err(x) + 1e-12
            ):
                out.append(z)
        return out

    def p_pass(self, a, b):
        return (b - self.w) / (b - a)

    def outcomes(self, z, a, b):
        """[(kind, prob, belief or None, bin)] for observing at z."""
        e = self.err(z)
        if e == 0:
            pp = self.p_pass(a, b)
            return [("impassable", 1 - pp, None, None), ("pass", pp, None, None)]
        n = max(1, math.ceil(2 * e / self.s.planner.granularity - 1e-9))
        width = 2 * e / n
        lo0 = self.w - e
        out = [
            ("impassable", ref_cdf(self.w - e, a, b, e), None, None),
            ("pass", 1 - ref_cdf(self.w + e, a, b, e), None, None),
        ]
        for j in range(n):
            lo = lo0 + j * width
            hi = lo0 + (j + 1) * width if j < n - 1 else self.w + e
            p = ref_cdf(hi, a, b, e) - ref_cdf(lo, a, b, e)
            if p > 1e-12:
                m = (lo + hi) / 2
                out.append(("bin", p, (max(a, m - e), min(b, m + e)), j))
        return out

    def tentative(self, z, a, b):
        pp = self.p_pass(a, b)
        if self.a == math.inf:
            return (
                math.dist(z, self.G) / self.v
                + self.t_obs
                + pp * math.dist(self.G, self.D) / self.v
                + (1 - pp) * (math.dist(self.G, self.E) + self.L) / self.v
            )
        return (
            self.T(math.dist(z, self.G))
            + self.t_obs
            + pp * self.T(math.dist(self.G, self.D))
            + (1 - pp) * (self.T(math.dist(self.G, self.E)) + self.T(self.L))
        )

    def lower_bound(self, z, a, b):
        pp = self.p_pass(a, b)
        return pp * self.gate(z) + (1 - pp) * self.detour(z)


class RefPlanner:
    """Candidates as trees of dicts; every evaluation recursive."""

    def __init__(self, world: RefWorld, root, belief, improvement="exhaustive"):
        self.w = world
        self.root = root
        self.belief = belief
        self.improvement = improvement
        self.cands = []
        self.nodes = 0

    def _observe_option(self, x, z, a, b):
        kids = []
        fixed = self.w.T(math.dist(x, z)) + self.w.t_obs
        count = 1
        for kind, p, bel, j in self.w.outcomes(z, a, b):
            count += 1
            if kind == "impassable":
                fixed += p * self.w.detour(z)
            elif kind == "pass":
                fixed += p * self.w.gate(z)
            else:
                kids.append({"z": z, "a": bel[0], "b": bel[1], "p": p, "bin": j, "plan": None})
        return {"z": z, "fixed": fixed, "kids": kids}, count

    def value(self, node):
        if node["plan"] is None:
            return self.w.tentative(node["z"], node["a"], node["b"])
        return self.option_value(node["plan"])

    def option_value(self, opt):
        if opt == "detour":
            raise AssertionError
        if opt.get("detour"):
            return opt["cost"]
        return opt["fixed"] + sum(k["p"] * self.value(k) for k in opt["kids"])

    def generate(self):
        x, (a, b) = self.root, self.belief
        self.cands = [{"subgoal": self.w.E, "detour": True}]
        count = 1
        for z in self.w.successors(x):
            opt, c = self._observe_option(x, z, a, b)
            count += c
            self.cands.append({"subgoal": z, "detour": False, "opt": opt})
        for c in self.cands:
            c["active"] = True
        self.nodes += count
        return count

    def _open(self, cand):
        if cand["detour"]:
            return []
        out = []

        def walk(opt, prob):
            for k in opt["kids"]:
                if k["plan"] is None:
                    out.append((k, prob * k["p"]))
                elif not k["plan"].get("detour"):
                    walk(k["plan"], prob * k["p"])

        walk(cand["opt"], 1.0)
        return out

    def cost(self, cand, x):
        if cand["detour"]:
            return self.w.detour(x)
        leg = self.w.T(math.dist(x, cand["subgoal"]))
        opt = cand["opt"]
        return leg - self.w.T(math.dist(self.root, cand["subgoal"])) + self.option_value(opt)

    def expand(self, node):
        z, a, b = node["z"], node["a"], node["b"]
        best = {"detour": True, "cost": self.w.detour(z)}
        best_cost = best["cost"]
        count = 1
        for y in self.w.successors(z):
            opt, c = self._observe_option(z, y, a, b)
            count += c
            v = self.option_value(opt)
            if v < best_cost - 1e-9:
                best, best_cost = opt, v
        node["plan"] = best
        return count

    def iterate(self):
        todo = [n for c in self.cands if c["active"] for n, _ in self._open(c)]
        count = sum(self.expand(n) for n in todo)
        self.nodes += count
        return count

    def delta(self, cand):
        if self.improvement == "exhaustive":
            return 0.0
        return sum(
            p
            * (
                self.w.tentative(n["z"], n["a"], n["b"])
                - self.w.lower_bound(n["z"], n["a"], n["b"])
            )
            for n, p in self._open(cand)
        )

    def best(self, x):
        act = [c for c in self.cands if c["active"]]
        return min(act, key=lambda c: self.cost(c, x))

    def prune(self, x):
        if self.improvement == "exhaustive":
            return
        best = self.best(x)
        cb = self.cost(best, x)
        for c in self.cands:
            if c["active"] and c is not best and self.cost(c, x) - self.delta(c) > cb:
                c["active"] = False

    def min_next_nodes(self) -> int:
        return 0  # no bound: the scheduler always asks for the exact count

    def next_nodes(self):
        total = 0
        for c in self.cands:
            if not c["active"]:
                continue
            for n, _ in self._open(c):
                total += 1
                for y in self.w.successors(n["z"]):
                    total += 1 + len(self.w.outcomes(y, n["a"], n["b"]))
        return total
