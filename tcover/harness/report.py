"""The benchmark report (``tcover report``): tables and figures recomputed from ``results.jsonl``.

Only verified rows count.  Every comparison is *paired*: a case (instance, seed) enters a table
row of ``m`` UAVs only when every method of that table verified on it, so all methods are
averaged over the same terrains; the cases left out are counted in the report.

- Table 1 (full visibility) and Table 2 (cones): per UAV count and method, the mean and sample
  standard deviation of the total length, the mean coverage (seen / ``|S_c|``) and how much
  shorter the method is than A (``decoupled-a``), as ``100 (mean_A - mean) / mean_A``, and
  also as the mean of the per-case ratios, and the share of cases where it is shorter.  A
  *method* is a solver with one parameter setting (:func:`method`): a bench that swept a
  parameter gives a row per value, and A is ``decoupled-a``'s default setting
  (:func:`baseline`).
- Fig. 4: mean total length against UAVs per method.
- Figs. 5 and 6 (rows of ``pdv`` with an ``alpha`` override): per case (instance, UAVs, seed,
  cone model) the alphas within 1e-9 relative of the shortest are *best* (ties count for each);
  Fig. 5 the share of cases each alpha is best, Fig. 6 the distribution of the increase
  ``100 (L(0.7) - L_best) / L_best``.
- Runtime: per method and UAV count, mean, median and maximum solver seconds.
- Gaps: where rows carry a certified optimum, ``(L - L*) / L*`` per method.

A run retried after it erred has two rows; only the last row of each run counts
(:func:`tcover.harness.bench.current_rows`): a superseded erred row is neither averaged nor listed as
failed.
"""

from __future__ import annotations

import io
import json
import math
import os
import statistics
from collections import defaultdict
from collections.abc import Iterable, Sequence
from pathlib import Path

from tcover.errors import InputError
from tcover.formats.files import write_bytes_atomic, write_text_atomic
from tcover.harness.bench import CONFIG, current_rows, read_results
from tcover.registry import get_solver

#: The paper's names for the methods.
PAPER_NAMES = {"decoupled-a": "A", "decoupled-b": "B", "pdv": "C"}
BASELINE = "decoupled-a"
FIXED_ALPHA = 0.7
TIE = 1e-9
FIG6_BINS = (0, 5, 10, 15, 20, 25, 30, math.inf)


def method(row: dict) -> str:
    """The name of a row's method: its solver, then its parameter overrides in name order
    (``pdv``, ``decoupled-a guards=exact``, ``pdv alpha=0.5``)."""
    return " ".join([row["solver"], *(f"{k}={v}" for k, v in sorted(row["params"].items()))])


def solver_of(name: str) -> str:
    """The solver of a method's name (:func:`method`)."""
    return name.split(" ", 1)[0]


def label(name: str) -> str:
    """A method's name with the paper's letter of its solver: ``decoupled-a (A) guards=exact``."""
    solver, _, setting = name.partition(" ")
    if solver in PAPER_NAMES:
        solver = f"{solver} ({PAPER_NAMES[solver]})"
    return f"{solver} {setting}" if setting else solver


def _value_key(value) -> tuple:
    """Sorts numbers by value, before anything else by text (``alpha=0.5`` before ``1.0``)."""
    return (0, value, "") if isinstance(value, int | float) else (1, 0, str(value))


def _order(rows: Iterable[dict]) -> list[str]:
    """The methods of ``rows`` in the paper's order A, B, C, then the other solvers by name;
    a solver's default setting first, then its other settings by their values."""
    rank = {"decoupled-a": 0, "decoupled-b": 1, "pdv": 2}
    keys = {}
    for r in rows:
        keys[method(r)] = (rank.get(r["solver"], 3), r["solver"],
                           tuple((k, _value_key(v)) for k, v in sorted(r["params"].items())))
    return sorted(keys, key=keys.get)


def _declared_defaults(solver: str) -> dict | None:
    """The solver's parameter defaults, or ``None`` for a solver no longer registered."""
    try:
        return {p.name: p.default for p in get_solver(solver).parameters}
    except InputError:
        return None


def baseline(rows: Sequence[dict]) -> str | None:
    """Method A, against which the tables compare: ``decoupled-a`` with its defaults — rows
    without overrides, else the setting that only repeats its declared defaults (``--param
    guards=greedy,exact``) — else its only setting; ``None`` when it did not run or ran with
    several settings none of which is its defaults."""
    settings = {method(r): r["params"] for r in rows if r["solver"] == BASELINE}
    if BASELINE in settings:
        return BASELINE
    defaults = _declared_defaults(BASELINE) or {}
    same = [m for m, params in settings.items()
            if all(k in defaults and defaults[k] == v for k, v in params.items())]
    if same:
        return same[0]
    return next(iter(settings)) if len(settings) == 1 else None


def counted(row: dict) -> bool:
    """Whether a run's length enters the comparisons: it verified *and* saw all of ``S_c``.
    A valid plan stopped by the time limit (or cut short by a fleet's limits) sees less, and
    its length is no covering plan's."""
    return bool(row["verified"]) and row.get("seen") == row.get("coverable")


def comparison(rows: Sequence[dict], cones: bool) -> dict:
    """Table 1 (``cones`` False) or Table 2 (True): per UAV count, per method figures.

    The methods of a UAV count are those with rows at that count; a case enters when every one
    of them verified on it.  Returns ``{uavs: {"cases": n, "dropped": k, "methods": {method:
    {...}}}}``, the comparison with A (:func:`baseline`) where A ran at that count.
    """
    rows = [r for r in rows if r["cones"] == cones]
    base = baseline(rows)
    table = {}
    for m in sorted({r["uavs"] for r in rows}):
        at = [r for r in rows if r["uavs"] == m]
        methods_at = _order(at)
        by_case = defaultdict(dict)
        for r in at:
            by_case[(r["instance"], r["seed"])][method(r)] = r
        complete = {c: runs for c, runs in by_case.items()
                    if all(s in runs and counted(runs[s]) for s in methods_at)}
        methods = {}
        for s in methods_at:
            lengths = [runs[s]["length"] for runs in complete.values()]
            if not lengths:
                continue
            cover = [runs[s]["seen"] / runs[s]["coverable"] if runs[s]["coverable"] else 1.0
                     for runs in complete.values()]
            entry = {"mean": statistics.mean(lengths),
                     "std": statistics.stdev(lengths) if len(lengths) > 1 else 0.0,
                     "coverage": statistics.mean(cover)}
            if base in methods_at:
                base_lengths = [runs[base]["length"] for runs in complete.values()]
                mean_base = statistics.mean(base_lengths)
                entry["shorter_than_a"] = (100 * (mean_base - entry["mean"]) / mean_base
                                           if mean_base > 0 else 0.0)
                ratios = [100 * (b - x) / b for b, x in zip(base_lengths, lengths, strict=True)
                          if b > 0]
                entry["shorter_than_a_per_case"] = statistics.mean(ratios) if ratios else 0.0
                entry["wins_vs_a"] = 100 * sum(x < b * (1 - TIE) for b, x in
                                               zip(base_lengths, lengths, strict=True)) \
                    / len(base_lengths)
            methods[s] = entry
        coverable = [next(iter(runs.values()))["coverable"] for runs in complete.values()]
        table[m] = {"cases": len(complete), "dropped": len(by_case) - len(complete),
                    "coverable": statistics.mean(coverable) if coverable else 0.0,
                    "methods": methods}
    return table


def by_family(rows: Sequence[dict], cones: bool) -> dict:
    """Per terrain family and method, over every UAV count: cases, mean length, and against A
    (:func:`baseline`) the mean per-case ratio and the share of cases shorter (rows without a
    family are left out).  A case (instance, UAVs, seed) counts when every method run at its
    UAV count verified on it, as in :func:`comparison`; a method's figures are over the cases
    it ran on."""
    rows = [r for r in rows if r["cones"] == cones]
    base = baseline(rows)
    methods_at = {m: set(_order(r for r in rows if r["uavs"] == m))
                  for m in {r["uavs"] for r in rows}}
    cases = defaultdict(dict)
    for r in rows:
        if r.get("family"):
            cases[(r["family"], r["instance"], r["uavs"], r["seed"])][method(r)] = r
    out: dict[str, dict] = {}
    for family in sorted({k[0] for k in cases}):
        complete = [runs for k, runs in cases.items() if k[0] == family
                    and all(s in runs and counted(runs[s]) for s in methods_at[k[2]])]
        if not complete:
            continue
        out[family] = {}
        for s in _order(r for runs in complete for r in runs.values()):
            ran = [runs for runs in complete if s in runs]
            entry = {"cases": len(ran), "mean": statistics.mean(runs[s]["length"] for runs in ran)}
            pairs = [(runs[base]["length"], runs[s]["length"]) for runs in ran if base in runs]
            if pairs and s != base:
                ratios = [100 * (b - x) / b for b, x in pairs if b > 0]
                entry["shorter_than_a_per_case"] = statistics.mean(ratios) if ratios else 0.0
                entry["wins_vs_a"] = 100 * sum(x < b * (1 - TIE) for b, x in pairs) / len(pairs)
            out[family][s] = entry
    return out


def _alpha_cases(rows: Sequence[dict]) -> dict[tuple, dict[float, float]]:
    cases: dict[tuple, dict[float, float]] = defaultdict(dict)
    for r in rows:
        if r["solver"] == "pdv" and set(r["params"]) == {"alpha"} and counted(r):
            cases[(r["instance"], r["uavs"], r["seed"], r["cones"])][r["params"]["alpha"]] = \
                r["length"]
    alphas = {a for c in cases.values() for a in c}
    return {k: v for k, v in cases.items() if set(v) == alphas}


def alpha_study(rows: Sequence[dict]) -> dict | None:
    """Figs. 5 and 6 from the ``alpha`` sweep, or ``None`` without one."""
    cases = _alpha_cases(rows)
    if not cases:
        return None
    alphas = sorted({a for c in cases.values() for a in c})
    wins = dict.fromkeys(alphas, 0)
    increases = []
    for lengths in cases.values():
        best = min(lengths.values())
        for a, length in lengths.items():
            if length <= best * (1 + TIE):
                wins[a] += 1
        if FIXED_ALPHA in lengths:
            increases.append(100 * (lengths[FIXED_ALPHA] - best) / best if best > 0 else 0.0)
    n = len(cases)
    bins = []
    for lo, hi in zip(FIG6_BINS, FIG6_BINS[1:], strict=False):
        count = sum(lo <= x < hi for x in increases)
        bins.append({"from": lo, "to": hi, "share": 100 * count / len(increases)
                     if increases else 0.0})
    return {"cases": n, "alphas": alphas,
            "best_share": {a: 100 * wins[a] / n for a in alphas},
            "increase_bins": bins,
            "mean_increase": statistics.mean(increases) if increases else None,
            "max_increase": max(increases) if increases else None}


def runtimes(rows: Sequence[dict]) -> dict:
    """Per (method, UAVs, cone model): mean, median and max solver seconds of verified runs."""
    groups = defaultdict(list)
    for r in rows:
        if r["verified"] and r.get("runtime_s") is not None:
            groups[(method(r), r["uavs"], r["cones"])].append(r["runtime_s"])
    return {k: {"runs": len(v), "mean": statistics.mean(v), "median": statistics.median(v),
                "max": max(v)} for k, v in sorted(groups.items())}


def gaps(rows: Sequence[dict]) -> dict | None:
    """Per method: mean and max gap to the certified optimum, or ``None`` without optima."""
    groups = defaultdict(list)
    for r in rows:
        if counted(r) and r.get("optimum") is not None:
            groups[method(r)].append((r["length"] - r["optimum"]) / r["optimum"]
                                     if r["optimum"] > 0 else 0.0)
    if not groups:
        return None
    return {s: {"runs": len(groups[s]), "mean": statistics.mean(groups[s]),
                "max": max(groups[s])} for s in _order(rows) if s in groups}


def failures(rows: Sequence[dict]) -> list[dict]:
    return [r for r in rows if not r["verified"]]


# --------------------------------------------------------------------------------------------
# Figures


def _png(figure) -> bytes:
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=120, bbox_inches="tight")
    return buffer.getvalue()


def _figure():
    """matplotlib's pyplot on the Agg backend (imported here: the backend must be chosen before
    pyplot loads, and choosing it at import would override an importing program's)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def trend_figure(table: dict, title: str) -> bytes:
    """Fig. 4: mean total length (with one standard deviation) against UAVs per method."""
    plt = _figure()
    fig, ax = plt.subplots(figsize=(6, 4))
    markers = {"decoupled-a": "o", "decoupled-b": "s", "pdv": "^"}
    solvers = list(dict.fromkeys(s for row in table.values() for s in row["methods"]))
    for k, s in enumerate(solvers):
        ms = [m for m in table if s in table[m]["methods"]]
        means = [table[m]["methods"][s]["mean"] for m in ms]
        stds = [table[m]["methods"][s]["std"] for m in ms]
        shift = 0.06 * (k - (len(solvers) - 1) / 2)  # side by side, so the bars stay readable
        ax.errorbar([m + shift for m in ms], means, yerr=stds, marker=markers.get(solver_of(s), "d"),
                    capsize=3, elinewidth=1, alpha=0.9, label=label(s))
    ax.set_xlabel("UAVs")
    ax.set_ylabel("mean total length (m), ± one std")
    ax.set_xticks(sorted(table))
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend()
    data = _png(fig)
    plt.close(fig)
    return data


def alpha_figures(study: dict) -> tuple[bytes, bytes]:
    """Figs. 5 and 6 as PNG bytes."""
    plt = _figure()
    fig, ax = plt.subplots(figsize=(6, 3.5))
    alphas = study["alphas"]
    ax.bar([f"{a:g}" for a in alphas], [study["best_share"][a] for a in alphas],
           color=["tab:orange" if a == FIXED_ALPHA else "tab:blue" for a in alphas])
    ax.set_xlabel("alpha")
    ax.set_ylabel("% of cases best (ties count for each)")
    ax.set_title(f"Fig. 5: how often each alpha is best ({study['cases']} cases)")
    ax.grid(axis="y", alpha=0.3)
    fig5 = _png(fig)
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(6, 3.5))
    bins = study["increase_bins"]
    names = [f"{b['from']:g}–{b['to']:g}" if math.isfinite(b["to"]) else f"≥{b['from']:g}"
             for b in bins]
    ax.bar(names, [b["share"] for b in bins])
    ax.set_xlabel("% increase of alpha = 0.7 over the best alpha")
    ax.set_ylabel("% of cases")
    ax.set_title("Fig. 6: cost of fixing alpha = 0.7")
    ax.grid(axis="y", alpha=0.3)
    fig6 = _png(fig)
    plt.close(fig)
    return fig5, fig6


# --------------------------------------------------------------------------------------------
# Markdown


def _comparison_md(table: dict, title: str, figure: str, base: str | None,
                   a_settings: int) -> list[str]:
    """A table's Markdown; ``base`` is method A (:func:`baseline`), ``a_settings`` the number of
    settings ``decoupled-a`` ran with."""
    has_base = any("shorter_than_a" in e for row in table.values() for e in row["methods"].values())
    head = "| method | UAVs | cases | mean \\|S_c\\| | mean length m | std m | coverage |"
    rule = "|---|---:|---:|---:|---:|---:|---:|"
    if has_base:
        head += " shorter than A (of means) | shorter than A (mean per case) | cases shorter than A |"
        rule += "---:|---:|---:|"
    lines = [f"## {title}", "", head, rule]
    for m, row in table.items():
        for s, e in row["methods"].items():
            line = (f"| {label(s)} | {m} | {row['cases']} | {row['coverable']:.0f} | "
                    f"{e['mean']:.1f} | {e['std']:.1f} | {100 * e['coverage']:.1f}% |")
            if has_base:
                line += (f" {e['shorter_than_a']:+.1f}% | {e['shorter_than_a_per_case']:+.1f}% | "
                         f"{e['wins_vs_a']:.0f}% |" if s != base and "shorter_than_a" in e
                         else " — | — | — |")
            lines.append(line)
    dropped = sum(row["dropped"] for row in table.values())
    if any(" " in s for row in table.values() for s in row["methods"]):
        lines += ["", "A method named with `name=value` ran with those parameters (its others at "
                  "their defaults); a swept parameter gives a row per value."]
    if base is not None and base != BASELINE:
        lines += ["", f"A is `{base}`."]
    elif base is None and a_settings:
        lines += ["", f"{BASELINE} ran with {a_settings} settings, none of them its defaults: "
                  "no column compares with A."]
    lines += ["", "`|S_c|` (targets to see) is the same for every method of a row; it grows with "
              "the UAVs where the hidden region has several components, since each UAV flies "
              "one component and more UAVs make more components active.",
              "", f"Cases where some method failed to verify and so left out of the means: "
              f"{dropped}.", "", f"![{title}]({figure})", ""]
    return lines


def _family_md(families: dict, title: str) -> list[str]:
    lines = [f"## By terrain family ({title}, all UAV counts)", "",
             "| family | method | cases | mean length m | shorter than A (mean per case) | "
             "cases shorter than A |", "|---|---|---:|---:|---:|---:|"]
    for family, methods in families.items():
        for s, e in methods.items():
            versus = (f"{e['shorter_than_a_per_case']:+.1f}% | {e['wins_vs_a']:.0f}%"
                      if "wins_vs_a" in e else "— | —")
            lines.append(f"| {family} | {label(s)} | {e['cases']} | {e['mean']:.1f} | {versus} |")
    return lines + [""]


def format_report(rows: Sequence[dict], commands: Sequence[dict], figures: dict[str, str]) -> str:
    """The Markdown report; ``figures`` maps a section to its PNG file name."""
    lines = ["# Benchmark report", "",
             "Recomputed by `tcover report` from `results.jsonl`; lengths are verified total "
             "path lengths in metres, runtimes the solver's seconds (model build excluded). "
             "Means are over the same cases for every method (paired).", ""]
    if commands:
        lines += ["Written by:", ""]
        for c in commands:
            mach = c.get("machine", {})
            lines.append(f"- `{c['command']}` ({c.get('engine', '?')}; {mach.get('host', '?')}, "
                         f"{mach.get('cpus', '?')} CPUs, {mach.get('platform', '?')}, Python "
                         f"{mach.get('python', '?')}; started {c.get('started', '?')})")
        lines.append("")
    verified = sum(r["verified"] for r in rows)
    capped = sum(r["verified"] and r["status"] == "time_limit" for r in rows)
    short = sum(r["verified"] and not counted(r) for r in rows)
    lines += [f"Runs: {len(rows)}; verified {verified} (of which {capped} stopped by a time "
              f"limit, which makes them depend on the machine's speed, and {short} valid but "
              f"seeing less than S_c, left out of every mean); failed or erred "
              f"{len(rows) - verified}.", ""]
    for cones, title in ((False, "Table 1: full visibility"), (True, "Table 2: viewing cones")):
        table = comparison(rows, cones)
        if any(row["methods"] for row in table.values()):
            these = [r for r in rows if r["cones"] == cones]
            a_settings = len({method(r) for r in these if r["solver"] == BASELINE})
            lines += _comparison_md(table, title, figures[f"trend-{cones}"], baseline(these),
                                    a_settings)
    for cones, title in ((False, "full visibility"), (True, "viewing cones")):
        families = by_family(rows, cones)
        if len(families) > 1:
            lines += _family_md(families, title)
    study = alpha_study(rows)
    if study:
        lines += ["## The effect of alpha (Figs. 5 and 6)", "",
                  f"{study['cases']} cases (instance, UAVs, seed) with every alpha verified.", "",
                  "| alpha | % of cases best |", "|---:|---:|"]
        lines += [f"| {a:g} | {study['best_share'][a]:.1f}% |" for a in study["alphas"]]
        lines += ["", "| increase of alpha = 0.7 over the best | % of cases |", "|---|---:|"]
        for b in study["increase_bins"]:
            span = f"{b['from']:g}–{b['to']:g}%" if math.isfinite(b["to"]) else f"≥ {b['from']:g}%"
            lines.append(f"| {span} | {b['share']:.1f}% |")
        if study["mean_increase"] is not None:
            lines += ["", f"Mean increase {study['mean_increase']:.2f}%, largest "
                      f"{study['max_increase']:.2f}%."]
        lines += ["", f"![Fig. 5]({figures['fig5']}) ![Fig. 6]({figures['fig6']})", ""]
    found = gaps(rows)
    if found:
        lines += ["## Optimality gaps", "", "`(length - optimum) / optimum` against the "
                  "certified optima.", "", "| method | runs | mean gap | max gap |",
                  "|---|---:|---:|---:|"]
        lines += [f"| {label(s)} | {g['runs']} | {100 * g['mean']:.2f}% | {100 * g['max']:.2f}% |"
                  for s, g in found.items()]
        lines.append("")
    times = runtimes(rows)
    if times:
        lines += ["## Runtime", "", "| method | UAVs | cones | runs | mean s | median s | max s |",
                  "|---|---:|---|---:|---:|---:|---:|"]
        lines += [f"| {label(s)} | {m} | {'yes' if c else 'no'} | {t['runs']} | {t['mean']:.3f} | "
                  f"{t['median']:.3f} | {t['max']:.3f} |" for (s, m, c), t in times.items()]
        lines.append("")
    bad = failures(rows)
    if bad:
        lines += ["## Failed runs", "", "| instance | method | params | UAVs | seed | why |",
                  "|---|---|---|---:|---:|---|"]
        for r in bad:
            why = r.get("error") or "; ".join(r.get("violations", [])) or r["status"]
            lines.append(f"| {r['instance']} | {r['solver']} | {r['params']} | {r['uavs']} | "
                         f"{r['seed']} | {why} |")
        lines.append("")
    return "\n".join(lines)


def write_report(folder: str | os.PathLike, *, overwrite: bool = False) -> list[Path]:
    """Write ``report.md`` and its figures into ``folder``; returns the paths written."""
    folder = Path(folder)
    if not folder.is_dir():
        raise InputError(str(folder), "is not a bench folder (tcover bench -o writes one)")
    rows = current_rows(read_results(folder))  # a retried run: its last row supersedes
    if not rows:
        raise InputError(str(folder / "results.jsonl"), "has no results (run tcover bench first)")
    if (folder / "report.md").exists() and not overwrite:
        raise InputError(str(folder / "report.md"), "already exists (pass --overwrite to "
                         "replace it)")
    config = folder / CONFIG
    commands = json.loads(config.read_text())["commands"] if config.exists() else []
    figures, written = {}, []
    for cones, name, title in ((False, "fig4.png", "Fig. 4: full visibility"),
                               (True, "fig4-cones.png", "Fig. 4: viewing cones")):
        table = comparison(rows, cones)
        if any(row["methods"] for row in table.values()):
            figures[f"trend-{cones}"] = name
            write_bytes_atomic(folder / name, trend_figure(table, title), overwrite=True)
            written.append(folder / name)
    study = alpha_study(rows)
    if study:
        for name, data in zip(("fig5.png", "fig6.png"), alpha_figures(study), strict=True):
            figures[name[:4]] = name
            write_bytes_atomic(folder / name, data, overwrite=True)
            written.append(folder / name)
    write_text_atomic(folder / "report.md", format_report(rows, commands, figures),
                      overwrite=True)
    return [folder / "report.md", *written]
