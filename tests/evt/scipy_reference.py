#!/usr/bin/python3
"""scipy reference values for tests/evt (run with /usr/bin/python3; needs python3-scipy).

  scipy_reference.py fit FILE            -> "c loc scale loglik" of genextreme.fit(x)
  scipy_reference.py ks FILE MU SIGMA XI  -> "D p" of kstest(x, genextreme(-XI, MU, SIGMA), exact)
  scipy_reference.py kstwo N D           -> kstwo.sf(D, N)
Exits 77 when scipy is missing (the test then skips its live part).
"""
import sys
try:
    import numpy as np
    from scipy import stats
except ImportError:
    sys.exit(77)

def load(path):
    return np.loadtxt(path, comments="#", ndmin=1)

mode = sys.argv[1]
if mode == "fit":
    x = load(sys.argv[2])
    c, loc, scale = stats.genextreme.fit(x)
    ll = np.sum(stats.genextreme.logpdf(x, c, loc=loc, scale=scale))
    print("%.17g %.17g %.17g %.17g" % (c, loc, scale, ll))
elif mode == "ks":
    x = load(sys.argv[2])
    mu, sigma, xi = map(float, sys.argv[3:6])
    r = stats.kstest(x, stats.genextreme(-xi, loc=mu, scale=sigma).cdf, method="exact")
    print("%.17g %.17g" % (r.statistic, r.pvalue))
elif mode == "kstwo":
    print("%.17g" % stats.kstwo.sf(float(sys.argv[3]), int(sys.argv[2])))
else:
    sys.exit(2)
