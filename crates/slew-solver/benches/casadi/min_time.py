"""The reference solver of the `casadi` bench: the same minimum-time rest-to-rest
problem as slew's, by CasADi + IPOPT, the general optimal-control route a user would
take without slew.

Reads one problem per line on stdin (JSON, written by benches/casadi.rs):
  {"name", "a": [[..]], "b": [..], "c": [..], "d", "u_min", "u_max", "dy",
   "intervals", "runs", "rate" (or null), "fuel" (or null),
   "deflection": [{"a", "b", "c", "max"}, ...] (or absent)}
and writes one line per problem on stdout (JSON):
  {"name", "t_n", "status", "iterations", "median_s", "p99_s", "runs"}.

Formulation (direct multiple shooting, free final time): N intervals of length T/N,
one control value u_k in [u_min, u_max] on each (piecewise constant, as the time-optimal
command is), the state at every interval boundary a decision variable, x' = A x + B u
integrated across each interval by RK4 with M substeps (M from the fastest eigenvalue,
so that h |lambda| <= 0.5), x(0) = 0, and the end at rest at the move: A x_N + B u_f = 0,
C x_N + D u_f = dy, u_f in [u_min, u_max] (covers rigid-body poles, whose final
position is free). Objective: T. Start: T = 1 s, u = 0, x = 0 (no knowledge of the
answer).

With a rate limit (issue 13) u becomes a state (u' = v, v in [-rate, rate] piecewise
constant: u piecewise linear, as slew's command), u in [u_min, u_max] at every boundary
(its extrema), and the end at rest with u_f = u_N. With a fuel budget: slacks s_k >= |u_k|
and (T/N) sum s_k <= fuel. With deflection limits each output's realization joins the
state, driven by the same u, and |C_j x_j| <= max_j at every interval boundary (not between
them, nor after the move: a relaxation, which can only make IPOPT's arrival earlier than an
exact one). The NLP is built once; each timed run is one call of the solver from that
same start (the build is not timed, which favours CasADi).
"""

import json
import sys
import time

import casadi as ca
import numpy as np


def solver_for(p):
    a = np.array(p["a"], dtype=float)
    b = np.array(p["b"], dtype=float)
    c = np.array(p["c"], dtype=float)
    d = float(p["d"])
    n = a.shape[0]
    n0 = n
    big_n = int(p["intervals"])

    rate = p.get("rate")
    fuel = p.get("fuel")
    if rate is not None:
        # the augmented plant [x; u] driven by v = du/dt
        a = np.block([[a, b.reshape(n, 1)], [np.zeros((1, n + 1))]])
        b = np.concatenate([np.zeros(n), [1.0]])
        n += 1
    # deflection outputs: [x; x_1; ...] driven by the same u (not with a rate limit)
    outputs = []
    for o in p.get("deflection") or []:
        ao = np.array(o["a"], dtype=float)
        k = ao.shape[0]
        a = np.block([[a, np.zeros((n, k))], [np.zeros((k, n)), ao]])
        b = np.concatenate([b, np.array(o["b"], dtype=float)])
        outputs.append((n, k, np.array(o["c"], dtype=float), float(o["max"])))
        n += k
    lam = max(1e-9, float(np.max(np.abs(np.linalg.eigvals(a)))))
    # T is at most a few slow periods; the substeps keep RK4 stable up to T = 20 s
    substeps = max(1, int(np.ceil(20.0 / big_n * lam / 0.5)))
    substeps = min(substeps, 50)

    x = ca.MX.sym("x", n)
    u = ca.MX.sym("u")
    h = ca.MX.sym("h")
    am, bm = ca.DM(a), ca.DM(b)
    f = lambda xx: ca.mtimes(am, xx) + bm * u
    xx = x
    dt = h / substeps
    for _ in range(substeps):
        k1 = f(xx)
        k2 = f(xx + dt / 2 * k1)
        k3 = f(xx + dt / 2 * k2)
        k4 = f(xx + dt * k3)
        xx = xx + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    step = ca.Function("step", [x, u, h], [xx])

    opti = ca.Opti()
    t = opti.variable()
    us = opti.variable(big_n)
    xs = opti.variable(n, big_n + 1)
    uf = opti.variable()
    opti.minimize(t)
    opti.subject_to(xs[:, 0] == 0)
    for k in range(big_n):
        opti.subject_to(xs[:, k + 1] == step(xs[:, k], us[k], t / big_n))
    if rate is None:
        opti.subject_to(opti.bounded(p["u_min"], us, p["u_max"]))
        opti.subject_to(opti.bounded(p["u_min"], uf, p["u_max"]))
        plant_a, plant_b, x_end = ca.DM(np.array(p["a"], dtype=float)), ca.DM(np.array(p["b"], dtype=float)), xs[:n0, big_n]
        for off, k, co, bound in outputs:
            opti.subject_to(opti.bounded(-bound, ca.mtimes(ca.DM(co).T, xs[off:off + k, :]), bound))
    else:
        opti.subject_to(opti.bounded(-rate, us, rate))
        opti.subject_to(opti.bounded(p["u_min"], xs[n - 1, :], p["u_max"]))
        opti.subject_to(uf == xs[n - 1, big_n])
        plant_a, plant_b, x_end = ca.DM(np.array(p["a"], dtype=float)), ca.DM(np.array(p["b"], dtype=float)), xs[: n - 1, big_n]
    if fuel is not None:
        s = opti.variable(big_n)
        opti.subject_to(s >= us)
        opti.subject_to(s >= -us)
        opti.subject_to(t / big_n * ca.sum1(s) <= fuel)
        opti.subject_to(uf == 0)
        opti.set_initial(s, 0.0)
    opti.subject_to(ca.mtimes(plant_a, x_end) + plant_b * uf == 0)
    opti.subject_to(ca.mtimes(ca.DM(c).T, x_end) + d * uf == p["dy"])
    opti.subject_to(t >= 1e-3)
    opti.set_initial(t, 1.0)
    opti.set_initial(us, 0.0)
    opti.set_initial(xs, 0.0)
    opti.set_initial(uf, 0.0)
    opti.solver("ipopt", {"print_time": False}, {"print_level": 0, "sb": "yes", "max_iter": 3000})
    return opti, t


def main():
    for line in sys.stdin:
        if not line.strip():
            continue
        p = json.loads(line)
        opti, t = solver_for(p)
        times = []
        t_n, status, iters = float("nan"), "not run", 0
        for _ in range(int(p["runs"])):
            start = time.perf_counter()
            try:
                sol = opti.solve()
                stats = sol.stats()
                t_n = float(sol.value(t))
            except RuntimeError:
                stats = opti.stats()
                t_n = float(opti.debug.value(t))
            times.append(time.perf_counter() - start)
            status = stats.get("return_status", "unknown")
            iters = int(stats.get("iter_count", 0))
        times.sort()
        rank = lambda q: times[max(0, int(np.ceil(q / 100.0 * len(times))) - 1)]
        print(json.dumps({
            "name": p["name"], "t_n": t_n, "status": status, "iterations": iters,
            "median_s": rank(50.0), "p99_s": rank(99.0), "runs": len(times),
            "casadi": ca.__version__,
        }), flush=True)


if __name__ == "__main__":
    main()
