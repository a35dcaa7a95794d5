#!/usr/bin/python3
"""The table of bench/suite.sh: raw eval results in, one row per case and output out.

    suite_table.py add RAW CASE METRIC SEED FOLD EVAL_JSON   # append one eval's outputs to RAW
    suite_table.py table RAW SEEDS OUT_PREFIX                # write OUT_PREFIX.tsv and .md
    suite_table.py compare NEW.tsv PREVIOUS.tsv              # ratio per case, REGRESSION flags

RAW is a TSV of one line per (case, metric, seed, fold, output): the network's RMSE and hold's
and ARX's, as `eval --json` prints them. A case with several folds (Tartan, leave one file
out) scores each seed by the RMS over its folds, sqrt(mean of the folds' squared RMSEs), and
hold and ARX the same way, so the ratios are the pooled ratios of bench/tartan_lofo.sh. The
mean is over the seeds; hold and ARX do not depend on the seed (they are the mean over seeds,
which checks it: a spread is reported).

compare prints, per row present in both tables, new mean / previous mean, and flags REGRESSION
when that ratio exceeds 1.05 or when the previous mean beat hold (or ARX) and the new one does
not. Exit status 3 if any row is flagged, else 0. Standard library only.
"""
import json
import math
import sys

RAW_FIELDS = ["case", "metric", "seed", "fold", "output", "unit", "network", "hold", "arx"]
COLUMNS_HEAD = ["case", "output", "metric"]
COLUMNS_TAIL = ["mean", "hold", "ARX", "mean/hold", "mean/ARX"]


def fmt(x, digits=6):
    if x is None:
        return "-"
    if isinstance(x, float) and not math.isfinite(x):
        return "nan"
    return "%.*g" % (digits, x)


def number(text):
    try:
        return float(text)
    except ValueError:
        return None


def add(raw, case, metric, seed, fold, path):
    with open(path) as f:
        d = json.load(f)
    lines = []
    for ch, m in d["outputs"].items():
        unit = m.get("unit", "") or "-"
        hold = d["baselines"]["hold"][ch]["rmse"]
        arx = d["baselines"]["arx"][ch]["rmse"]
        net = m["rmse"]
        lines.append("\t".join([case, metric, str(seed), str(fold), ch, unit,
                                fmt(float(net), 9), fmt(float(hold), 9), fmt(float(arx), 9)]))
    with open(raw, "a") as f:
        for line in lines:
            f.write(line + "\n")


def pooled(values):
    values = [v for v in values if v is not None]
    if not values or any(not math.isfinite(v) for v in values):
        return float("nan")
    return math.sqrt(sum(v * v for v in values) / len(values))


def mean(values):
    values = [v for v in values if v is not None]
    return sum(values) / len(values) if values else None


def ratio(a, b):
    if a is None or b is None or b == 0 or not math.isfinite(a) or not math.isfinite(b):
        return None
    return a / b


def table(raw, seeds, prefix):
    seeds = seeds.split()
    rows = {}  # (case, output, metric) -> seed -> fold -> (net, hold, arx)
    order = []
    units = {}
    with open(raw) as f:
        for line in f:
            p = line.rstrip("\n").split("\t")
            if len(p) != len(RAW_FIELDS):
                continue
            r = dict(zip(RAW_FIELDS, p))
            key = (r["case"], r["output"], r["metric"])
            if key not in rows:
                rows[key] = {}
                order.append(key)
            units[key] = r["unit"]
            rows[key].setdefault(r["seed"], {})[r["fold"]] = (
                number(r["network"]), number(r["hold"]), number(r["arx"]))
    out = []
    notes = []
    for key in order:
        by_seed = rows[key]
        per_seed, holds, arxs, folds = {}, [], [], set()
        for seed, by_fold in by_seed.items():
            folds.add(len(by_fold))
            per_seed[seed] = pooled([v[0] for v in by_fold.values()])
            holds.append(pooled([v[1] for v in by_fold.values()]))
            arxs.append(pooled([v[2] for v in by_fold.values()]))
        values = [per_seed.get(s) for s in seeds]
        m = mean(values) if all(v is not None for v in values) else None
        if m is not None and any(not math.isfinite(v) for v in values):
            m = float("nan")
        h, a = mean(holds), mean(arxs)
        for name, xs in (("hold", holds), ("ARX", arxs)):
            if xs and max(xs) - min(xs) > 1e-9 * max(abs(x) for x in xs):
                notes.append("%s %s: %s differs between seeds (%s .. %s)" % (
                    key[0], key[1], name, fmt(min(xs)), fmt(max(xs))))
        metric = key[2] + (" [%s]" % units[key] if units[key] not in ("", "-") else "")
        if max(folds) > 1:
            metric += ", RMS over %d folds" % max(folds)
        out.append([key[0], key[1], metric] + values + [m, h, a, ratio(m, h), ratio(m, a)])
    header = COLUMNS_HEAD + ["seed" + s for s in seeds] + COLUMNS_TAIL
    with open(prefix + ".tsv", "w") as f:
        f.write("\t".join(header) + "\n")
        for r in out:
            f.write("\t".join(r[:3] + [fmt(x) for x in r[3:]]) + "\n")
    with open(prefix + ".md", "w") as f:
        f.write("| " + " | ".join(header) + " |\n")
        f.write("|---|---|---|" + "---:|" * (len(header) - 3) + "\n")
        for r in out:
            cells = r[:3] + [fmt(x, 4) for x in r[3:]]
            # Bold the mean where it beats both baselines.
            m, h, a = r[-5], r[-4], r[-3]
            if m is not None and h is not None and a is not None and math.isfinite(m) \
                    and m < h and m < a:
                cells[-5] = "**" + cells[-5] + "**"
            f.write("| " + " | ".join(cells) + " |\n")
        for n in notes:
            f.write("\nNote: " + n + "\n")
    for n in notes:
        print("note: " + n, file=sys.stderr)


def read_tsv(path):
    with open(path) as f:
        header = f.readline().rstrip("\n").split("\t")
        seeds = [h[len("seed"):] for h in header if h.startswith("seed")]
        rows = {}
        order = []
        for line in f:
            p = line.rstrip("\n").split("\t")
            if len(p) != len(header):
                continue
            r = dict(zip(header, p))
            # The metric text may gain a fold count or unit; key on case and output.
            key = (r["case"], r["output"])
            rows[key] = r
            order.append(key)
    return rows, order, seeds


def compare(new_path, old_path):
    new, order, new_seeds = read_tsv(new_path)
    old, old_order, old_seeds = read_tsv(old_path)
    if new_seeds != old_seeds:
        print("warning: the tables' seeds differ (new %s, previous %s): the means are not paired"
              % (" ".join(new_seeds), " ".join(old_seeds)))
    print("%-30s %-13s %10s %10s %7s  %s" % ("case", "output", "new mean", "previous", "ratio",
                                             "verdict"))
    flagged = 0
    for key in order:
        n = new[key]
        nm = number(n["mean"])
        if key not in old:
            print("%-30s %-13s %10s %10s %7s  %s" % (key[0], key[1], fmt(nm, 4), "-", "-",
                                                     "new case"))
            continue
        o = old[key]
        om = number(o["mean"])
        r = ratio(nm, om)
        reasons = []
        if nm is None or not math.isfinite(nm):
            reasons.append("no finite mean")
        elif r is not None and r > 1.05:
            reasons.append("%.1f %% worse" % (100 * (r - 1)))
        for base in ("hold", "ARX"):
            ob, nb = number(o[base]), number(n[base])
            if om is None or ob is None or nb is None:
                continue
            if om < ob and not (nm is not None and math.isfinite(nm) and nm < nb):
                reasons.append("previous beat %s, new does not" % base)
            if ob != 0 and abs(nb / ob - 1) > 1e-3:
                reasons.append("note: %s changed %s -> %s" % (base, fmt(ob, 4), fmt(nb, 4)))
        bad = [x for x in reasons if not x.startswith("note:")]
        notes = [x[len("note: "):] for x in reasons if x.startswith("note:")]
        flagged += bool(bad)
        verdict = ("REGRESSION: " + "; ".join(bad)) if bad else "ok"
        if notes:
            verdict += " (" + "; ".join(notes) + ")"
        print("%-30s %-13s %10s %10s %7s  %s" % (key[0], key[1], fmt(nm, 4), fmt(om, 4),
                                                 "%.3f" % r if r is not None else "-", verdict))
    for key in old_order:
        if key not in new:
            print("%-30s %-13s %10s %10s %7s  %s" % (key[0], key[1], "-",
                                                     fmt(number(old[key]["mean"]), 4), "-",
                                                     "not run (skipped or restricted)"))
    print("%d of %d compared rows flagged REGRESSION" % (
        flagged, sum(1 for k in order if k in old)))
    return 3 if flagged else 0


def main():
    if len(sys.argv) >= 2 and sys.argv[1] == "add" and len(sys.argv) == 8:
        add(*sys.argv[2:8])
    elif len(sys.argv) >= 2 and sys.argv[1] == "table" and len(sys.argv) == 5:
        table(*sys.argv[2:5])
    elif len(sys.argv) >= 2 and sys.argv[1] == "compare" and len(sys.argv) == 4:
        sys.exit(compare(sys.argv[2], sys.argv[3]))
    else:
        sys.exit(__doc__)


if __name__ == "__main__":
    main()
