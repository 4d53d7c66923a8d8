"""Which CMA-ES library the grasp search uses: `cmaes` against `cma` on the tests' fake held-rate
surface (tests/fakes.py: a Gaussian bump of height 0.95 over the 7 grasp parameters; today's
grasp sits at 0.16), each with the search's settings (population 8, 8 seeds per candidate shared
within a generation, 32 generations = 2048 rollouts, sigma 0.25 of the box), 20 optimizer seeds.
Prints the true held probability of the best candidate found and the optimizers' own time.

    PYTHONPATH=. python experiments/search_library.py
"""
import sys, time, numpy as np
sys.path.insert(0, str(__import__("pathlib").Path(__file__).resolve().parents[1] / "tests"))
from fakes import held_probability, SEARCH_OPTIMUM
from mjxgrasp.grasp.params import BOUNDS, NAMES, GraspParams
lo = np.array([BOUNDS[n][0] for n in NAMES]); hi = np.array([BOUNDS[n][1] for n in NAMES])
u0 = (GraspParams().row() - lo) / (hi - lo)
S = 8
def f(U, g):
    seeds = g * S + np.arange(S)
    u = (seeds.astype(np.uint64) * np.uint64(2654435761) % np.uint64(2**32)) / 2.0**32
    p = held_probability(lo + U * (hi - lo))
    return (u[None] < p[:, None]).mean(1), p
def run_cmaes(seed, lam=8, G=32):
    from cmaes import CMA
    o = CMA(mean=u0.copy(), sigma=0.25, bounds=np.tile([0., 1.], (7, 1)), seed=seed, population_size=lam)
    best = (-1, None)
    for g in range(G):
        U = np.stack([o.ask() for _ in range(lam)])
        s, p = f(U, g)
        o.tell([(x, -v) for x, v in zip(U, s)])
        i = s.argmax()
        if s[i] > best[0]: best = (s[i], p[i])
    return best[1]
def run_cma(seed, lam=8, G=32):
    import cma
    es = cma.CMAEvolutionStrategy(u0.copy(), 0.25, dict(bounds=[0, 1], popsize=lam, seed=seed + 1, verbose=-9))
    best = (-1, None)
    for g in range(G):
        U = np.array(es.ask())
        s, p = f(U, g)
        es.tell(list(U), list(-s))
        i = s.argmax()
        if s[i] > best[0]: best = (s[i], p[i])
    return best[1]
print("default p", held_probability(GraspParams().row()))
for name, fn in (("cmaes", run_cmaes), ("cma", run_cma)):
    t = time.perf_counter()
    r = [fn(k) for k in range(20)]
    print(name, "true p of best after 2048 rollouts: mean %.3f min %.3f" % (np.mean(r), np.min(r)), "%.2f s" % (time.perf_counter() - t))


