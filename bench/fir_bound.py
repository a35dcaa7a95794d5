#!/usr/bin/python3
"""How well can any linear model predict 5 s changes of the sample missions' outputs?

A finite-impulse-response model of the three inputs (L samples of memory, ridge least squares
with penalty LAM on the normalized inputs) fitted to every anchored 5 s change of an output
(y(k0 + j) - y(k0) against m(k0 + j) - m(k0), anchors at every second sample), then scored like
`eval --horizon 5` (consecutive 50-sample windows, the first 50 samples not scored):
  - fitted on the transit, scored on the approach: a linear model that sees the training plan;
  - fitted on the approach itself: an optimistic bound for any linear model of the approach.
Needs python3-numpy (Debian) and the two missions exported at 10 Hz:

  anemone --db DB export --mission transit --out transit.csv    # after train/sync at 10 Hz
  anemone --db DB export --mission approach --out approach.csv
  /usr/bin/python3 bench/fir_bound.py transit.csv approach.csv   # about 90 s
"""
import sys

import numpy as np

H = 50  # 5 s at 10 Hz
WARM = 50


def load(path):
    d = np.genfromtxt(path, delimiter=",", names=True)
    u = np.stack([d["tau_x"], d["tau_z"], d["tau_N"]], 1)
    heading = np.degrees(np.unwrap(np.radians(d["heading"])))
    return u, {"heading": heading, "depth": d["depth"]}


def lagged(u, k, L):
    return np.concatenate([u[k - l] if k - l >= 0 else np.zeros(u.shape[1]) for l in range(L)])


def rows(u, y, L, anchors):
    X, Y, K = [], [], []
    for k0 in anchors:
        base = lagged(u, k0, L)
        for k in range(k0 + 1, min(len(y), k0 + H)):
            X.append(lagged(u, k, L) - base)
            Y.append(y[k] - y[k0])
            K.append(k)
    return np.array(X), np.array(Y), np.array(K)


def fit(u, y, L, lam):
    X, Y, _ = rows(u, y, L, range(0, len(y), 2))
    return np.linalg.solve(X.T @ X + lam * np.eye(X.shape[1]), X.T @ Y)


def score(u, y, L, w):
    X, Y, K = rows(u, y, L, range(0, len(y), H))
    keep = K >= WARM
    return np.sqrt(np.mean(np.square((X @ w - Y)[keep])))


def hold(y):
    _, Y, K = rows(np.zeros((len(y), 1)), y, 1, range(0, len(y), H))
    return np.sqrt(np.mean(np.square(Y[K >= WARM])))


def main():
    ut, yt = load(sys.argv[1])
    ua, ya = load(sys.argv[2])
    mu, sd = ut.mean(0), ut.std(0)
    ut, ua = (ut - mu) / sd, (ua - mu) / sd
    for name in ("heading", "depth"):
        print("%s: hold on the approach %.3f" % (name, hold(ya[name])))
        for L in (20, 50, 100):
            for lam in (1e-2, 1e1, 1e3):
                transit = score(ua, ya[name], L, fit(ut, yt[name], L, lam))
                itself = score(ua, ya[name], L, fit(ua, ya[name], L, lam))
                print("  L %3d lam %-6g fitted on transit %.3f, on the approach itself %.3f"
                      % (L, lam, transit, itself))


if __name__ == "__main__":
    main()
