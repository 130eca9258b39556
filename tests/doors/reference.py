"""A deliberately naive reference of the doors planner, written from docs/domains/doors.md.

Recursive trees of plain Python objects, no caching, no NumPy beyond
``pacs.sensing.outcomes`` for the per-door outcomes (the gate world's, tested
there). Slow on purpose: it exists to be obviously right.

A robot that drives (``s.dynamics.accel`` finite, doors spec §2, model §6.3–6.4)
is charged each leg of length ``d`` as ``T(d)``, the rest-to-rest trapezoid,
written out here from model §6.3's formula; with ``accel = inf`` every
formula is the paper's, as it was (``(d + ℓ)/v``, ``π·ℓ/v``).
"""

from __future__ import annotations

import itertools
import math

from pacs.sensing import outcomes

OUT, PASS_ = "out", "pass"


def d(p, q):
    return math.hypot(q[0] - p[0], q[1] - p[1])


def trapezoid(dist, c, a):
    """Model §6.3: rest to rest over ``dist`` at most at speed ``c``, acceleration ``a``."""
    if dist <= 0:
        return 0.0
    if a == math.inf:
        return dist / c
    if c == math.inf or dist < c * c / a:
        return 2 * math.sqrt(dist / a)
    return dist / c + c / a


class Ref:
    def __init__(self, s, rho=None):
        self.s = s
        self.rho = rho  # None: optimistic ρ = 1 (and exhaustive, which never prunes)
        dyn = getattr(s, "dynamics", None)
        self.accel = math.inf if dyn is None else dyn.accel
        self.ideal = self.accel == math.inf
        self.points = self._points()

    # §2
    def leg(self, dist):
        """A leg's time: ``d/v`` for the paper's robot, the trapezoid for one that drives."""
        if self.ideal:
            return dist / self.s.max_speed
        return trapezoid(dist, self.s.max_speed, self.accel)

    def door(self, k, p):
        g = self.s.doors[k]
        if not self.ideal:
            return self.leg(d(p, g.position)) + self.leg(g.route_length)
        return (d(p, g.position) + g.route_length) / self.s.max_speed

    def fallback(self, p):
        if not self.ideal:
            return self.leg(d(p, self.s.fallback_entrance)) + self.leg(self.s.fallback_length)
        return (d(p, self.s.fallback_entrance) + self.s.fallback_length) / self.s.max_speed

    def share(self, pk, k):
        """A tour's share ``π_k·ℓ_k/v`` (paper, in that order) or ``π_k·T(ℓ_k)``."""
        ell = self.s.doors[k].route_length
        if self.ideal:
            return pk * ell / self.s.max_speed
        return pk * self.leg(ell)

    def err(self, k, p):
        r = d(p, self.s.doors[k].position)
        return self.s.error_coefficient * r * r

    # §3
    def safe(self, p, b):
        best = self.fallback(p)
        for k, x in enumerate(b):
            if x == PASS_ and self.door(k, p) < best:
                best = self.door(k, p)
        return best

    def norm(self, p, b):
        sp = self.safe(p, b)
        out = []
        for k, x in enumerate(b):
            if isinstance(x, tuple) and not (self.door(k, p) + self.s.observation_time < sp - 1e-9):
                out.append(OUT)
            else:
                out.append(x)
        return tuple(out)

    def pi(self, x):
        a, b = x
        return (b - self.s.robot_width) / (b - a)

    # §4
    def _points(self):
        s, h = self.s, self.s.grid_spacing
        pts = [s.start] + [g.position for g in s.doors]
        hull = _hull(pts)
        xs, ys = [p[0] for p in pts], [p[1] for p in pts]
        out = []
        for i in range(math.floor(min(xs) / h) - 2, math.ceil(max(xs) / h) + 3):
            for j in range(math.floor(min(ys) / h) - 2, math.ceil(max(ys) / h) + 3):
                q = (i * h, j * h)
                if _inside(hull, q) and all(d(q, g.position) > 1e-9 for g in s.doors):
                    out.append((float(q[0]), float(q[1]), -1))
        out += [(g.position[0], g.position[1], k) for k, g in enumerate(s.doors)]
        return sorted(out)

    def succ(self, x, b):
        u = [k for k, e in enumerate(b) if isinstance(e, tuple)]
        ex = sum(self.err(k, x) for k in u)
        res = []
        for px, py, k in self.points:
            z = (px, py)
            if z == x:
                continue
            if k >= 0:
                if k in u:
                    res.append(z)
            elif sum(self.err(j, z) for j in u) <= self.s.reobserve_ratio * ex + 1e-12:
                res.append(z)
        return res

    def per_door(self, x, e):
        o = outcomes_of(x, e, self.s)
        return o

    def joint(self, z, b):
        u = [k for k, e in enumerate(b) if isinstance(e, tuple)]
        lists = [
            self.per_door(b[k], 0.0 if (z == self.s.doors[k].position) else self.err(k, z))
            for k in u
        ]
        groups = []  # [key, prob, belief]
        for combo in itertools.product(*lists):
            p = combo[0][1]
            for c in combo[1:]:
                p = p * c[1]
            nb = list(b)
            for k, c in zip(u, combo, strict=False):
                nb[k] = c[2]
            nb = self.norm(z, tuple(nb))
            for g in groups:
                if g[2] == nb:
                    g[1] = g[1] + p
                    break
            else:
                groups.append([tuple(c[0] for c in combo), p, nb])
        return groups

    def tour(self, z, b):
        u = [k for k, e in enumerate(b) if isinstance(e, tuple)]
        best, bs = math.inf, None
        for n in range(1, len(u) + 1):
            for sig in itertools.permutations(u, n):
                c = self.tour_of(z, b, sig)
                if c < best - 1e-9:
                    best, bs = c, sig
        return best, bs

    def tour_of(self, z, b, sig):
        """§4's loop for the tour ``sig`` from ``z``."""
        c, r, p = 0.0, 1.0, z
        for k in sig:
            g = self.s.doors[k]
            pk = self.pi(b[k])
            c = c + r * (self.leg(d(p, g.position)) + self.s.observation_time + self.share(pk, k))
            r = r * (1 - pk)
            p = g.position
        return c + r * self.safe(p, b)

    def T(self, z, b):
        return min(self.safe(z, b), self.tour(z, b)[0])

    def LB(self, z, b):
        u = sorted(
            (k for k, e in enumerate(b) if isinstance(e, tuple)), key=lambda k: (self.door(k, z), k)
        )
        tot, r = 0.0, 1.0
        for k in u:
            pk = self.pi(b[k])
            tot += r * pk * self.door(k, z)
            r *= 1 - pk
        return tot + r * self.safe(z, b)

    # trees: an OR node is a dict
    def node(self, z, b):
        return {"z": z, "b": b, "open": True, "choice": None}

    def options(self, x, b):
        """[(cost, kind, data)] in option order, and the count."""
        opts = [(self.safe(x, b), "safe", None), (self.tour(x, b)[0], "tour", None)]
        count = 2
        for z in self.succ(x, b):
            outs = self.joint(z, b)
            count += 1 + len(outs)
            children = []
            c = self.leg(d(x, z)) + self.s.observation_time
            tot = 0.0
            for _key, p, nb in outs:
                if any(isinstance(e, tuple) for e in nb):
                    ch = self.node(z, nb)
                    children.append((p, ch))
                    tot += p * self.T(z, nb)
                else:
                    children.append((p, self.safe(z, nb)))
                    tot += p * self.safe(z, nb)
            opts.append((c + tot, "observe", (z, children)))
        return opts, count

    def cost(self, n):
        if isinstance(n, float):
            return n
        if n["open"]:
            return self.T(n["z"], n["b"])
        kind, val = n["choice"]
        if kind != "observe":
            return val
        _z, children, c0 = val
        if self.ideal:
            return c0 + sum(p * self.cost(ch) for p, ch in children)
        # spec §5 (exact ties) and §12: t_obs plus P·cost added one by one, in order
        for p, ch in children:
            c0 = c0 + p * self.cost(ch)
        return c0

    def opens(self, n, p, acc):
        if isinstance(n, float):
            return
        if n["open"]:
            acc.append((p, n))
            return
        kind, val = n["choice"]
        if kind == "observe":
            for q, ch in val[1]:
                self.opens(ch, p * q, acc)

    def expand(self, n):
        opts, count = self.options(n["z"], n["b"])
        best = 0
        for i in range(1, len(opts)):
            if opts[i][0] < opts[best][0] - 1e-9:
                best = i
        c, kind, data = opts[best]
        n["open"] = False
        if kind == "observe":
            z, children = data
            n["choice"] = (
                "observe",
                (z, children, self.leg(d(n["z"], z)) + self.s.observation_time),
            )
        else:
            n["choice"] = (kind, c)
        return count


class RefPlanner:
    def __init__(self, ref, x0, b, improvement):
        self.r, self.x0, self.imp = ref, x0, improvement
        self.b = ref.norm(x0, b)

    def generate(self):
        r, s = self.r, self.r.s
        opts, count = r.options(self.x0, self.b)
        self.cands = []
        # safe: first subgoal F or the door point, rest L/v (T(L) for a robot that drives)
        best, route = r.fallback(self.x0), -1
        for k, e in enumerate(self.b):
            if e == PASS_ and r.door(k, self.x0) < best:
                best, route = r.door(k, self.x0), k
        if route < 0:
            self.cands.append((s.fallback_entrance, r.leg(s.fallback_length), None))
        else:
            self.cands.append((s.doors[route].position, r.leg(s.doors[route].route_length), None))
        tcost, sig = r.tour(self.x0, self.b)
        g1 = s.doors[sig[0]].position
        if r.ideal:
            self.cands.append((g1, tcost - d(self.x0, g1) / s.max_speed, None))
        else:
            # spec §12: the tour formula of §4 started at G_σ1 (its first leg has length 0)
            self.cands.append((g1, r.tour_of(g1, self.b, sig), None))
        for _c, _kind, data in opts[2:]:
            z, children = data
            root = {
                "z": self.x0,
                "b": self.b,
                "open": False,
                "choice": ("observe", (z, children, s.observation_time)),
            }
            self.cands.append((z, None, root))
        self.active = list(range(len(self.cands)))
        return count

    def costs(self, x):
        out = []
        for i in self.active:
            y, rest, tree = self.cands[i]
            out.append(self.r.leg(d(x, y)) + (rest if tree is None else self.r.cost(tree)))
        return out

    def open_nodes(self, i):
        acc = []
        tree = self.cands[i][2]
        if tree is not None:
            self.r.opens(tree, 1.0, acc)
        return acc

    def iterate(self):
        total = 0
        nodes = [n for i in self.active for n in self.open_nodes(i)]
        for _, n in nodes:
            total += self.r.expand(n)
        return total

    def prune(self, x):
        if self.imp == "exhaustive":
            return
        c = self.costs(x)
        best = min(range(len(c)), key=lambda j: (c[j], j))
        keep = []
        for j, i in enumerate(self.active):
            gain = 0.0
            for p, n in self.open_nodes(i):
                rho = 1.0 if self.r.rho is None else self.r.rho(n["z"], n["b"])
                gain += p * rho * (self.r.T(n["z"], n["b"]) - self.r.LB(n["z"], n["b"]))
            if j == best or not c[j] - gain > c[best]:
                keep.append(i)
        self.active = keep

    def best(self, x):
        c = self.costs(x)
        j = min(range(len(c)), key=lambda j: (c[j], j))
        return c[j], self.cands[self.active[j]][0]


def inverse_trapezoid(t, c, a):
    """Model §6.4: ``a·t²/4`` for ``t ≤ 2·c/a``, ``c·(t − c/a)`` beyond, ``c·t`` at ``a = ∞``."""
    if a == math.inf:
        return c * t
    if t <= 2 * c / a:
        return a * t * t / 4
    return c * (t - c / a)


def pre_fss(ref, x, b, improvement):
    """Spec §12 (pre-FSS, model §6.1): ``(points, bounds, cap)`` from the words alone."""
    s = ref.s
    b = ref.norm(x, b)
    u = [k for k, e in enumerate(b) if isinstance(e, tuple)]

    def least(q):  # R(q): the least time to D from q by any route not ruled out
        best = ref.fallback(q)
        for k, e in enumerate(b):
            if e != OUT:
                best = min(best, ref.door(k, q))
        return best

    route = -1
    cs = ref.fallback(x)
    for k, e in enumerate(b):
        if e == PASS_ and ref.door(k, x) < cs:
            cs, route = ref.door(k, x), k
    safe = [(s.fallback_entrance if route < 0 else s.doors[route].position, cs)]
    doors = [
        (s.doors[k].position, ref.leg(d(x, s.doors[k].position)) + least(s.doors[k].position))
        for k in u
    ]
    obs = [(z, ref.leg(d(x, z)) + s.observation_time + least(z)) for z in ref.succ(x, b)]
    cap = math.inf
    if improvement != "exhaustive":
        ct = ref.tour(x, b)[0]
        if cs - ct > 1e-6:
            safe, cap = [], (cs - ct - 1e-6) / 2
        elif ct - cs > 1e-6:
            doors, cap = [], (ct - cs - 1e-6) / 2
        cap = inverse_trapezoid(cap, s.max_speed, ref.accel)
    entries = safe + doors + obs
    return [q for q, _ in entries], [c for _, c in entries], cap


def outcomes_of(x, e, s):
    """Per-door outcomes (code, P, entry) sorted by code, from pacs.sensing."""
    from pacs.sensing import Belief

    o = outcomes(Belief(*x), e, s.robot_width, s.granularity)
    res = [(-2, o.p_impassable, OUT), (-1, o.p_pass, PASS_)]
    for j, p, ab in zip(o.bins, o.p_bins, o.beliefs, strict=False):
        res.append((int(j), float(p), (float(ab[0]), float(ab[1]))))
    return res


def _cross(o, a, p):
    return (a[0] - o[0]) * (p[1] - o[1]) - (a[1] - o[1]) * (p[0] - o[0])


def _hull(pts):
    pts = sorted(set(pts))
    lower, upper = [], []
    for p in pts:
        while len(lower) >= 2 and _cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    for p in reversed(pts):
        while len(upper) >= 2 and _cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return lower[:-1] + upper[:-1]


def _inside(hull, q):
    if len(hull) == 2:  # §4: a degenerate hull (all on a line) is that segment
        (ax, ay), (bx, by) = hull
        t = ((q[0] - ax) * (bx - ax) + (q[1] - ay) * (by - ay)) / ((bx - ax) ** 2 + (by - ay) ** 2)
        t = min(1.0, max(0.0, t))
        return d(q, (ax + t * (bx - ax), ay + t * (by - ay))) <= 1e-9
    return all(_cross(hull[i], hull[(i + 1) % len(hull)], q) >= -1e-9 for i in range(len(hull)))


def learned_rho(ref, model):
    """ρ̂ of an open node from the spec's four features, written out plainly (§5)."""
    import numpy as np

    s = ref.s

    def rho(z, b):
        u = [k for k, e in enumerate(b) if isinstance(e, tuple)]
        widths = [(b[k][1] - b[k][0]) / s.doors[k].prior_range for k in u]
        miss = 1.0
        for k in u:
            miss *= 1 - ref.pi(b[k])
        errs = [ref.err(k, z) / (b[k][1] - b[k][0]) for k in u]
        near = min(d(z, s.doors[k].position) for k in u)
        base = min(d(s.start, g.position) for g in s.doors)
        f = [sum(widths) / len(u), 1 - miss, sum(errs) / len(u), near / base]
        return float(model.predict(np.array([f]))[0])

    return rho
