"""Independent reference values for report/statistics.h, computed with Debian's scipy and numpy.

Usage: scipy_reference.py IN.json OUT.json
IN holds the data sets (and the bootstrap resample indices the C++ code drew); OUT gets, for
each, what scipy / numpy compute. The C++ test compares the two.
"""
import json
import sys

import numpy as np
from scipy import stats


def main(inp, out):
    with open(inp) as f:
        data = json.load(f)
    result = {"iqm": [], "percentile": [], "paired": [], "welch": [], "bootstrap": [],
              "improvement": [], "profile": []}
    for x in data["samples"]:
        result["iqm"].append(float(stats.trim_mean(np.array(x), 0.25)))
        result["percentile"].append([float(np.percentile(x, q)) for q in data["quantiles"]])
    for a, b in data["pairs"]:
        r = stats.ttest_rel(a, b, alternative="greater")
        result["paired"].append([float(r.statistic), float(r.pvalue)])
        r = stats.ttest_ind(a, b, equal_var=False, alternative="greater")
        result["welch"].append([float(r.statistic), float(r.pvalue)])
    for case in data["bootstrap"]:
        per_task = [np.array(t) for t in case["per_task"]]
        values = []
        for rep in case["indices"]:
            pooled = np.concatenate([per_task[k][np.array(idx, dtype=int)] for k, idx in enumerate(rep)])
            values.append(stats.trim_mean(pooled, 0.25))
        result["bootstrap"].append([float(np.percentile(values, 2.5)), float(np.percentile(values, 97.5))])
    for xs, ys in data["improvement"]:
        per_task = [stats.mannwhitneyu(x, y).statistic / (len(x) * len(y)) for x, y in zip(xs, ys)]
        result["improvement"].append(float(np.mean(per_task)))
    for scores in data["profile_scores"]:
        s = np.array(scores)
        result["profile"].append([float(np.mean(s > tau)) for tau in data["taus"]])
    with open(out, "w") as f:
        json.dump(result, f)


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
