import os, sys, time
for k in ("OMP_NUM_THREADS","OPENBLAS_NUM_THREADS","MKL_NUM_THREADS"): os.environ[k]="1"
import numpy as np
import sys; sys.path.insert(0, "/tmp"); import soft
import planners.one_stage as OS
import double
import planners.problem.solve as S
if os.environ.get("INNER"): S.TRUST_INNER_ITER = int(os.environ["INNER"])
if os.environ.get("ROUNDS"): OS.REFINE_ROUNDS = int(os.environ["ROUNDS"])
from planners.request import PlanRequest
from planners.compare.conditions import CONDITIONS
eps = float(sys.argv[1]); seed = int(sys.argv[2]); obj = sys.argv[3] if len(sys.argv) > 3 else "time"
orig = OS.initial_guess
rng = np.random.default_rng(seed)
def noisy(*a, **k):
    x = orig(*a, **k)
    return x * (1 + eps * rng.normal(size=x.size)) if eps else x
OS.initial_guess = noisy
res = []; t0 = time.perf_counter(); times = []
for c in CONDITIONS:
    req = PlanRequest.from_spec(c.terrain, start_x=c.x, kbf=(c.kbf, c.kbf+0.25), objective=obj, seed=0, n_starts=1, vmax=0.3, per_segment=int(os.environ.get("PERSEG", "5")))
    t1 = time.perf_counter()
    r = OS.plan(req)
    times.append(time.perf_counter() - t1)
    res.append((r.status[:4], r.iterations, round(r.duration, 3), r.message[-60:]))
print(sys.argv[1:], sum(s[0] == "succ" for s in res), "/12, median it", sorted(i[1] for i in res)[6], "median s %.2f" % np.median(times), flush=True)
for r in res: print("  ", r)
