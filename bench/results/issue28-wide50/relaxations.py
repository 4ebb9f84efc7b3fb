"""Two ways to tighten the route bound, tried at the root only (no search), in a float copy of its
dynamic programme; neither is used by the scheduler (docs/model.md, "Wide pools of 50").

    python relaxations.py pairs NAME:UPPER...    # penalties on precedences and cool-downs
    python relaxations.py cycles NAME:UPPER...   # 3-cycles (x, a, b, x) left out too

``pairs``: the relaxation ignores a dependency's order and its cool-down; both are linear in the
end times (``e_j - e_i >= b_j``, ``b_j`` the least ``j`` adds to a chain; ``e_j - e_i <= c_j``), so
each gets a Lagrangian multiplier: a visit of a subtask at ``t`` then costs ``w_i t`` more
(``w_i`` the sum of its pairs' multipliers, signed), plus a constant; the multipliers, scaled by
``H`` (the horizon times a factor), take deflected subgradient steps with the visits' penalties.
``deps``: the dependencies; ``forc``: every forced order of the preprocessing too.
``cycles``: each state also keeps its best chain's second visit, and the best with another second;
a visit whose continuation's second is the last subtask takes the best without it (still a lower
bound: a superset of the chains without 2- and 3-cycles), at the penalties 30 plain steps end at."""

from __future__ import annotations

import sys

import numpy as np

from opportune.components.bench.generate import PoolGenerator
from opportune.components.scheduler.preprocess import derive
from opportune.components.scheduler.problem import build_problem
from opportune.components.scheduler.route_bound import INF, RouteBound
from opportune.schemas.solve import SolveOptions

BIG = 1e12


def prices(rb: RouteBound, lam: list[float], w: list[float] | None = None) -> np.ndarray:
    n = rb.n
    price = rb.cost.astype(float)
    price[price >= INF] = BIG
    vis = rb.row_j < n
    price[:-1][vis] -= np.array(lam)[rb.row_j[vis]]
    if w is not None:
        state_t = np.array([rb.ee[j] + (r - rb.off[j]) if j < n else rb.t0 for r, j in enumerate(rb.row_j)], dtype=float)
        price[:-1][vis] += np.array(w)[rb.row_j[vis]] * state_t[vis]
    price[-1] = BIG
    return price


def table(rb: RouteBound, price: np.ndarray, three: bool) -> tuple[float, list[np.ndarray]]:
    """The root's value (without the penalties' sum) and each level's cell values."""
    rows, flat = rb.rows, rb.flat
    lasts = rb.row_j[:, None]
    step = price[flat]
    every = np.arange(rows)
    b1 = np.zeros(rows + 1)
    b1[-1] = BIG
    b2, c1 = b1.copy(), b1.copy()
    a1 = np.full(rows + 1, -1)
    a2, s1 = a1.copy(), a1.copy()
    levels = []
    for _ in range(rb.n):
        fa, fs = a1[flat], s1[flat]
        cont, cfirst = b1[flat].copy(), fa.copy()
        back = fa == lasts  # the continuation's best first is the last: the best with another
        cont[back], cfirst[back] = b2[flat][back], a2[flat][back]
        if three:  # its second is the last (x, a, b, x): the best with another first, or another second
            c = (fs == lasts) & ~back
            sb, sc = b2[flat][c], c1[flat][c]
            cont[c] = np.minimum(sb, sc)
            cfirst[c] = np.where(sb <= sc, a2[flat][c], fa[c])
        vals = step + cont
        first = vals.argmin(axis=1)
        best, sfirst = vals[every, first], cfirst[every, first]
        to = flat[every, first]
        low = np.where((a1[to] != rb.row_j) & (a1[to] != sfirst), b1[to], b2[to])
        c1n = step[every, first] + low
        other = vals.copy()
        other[every, first] = BIG
        second = other.argmin(axis=1)
        b1 = np.append(np.minimum(best, BIG), BIG)
        b2 = np.append(np.minimum(other[every, second], BIG), BIG)
        c1 = np.append(np.minimum(c1n, BIG), BIG)
        a1, a2 = np.append(first, -1), np.append(second, -1)
        s1 = np.append(sfirst if three else np.full(rows, -1), -1)
        levels.append(vals)
    return float(b1[rb.origin_row]), levels


def chain(rb: RouteBound, levels: list[np.ndarray]) -> list[tuple[int, int]]:
    """The root's relaxed chain (subtask, end time), choice by choice (the last two never again)."""
    state, out, hist = rb.origin_row, [], []
    for k in range(rb.n, 0, -1):
        v = levels[k - 1][state].copy()
        for h in hist[-2:]:
            v[h] = BIG
        nxt = int(v.argmin())
        hist.append(nxt)
        state = int(rb.flat[state, nxt])
        out.append((nxt, rb.ee[nxt] + (state // rb.M - rb.off[nxt])))
    return out


def pairs(p, f, up, steps, use, forced=False, alpha=0.5, H=1.0):  # type: ignore[no-untyped-def]
    n = p.n
    rb = RouteBound(p, f)
    base = [p.gap + p.min_duration(j) + f.least_in[j] for j in range(n)]
    kept = []  # (i, j, sign, constant): +1: e_i + b_j - e_j <= 0; -1: e_j - e_i - c <= 0
    if use:
        seen = set()
        for j in range(n):
            i = p.depends[j]
            if i is not None:
                kept.append((i, j, 1, base[j]))
                seen.add((i, j))
                if p.cooldown[j] is not None:
                    kept.append((i, j, -1, -p.cooldown[j]))
        if forced:
            kept += [(i, j, 1, base[j]) for i in range(n) for j in f.before[i] if (i, j) not in seen]
    lam = [float(x) for x in rb.lam]
    mu = [0.0] * len(kept)
    best, m, d, hist = -BIG, 1.0, None, []
    for k in range(steps + 1):
        w, const = [0.0] * n, 0.0
        for (i, j, sg, c), u in zip(kept, mu, strict=True):
            w[i] += sg * u
            w[j] -= sg * u
            const += u * c
        value, levels = table(rb, prices(rb, lam, w), False)
        root = value + sum(lam) + const
        if root > best + 1e-9:
            best = root
        elif k:
            m /= 2
        hist.append(best)
        cnt, tsum = [0] * n, [0.0] * n
        for x, t in chain(rb, levels):
            cnt[x] += 1
            tsum[x] += t
        g = np.array([1 - c for c in cnt] + [sg * (tsum[i] - tsum[j]) + c for (i, j, sg, c) in kept], dtype=float)
        g[n:] /= H
        for q in range(len(kept)):
            if mu[q] <= 0 and g[n + q] < 0:
                g[n + q] = 0
        d = g if d is None else g + alpha * d
        norm = float(d @ d)
        if norm == 0:
            break
        size = m * max(1, up - best) / norm
        lam = [x + size * y for x, y in zip(lam, d[:n], strict=True)]
        mu = [max(0.0, x + size * y / H) for x, y in zip(mu, d[n:], strict=True)]
    return hist


def cycles(p, f, up, steps):  # type: ignore[no-untyped-def]
    rb = RouteBound(p, f)
    lam = [float(x) for x in rb.lam]
    best, m, d, kept = -BIG, 1.0, None, lam
    for k in range(steps + 1):
        value, levels = table(rb, prices(rb, lam), False)
        root = value + sum(lam)
        if root > best:
            best, kept = root, lam
        elif k:
            m /= 2
        cnt = [0] * p.n
        for x, _ in chain(rb, levels):
            cnt[x] += 1
        g = np.array([1 - c for c in cnt], dtype=float)
        d = g if d is None else g + 0.5 * d
        size = m * max(1, up - best) / float(d @ d)
        lam = [x + size * y for x, y in zip(lam, d, strict=True)]
    two = table(rb, prices(rb, kept), False)[0] + sum(kept)
    three = table(rb, prices(rb, kept), True)[0] + sum(kept)
    return two, three


if __name__ == "__main__":
    what, args = sys.argv[1], sys.argv[2:]
    for arg in args:
        name, up_ = arg.split(":")
        up = int(up_)
        kind, size, seed = name.split("-")
        pool = PoolGenerator().pool(int(size), int(seed), kind, feasible=True)  # type: ignore[arg-type]
        p = build_problem(pool.subtasks, pool.map, pool.state, pool.now_s, SolveOptions(search_share=0.3))
        f = derive(p)
        if what == "cycles":
            two, three = cycles(p, f, up, 30)
            print(f"{name} at the tuned penalties: 2-cycles out {100 * (up - two) / up:.2f} %, 3-cycles out too {100 * (up - three) / up:.2f} %", flush=True)
            continue
        hor = max(f.le) - p.origin_time
        for label, kw in [("none", {"use": False})] + [(f"deps H*{q}", {"use": True, "H": hor * q}) for q in (1, 4, 16)] + [
            (f"forc H*{q}", {"use": True, "forced": True, "H": hor * q}) for q in (4, 16)
        ]:
            h = pairs(p, f, up, 40, **kw)
            gaps = " ".join(f"@{k} {100 * (up - h[min(k, len(h) - 1)]) / up:.2f}" for k in (0, 10, 20, 40))
            print(f"{name} {label:10} gap % {gaps}", flush=True)
