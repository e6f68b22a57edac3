"""Line-by-line ports of the authors' MATLAB code, kept independent of deadtime.

``hbo_reference`` follows ``HBO.m`` + ``colleaguesLimitsGenerator.m``
(qamar-askari/HBO) with 1-based indices kept as in MATLAB; ``fpa_reference``
follows Yang's ``fpa_demo.m``. Only the random stream differs (numpy instead of
MATLAB's), so the two are compared statistically, never sample by sample.
"""

from __future__ import annotations

import math

import numpy as np


def hbo_reference(fobj, search_agents, max_iter, lb, ub, dim, rng, degree=3):
    cycles = max_iter // 25
    solutions = lb + (ub - lb) * rng.random((search_agents, dim))
    heap = np.full((search_agents + 1, 2), np.inf)  # row 0 unused: 1-based rows
    leader_score, leader_pos = math.inf, None
    for c in range(1, search_agents + 1):
        fitness = fobj(solutions[c - 1])
        heap[c] = (fitness, c)
        t = c
        while t > 1:
            parent = (t + 1) // degree
            if heap[t, 0] >= heap[parent, 0]:
                break
            heap[[t, parent]] = heap[[parent, t]]
            t = parent
        if fitness <= leader_score:
            leader_score, leader_pos = fitness, solutions[c - 1].copy()
    limits = np.zeros((search_agents + 1, 2), dtype=int)
    for c in range(search_agents, 0, -1):
        hi = math.ceil(math.log10(c * degree - c + 1) / math.log10(degree)) - 1
        limits[c, 0] = round((degree * degree ** (hi - 1) - 1) / (degree - 1) + 1)
        limits[c, 1] = round((degree * degree**hi - 1) / (degree - 1))
    it_per_cycle = max_iter / cycles if cycles else math.inf
    qtr_cycle = it_per_cycle / 4
    curve = []
    for it in range(1, max_iter + 1):
        gamma = abs(2 - ((math.fmod(it, it_per_cycle) if cycles else it) + 1) / qtr_cycle)
        for c in range(search_agents, 1, -1):
            parent = (c + 1) // degree
            cur = solutions[int(heap[c, 1]) - 1].copy()
            parent_sol = solutions[int(heap[parent, 1]) - 1]
            limits[c, 1] = min(limits[c, 1], search_agents)
            colleague = c
            while colleague == c:
                colleague = int(rng.integers(limits[c, 0], limits[c, 1] + 1))
            colleague_sol = solutions[int(heap[colleague, 1]) - 1]
            for j in range(dim):
                p1 = 1 - it / max_iter
                p2 = p1 + (1 - p1) / 2
                r = rng.random()
                rn = 2 * rng.random() - 1
                if r < p1:
                    continue
                if r < p2:
                    cur[j] = parent_sol[j] + rn * gamma * abs(parent_sol[j] - cur[j])
                elif heap[colleague, 0] < heap[c, 0]:
                    cur[j] = colleague_sol[j] + rn * gamma * abs(colleague_sol[j] - cur[j])
                else:
                    cur[j] = cur[j] + rn * gamma * abs(colleague_sol[j] - cur[j])
            cur = np.where(cur > ub, ub, np.where(cur < lb, lb, cur))
            new_fitness = fobj(cur)
            if new_fitness < heap[c, 0]:
                heap[c, 0] = new_fitness
                solutions[int(heap[c, 1]) - 1] = cur
            if new_fitness < leader_score:
                leader_score, leader_pos = new_fitness, cur.copy()
            t = c
            while t > 1:
                parent_t = (t + 1) // degree
                if heap[t, 0] >= heap[parent_t, 0]:
                    break
                heap[[t, parent_t]] = heap[[parent_t, t]]
                t = parent_t
        curve.append(leader_score)
    return leader_score, leader_pos, curve


def _levy(rng, d, beta=1.5):
    sigma = (math.gamma(1 + beta) * math.sin(math.pi * beta / 2)
             / (math.gamma((1 + beta) / 2) * beta * 2 ** ((beta - 1) / 2))) ** (1 / beta)
    u = rng.standard_normal(d) * sigma
    v = rng.standard_normal(d)
    return 0.01 * u / np.abs(v) ** (1 / beta)


def fpa_reference(fobj, n, n_iter, lb, ub, d, rng, p=0.8):
    sol = lb + (ub - lb) * rng.random((n, d))
    fitness = np.array([fobj(s) for s in sol])
    i_best = int(np.argmin(fitness))
    fmin, best = fitness[i_best], sol[i_best].copy()
    s = sol.copy()
    for _ in range(n_iter):
        for i in range(n):
            if rng.random() > p:
                step = _levy(rng, d)
                s[i] = sol[i] + step * (sol[i] - best)
            else:
                epsilon = rng.random()
                jk = rng.permutation(n)
                s[i] = s[i] + epsilon * (sol[jk[0]] - sol[jk[1]])
            s[i] = np.clip(s[i], lb, ub)
            f_new = fobj(s[i])
            if f_new <= fitness[i]:
                sol[i] = s[i]
                fitness[i] = f_new
            if f_new <= fmin:
                best = s[i].copy()
                fmin = f_new
    return fmin, best
