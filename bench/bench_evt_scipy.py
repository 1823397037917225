#!/usr/bin/python3
"""Times scipy.stats.genextreme.fit on FILE (one number per line): prints
"median_seconds loglik". Exit 77 without scipy. Used by bench_evt."""
import statistics
import sys
import time
try:
    import numpy as np
    from scipy import stats
except ImportError:
    sys.exit(77)
x = np.loadtxt(sys.argv[1], ndmin=1)
reps = int(sys.argv[2]) if len(sys.argv) > 2 else 10
times = []
for _ in range(reps):
    t0 = time.perf_counter()
    c, loc, scale = stats.genextreme.fit(x)
    times.append(time.perf_counter() - t0)
ll = np.sum(stats.genextreme.logpdf(x, c, loc=loc, scale=scale))
print("%.9g %.17g" % (statistics.median(times), ll))
