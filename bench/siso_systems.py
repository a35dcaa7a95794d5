#!/usr/bin/env python3
"""Single-input single-output systems with known dynamics, for choosing train's defaults.

    bench/siso_systems.py OUT_DIR [CASCADED_TANKS_CSV]

Writes OUT_DIR/<system>/{est,val}.csv (columns u,y; one row per sample) and
OUT_DIR/<system>/{est,val}.toml (import mappings, the row period given), for five simulated
systems that resemble the nonlinear benchmarks' range (several hundred to 65,000 training
samples, sample periods from 1 ms to 4 s), each with an estimation and an independent
validation realization of its input. With the Cascaded Tanks CSV it also writes the two
estimation-only folds of bench/RESULTS.md (A: rows 0-818 -> 819-1023, B: 205-1023 -> 0-204):
the benchmark's validation sequence is never read. Every number is seeded: a rerun writes the
same files.
"""
import math
import os
import random
import sys


def lowpass_noise(rng, n, alpha, scale):
    """Gaussian noise through a first-order low-pass (pole alpha), scaled."""
    x, out = 0.0, []
    for _ in range(n):
        x = alpha * x + (1 - alpha) * rng.gauss(0.0, 1.0)
        out.append(scale * x / math.sqrt((1 - alpha) / (1 + alpha)))
    return out


def held_steps(rng, n, hold, low, high):
    """Random levels held for `hold` samples (the tanks' pump voltage)."""
    out, level = [], 0.0
    for k in range(n):
        if k % hold == 0:
            level = rng.uniform(low, high)
        out.append(level)
    return out


def second_order(u, a1, a2, b0, b1):
    y, y1, y2, u1 = [], 0.0, 0.0, 0.0
    for x in u:
        v = -a1 * y1 - a2 * y2 + b0 * x + b1 * u1
        y.append(v)
        y2, y1, u1 = y1, v, x
    return y


def wiener_hammerstein(u):
    x = second_order(u, -1.6, 0.68, 0.05, 0.03)
    f = [math.tanh(1.2 * v) / 1.2 + 0.15 * v * v for v in x]
    return second_order(f, -1.3, 0.45, 0.1, 0.05)


def duffing(u, ts):
    # Silverbox-like: y'' + 2 z w y' + w^2 y + k3 y^3 = u, integrated by RK4 at ts / 4.
    w, z, k3 = 2 * math.pi * 8.0, 0.05, 4.0e5
    y, v, out = 0.0, 0.0, []
    h = ts / 4
    for x in u:
        for _ in range(4):
            def acc(yy, vv):
                return x - 2 * z * w * vv - w * w * yy - k3 * yy ** 3
            k1y, k1v = v, acc(y, v)
            k2y, k2v = v + h / 2 * k1v, acc(y + h / 2 * k1y, v + h / 2 * k1v)
            k3y, k3v = v + h / 2 * k2v, acc(y + h / 2 * k2y, v + h / 2 * k2v)
            k4y, k4v = v + h * k3v, acc(y + h * k3y, v + h * k3v)
            y += h / 6 * (k1y + 2 * k2y + 2 * k3y + k4y)
            v += h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
        out.append(y * 1.0e3)  # mm
    return out


def hammerstein_saturation(u):
    s = [max(-1.0, min(1.0, x)) for x in u]
    return second_order(s, -1.5, 0.6, 0.06, 0.04)


def tanks(u, ts):
    # Two tanks, outflow through an orifice (sqrt), the upper one overflowing at 10.
    h1, h2, out = 2.0, 2.0, []
    for x in u:
        for _ in range(4):
            h1 += ts / 4 * (0.05 * x - 0.07 * math.sqrt(max(h1, 0.0)))
            h1 = min(h1, 10.0)
            h2 += ts / 4 * (0.07 * math.sqrt(max(h1, 0.0)) - 0.06 * math.sqrt(max(h2, 0.0)))
            h2 = min(h2, 10.0)
        out.append(h2)
    return out


def deadzone_wiener(u):
    x = second_order(u, -1.8, 0.81, 0.01, 0.0)
    return [max(0.0, abs(v) - 0.3) * (1 if v > 0 else -1) for v in x]


def noisy(rng, y, fraction):
    mean = sum(y) / len(y)
    sd = math.sqrt(sum((v - mean) ** 2 for v in y) / len(y))
    return [v + rng.gauss(0.0, fraction * sd) for v in y]


def write(folder, name, period, u, y):
    os.makedirs(folder, exist_ok=True)
    with open(os.path.join(folder, name + ".csv"), "w") as f:
        f.write("u,y\n")
        for a, b in zip(u, y):
            f.write("%.9g,%.9g\n" % (a, b))
    with open(os.path.join(folder, name + ".toml"), "w") as f:
        f.write(f"""[mission]
notes = "bench/siso_systems.py: {os.path.basename(folder)} {name}"

[[stream]]
name = "control"
files = "{name}.csv"
row_time = {{ period_s = {period!r} }}

[[stream.channel]]
name = "u"
column = "u"
role = "control"

[[stream]]
name = "state"
files = "{name}.csv"
row_time = {{ period_s = {period!r} }}

[[stream.channel]]
name = "y"
column = "y"
role = "state"
""")


def main():
    out = sys.argv[1]
    systems = {
        # name: (period s, estimation samples, validation samples, input, system)
        "wh": (0.02, 4000, 2000, lambda r, n: lowpass_noise(r, n, 0.7, 1.0), wiener_hammerstein),
        "duffing": (1 / 610.0, 16000, 8000, lambda r, n: lowpass_noise(r, n, 0.9, 40.0),
                    lambda u: duffing(u, 1 / 610.0)),
        "short": (0.02, 500, 500, lambda r, n: lowpass_noise(r, n, 0.5, 1.2), hammerstein_saturation),
        "tanks": (4.0, 1024, 1024, lambda r, n: held_steps(r, n, 25, 0.0, 10.0),
                  lambda u: tanks(u, 4.0)),
        "long": (0.001, 65000, 10000, lambda r, n: lowpass_noise(r, n, 0.8, 1.0), deadzone_wiener),
    }
    for i, (name, (period, n_est, n_val, make_input, system)) in enumerate(sorted(systems.items())):
        for part, n, seed in (("est", n_est, 100 + i), ("val", n_val, 200 + i)):
            rng = random.Random(seed)
            u = make_input(rng, n)
            y = noisy(rng, system(u), 0.02)
            write(os.path.join(out, name), part, period, u, y)
    if len(sys.argv) > 2:  # the Cascaded Tanks estimation sequence only
        rows = []
        with open(sys.argv[2]) as f:
            header = [c.strip().strip("\"") for c in f.readline().strip().split(",")]
            iu, iy = header.index("uEst"), header.index("yEst")
            for line in f:
                c = line.strip().split(",")
                if len(c) > max(iu, iy) and c[iu].strip():
                    rows.append((float(c[iu]), float(c[iy])))
        u, y = [r[0] for r in rows], [r[1] for r in rows]
        write(os.path.join(out, "ctA"), "est", 4.0, u[:819], y[:819])
        write(os.path.join(out, "ctA"), "val", 4.0, u[819:], y[819:])
        write(os.path.join(out, "ctB"), "est", 4.0, u[205:], y[205:])
        write(os.path.join(out, "ctB"), "val", 4.0, u[:205], y[:205])


if __name__ == "__main__":
    main()
