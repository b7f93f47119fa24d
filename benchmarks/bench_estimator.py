"""One estimator step (UD update + J update, and with the gap detector), 8-row J.

    python -m benchmarks.bench_estimator            # from the repo root
    python -m benchmarks.bench_estimator --quick    # skip the 10⁶-update run
    python -m benchmarks.bench_estimator --record   # also write benchmarks/RESULTS.md
    python -m benchmarks.bench_estimator --against DIR  # paired new/old against the
                                        # estimation package copied (renamed
                                        # old_estimation) into DIR

Rows per n (4, 7, 14, 28, 56): eq. (5) as printed on the matrix P (``"literal"``,
the baseline of the group: the same code as the first version's ``"plain"``), the
symmetric plain reference (``"plain"``, Joseph form), the UD update in the form
the estimator picks for that n (the unrolled kernel up to 10 joints, the numpy form
beyond), the other UD form (numpy, or the reference loop for n > 12), and UD with
the gap detector (its SVD every 5 steps, amortised, the noise-error covariance C and
the online noise estimate included).
Then the same for the Panda servo's shape (12-row J, 7 joints, rank 6, ρ = 0.95),
also with the reads the servo makes after each update (J, redundant_directions,
detections). Then the detection times and null-space angles of both detectors on
the paper's plant, and the 10⁶-update wind-up run. Targets: UD + J update ≤ 15 µs
at n = 7 and ≤ 60 µs at n = 56 (issue 3); the whole estimator step of the Panda
servo ≈ 15 µs (the 2× target of issue 4).
"""

from __future__ import annotations

import os
import statistics
import sys
import time
from collections.abc import Callable

import numpy as np

from benchmarks.harness import Bench, interleaved, paired_ratio
from sparedof.estimation import JacobianEstimator
from sparedof.estimation.covariance import PYTHON_MAX_N
from sparedof.estimation.paper import PAPER_JACOBIAN, PAPER_PRIOR
from sparedof.estimation.ud_kernel import UNROLL_MAX_N
from sparedof.estimation.windup import long_run, rank_deficient_plant

J_PAPER = PAPER_JACOBIAN

PANDA_GROUP = "n = 7, m = 12 (the Panda servo's shape, rank 6, rho = 0.95)"


def _stepper(est: JacobianEstimator, J: np.ndarray, seed: int = 0, reads: bool = False):
    """One update per call; the estimator restarts from its initial state every 2048
    calls, so that the literal P, which diverges on long runs (see the robustness
    table), is timed on finite numbers like the others. ``reads``: also read what
    the adaptive servo reads after each update (J, redundant_directions, detections)."""
    rng = np.random.default_rng(seed)
    H = list(rng.normal(size=(2048, J.shape[1])) * 1e-3)
    X = list(np.array(H) @ J.T + 0.01 * rng.normal(size=(2048, J.shape[0])))
    state = {"i": 0, "est": est.copy()}

    def step() -> None:
        i = state["i"] = (state["i"] + 1) & 2047
        if not i:
            state["est"] = est.copy()
        e = state["est"]
        e.update(H[i], X[i])
        if reads:
            e.J, e.redundant_directions, e.detections  # noqa: B018

    return step


def robustness_notes(steps: int = 10_000) -> str:
    """Literal eq. (5), plain (Joseph) and UD on a long, rich, noisy open-loop run (ρ = 0.8)."""
    forms = ("literal", "plain", "ud")
    lines = [
        f"**The covariance forms on {steps} rich updates** (Δθ ~ 10⁻³ rad in every joint, "
        "0.01 px noise, ρ = 0.8, default bounds): relative error of Ĵ at the end and the "
        "largest |P_ij|. Eq. (5) as printed loses symmetry and positiveness; the Joseph "
        "form and UD agree.",
        "",
        "| n | " + " | ".join(f"{c}: ‖Ĵ−J‖/‖J‖ | {c}: max abs P" for c in forms) + " |",
        "|---:|" + "---:|---:|" * len(forms),
    ]
    for n in (4, 7, 14, 28, 56):
        J = rank_deficient_plant(8, n, min(8, n), seed=n)
        rng = np.random.default_rng(0)
        H = rng.normal(size=(4096, n)) * 1e-3
        X = H @ J.T + 0.01 * rng.normal(size=(4096, 8))
        row = [str(n)]
        for cov in forms:
            est = JacobianEstimator(100.0 * np.eye(8, n), rho=0.8, covariance=cov)
            with np.errstate(all="ignore"):
                for k in range(steps):
                    est.update(H[k & 4095], X[k & 4095])
                err = float(np.linalg.norm(est.J - J) / np.linalg.norm(J))
                pmax = float(np.max(np.abs(est.P)))
            row += [f"{err:.3g}", f"{pmax:.3g}"]
        lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines)


def _group(bench: Bench, group: str, fns: dict[str, Callable[[], None]], rounds: int = 61) -> None:
    """Time the cases of one group in interleaved rounds of 2 ms batches (all cases,
    then again), so that a burst of load on the shared machine hits them all; the
    first is the baseline. The note gives the median of the per-round ratios to it
    and the ratio of the fastest rounds (the steadier figure on a loaded machine)."""
    times = interleaved(fns, rounds=rounds, warmup=3000, batch_s=0.002)
    base = next(iter(times.values()))
    for i, (label, t) in enumerate(times.items()):
        q = statistics.quantiles(t, n=4)
        paired = paired_ratio(t, base)
        fastest = min(t) / min(base)
        note = (
            "" if i == 0 else f"paired: {paired:.2f}× the baseline (fastest rounds: {fastest:.2f}×)"
        )
        bench.add(label, statistics.median(t), q[0], q[2], group=group, baseline=i == 0, note=note)


def step_rows(bench: Bench) -> None:
    warm = _stepper(JacobianEstimator(np.ones((8, 4))), np.ones((8, 4)))
    for _ in range(20_000):  # warm the interpreter and the CPU before the first row
        warm()
    for n in (4, 7, 14, 28, 56):
        J = rank_deficient_plant(8, n, min(8, n), seed=n)
        J0 = 100.0 * np.eye(8, n)
        lists = "unrolled list" if n <= UNROLL_MAX_N else "list (loop)"
        auto = lists if n <= PYTHON_MAX_N else "numpy"
        other = "numpy" if auto == lists else lists
        cases = [
            ("literal P (eq. 5 as printed)", dict(covariance="literal")),
            ("plain P (Joseph, the reference)", dict(covariance="plain")),
            (f"UD, {auto} form (default)", dict(python_max_n=PYTHON_MAX_N)),
            (f"UD, {other} form", dict(python_max_n=0 if other == "numpy" else 1000)),
            ("UD + gap detector", dict(detector="gap")),
        ]
        fns = {label: _stepper(JacobianEstimator(J0, rho=0.8, **kw), J) for label, kw in cases}
        _group(bench, f"n = {n}, m = 8", fns)
    # the Panda servo's shape (bench_stack): 3 points in 2 cameras, 7 joints, rank 6,
    # rho = 0.95, a model prior (the true J, 5 % off)
    J = rank_deficient_plant(12, 7, 6, seed=12)
    J0 = J * (1.0 + 0.05 * np.random.default_rng(12).normal(size=J.shape))
    cases2 = [
        ("literal P (eq. 5 as printed)", dict(covariance="literal"), False),
        ("UD, unrolled list form (default)", {}, False),
        ("UD + gap detector", dict(detector="gap"), False),
        ("UD + gap detector + the servo's reads", dict(detector="gap"), True),
    ]
    fns = {
        label: _stepper(JacobianEstimator(J0, rho=0.95, **kw), J, reads=reads)
        for label, kw, reads in cases2
    }
    _group(bench, PANDA_GROUP, fns)


def _closed_loop(est: JacobianEstimator, dt: float, duration: float) -> float:
    n = 4
    rng = np.random.default_rng(0)
    w = rng.uniform(0.5, 1.5, size=n) * 2 * np.pi / 5.0
    ph = rng.uniform(0, 2 * np.pi, size=n)
    theta = np.zeros(n)
    x = J_PAPER @ theta
    errs = []
    for k in range(round(duration / dt)):
        t = k * dt
        e = J_PAPER @ (0.1 * np.sin(w * t + ph)) - x
        Jh = est.J
        v = np.linalg.solve(Jh.T @ Jh + 400.0 * np.eye(n), Jh.T @ (10.0 * e))
        dtheta = v * dt
        x_new = x + J_PAPER @ dtheta
        est.update(dtheta, x_new - x)
        theta, x = theta + dtheta, x_new
        errs.append(np.linalg.norm(e) / np.sqrt(8))
    return float(np.sqrt(np.mean(np.square(errs[len(errs) // 2 :]))))


def detection_notes() -> str:
    _, _, Vt = np.linalg.svd(J_PAPER)
    n_true = Vt[-1]
    lines = [
        "**Detection on the paper's plant** (Δx = J Δθ, J of §3.1, Ĵ(0) = 100·[I; I], "
        "P(0) = I, ρ = 0.8; DLS controller, damping 20, gain 10 s⁻¹, on the estimate; "
        "target moving in the range of J; 8 s). Angle: from the true null vector to the "
        "detected span.",
        "",
        "| sampling | detector | event | time | k | angle to null |",
        "|---|---|---|---:|---:|---:|",
    ]
    for dt in (0.01, 0.033):
        for det in ("gap", "pivot"):
            est = JacobianEstimator(PAPER_PRIOR, rho=0.8, detector=det)
            _closed_loop(est, dt, 8.0)
            if not est.detections:
                lines.append(f"| {dt * 1e3:.0f} ms | {det} | none | | | |")
            for ev in est.detections:
                k = ev.directions.shape[1]
                cos = min(1.0, float(np.linalg.norm(ev.directions.T @ n_true)))
                ang = f"{np.degrees(np.arccos(cos)):.3f}°" if k else ""
                when = f"{ev.step * dt:.2f} s"
                lines.append(f"| {dt * 1e3:.0f} ms | {det} | {ev.kind} | {when} | {k} | {ang} |")
    return "\n".join(lines)


def windup_row(bench: Bench) -> str:
    J = rank_deficient_plant(8, 5, 4, seed=3)
    est = JacobianEstimator(100.0 * np.eye(8, 5), rho=0.8, detector="gap")
    t0 = time.perf_counter()
    rep = long_run(est, J, 1_000_000, seed=1)
    wall = time.perf_counter() - t0
    note = (
        f"finite: {rep.all_finite}; accepted {rep.accepted}; max d {rep.d_max:.3g}; "
        f"min d {rep.min_d:.3g}; max abs U {rep.u_max:.3g}; rich-phase error ≤ "
        f"{max(rep.rich_errors):.2e}; subspace error ≤ {max(rep.subspace_errors):.2e}; "
        f"rest accepted {rep.rest_accepted}; rank {est.rank}"
    )
    bench.add("10⁶ mixed updates (n = 5, gap), wall", wall, group="wind-up", note=note)
    return note


#: Measured once: the step work (commits 964a3ab on) and the issue-10 refactor
#: (the parts, the snapshot), each against the code before it (see against_old).
BEFORE_AFTER = (
    "**Before/after the step work** (commits 964a3ab on, against 67c75a9): n = 4, UD "
    "9.3 → 5.4 µs, UD + gap 26.6 → 14.0 µs; n = 7, UD 12.6 → 6.9 µs, UD + gap 34.5 → "
    "17.9 µs; n = 56, UD 35.7 → 33.4 µs, UD + gap 163 → 81 µs; the Panda servo's shape "
    "with its reads 41.0 → 21.5 µs (docs/notes/estimation.md)."
)
REFACTOR = (
    "**Before/after the issue-10 refactor** (the estimator as parts, detectors on a "
    "snapshot; `--against` with the package of commit b8ba864 renamed beside the "
    "current one; 101 interleaved rounds of 2 ms batches in one process, load 15–20 on "
    "2 cores, so the per-round medians are dominated by other jobs; the fastest round "
    "of each case is the steadier figure). Target: no ratio above 1.10.\n\n"
    + "\n".join(
        (
            "| shape | case | before (fastest round) | after (fastest round) "
            "| paired after/before | fastest after/before |",
            "|---|---|---:|---:|---:|---:|",
            "| n = 4 | UD | 4.8 µs | 4.8 µs | 0.883 | 0.986 |",
            "| n = 4 | UD + gap | 13.0 µs | 14.0 µs | 0.990 | 1.073 |",
            "| n = 7 | UD | 6.4 µs | 6.2 µs | 1.179 | 0.967 |",
            "| n = 7 | UD + gap | 14.9 µs | 15.8 µs | 3.515 | 1.062 |",
            "| n = 14 | UD | 16.4 µs | 16.5 µs | 0.814 | 1.006 |",
            "| n = 14 | UD + gap | 29.5 µs | 31.0 µs | 0.917 | 1.050 |",
            "| n = 28 | UD | 19.3 µs | 19.1 µs | 0.866 | 0.987 |",
            "| n = 28 | UD + gap | 34.8 µs | 35.2 µs | 1.768 | 1.013 |",
            "| n = 56 | UD | 30.1 µs | 29.6 µs | 0.806 | 0.984 |",
            "| n = 56 | UD + gap | 48.5 µs | 43.0 µs | 0.248 | 0.888 |",
            "| Panda shape, with reads | UD | 7.8 µs | 7.8 µs | 0.669 | 0.999 |",
            "| Panda shape, with reads | UD + gap | 19.3 µs | 20.1 µs | 0.750 | 1.045 |",
        )
    )
)


def against_old(path: str, rounds: int = 101) -> str:
    """Paired new/old ratios: the estimation package copied into ``path`` as
    ``old_estimation`` (imports renamed) against the current one, in many short
    interleaved rounds (2 ms batches); also the ratio of the fastest rounds, which a
    loaded machine disturbs least."""
    sys.path.insert(0, path)
    from old_estimation import JacobianEstimator as Old  # type: ignore[import-not-found]

    J7 = rank_deficient_plant(12, 7, 6, seed=12)
    J7_0 = J7 * (1.0 + 0.05 * np.random.default_rng(12).normal(size=J7.shape))
    rows = []
    for n in (4, 7, 14, 28, 56, 12):
        panda = n == 12
        J = J7 if panda else rank_deficient_plant(8, n, min(8, n), seed=n)
        J0, rho = (J7_0, 0.95) if panda else (100.0 * np.eye(8, n), 0.8)
        for label, kw in (("UD", {}), ("UD + gap", dict(detector="gap"))):
            fns = {
                who: _stepper(cls(J0, rho=rho, **kw), J, reads=panda)
                for who, cls in (("old", Old), ("new", JacobianEstimator))
            }
            t = interleaved(fns, rounds=rounds, warmup=3000, batch_s=0.002)
            shape = "Panda shape, with reads" if panda else f"n = {n}"
            old, new = min(t["old"]), min(t["new"])
            rows.append(
                f"| {shape} | {label} | {old * 1e6:.1f} µs | {new * 1e6:.1f} µs "
                f"| {paired_ratio(t['new'], t['old']):.3f} | {new / old:.3f} |"
            )
            print(rows[-1], flush=True)
    head = (
        "| shape | case | before (fastest round) | after (fastest round) "
        "| paired after/before | fastest after/before |\n|---|---|---:|---:|---:|---:|"
    )
    return head + "\n" + "\n".join(rows)


def main(argv: list[str]) -> None:
    if "--against" in argv:
        print(against_old(argv[argv.index("--against") + 1]))
        return
    load = os.getloadavg()[0]
    notes = (
        f"Load average when started: {load:.1f} on {os.cpu_count()} cores (other jobs "
        "running inflate the medians; the ratios are measured in the same process, and "
        "the cases of a group in 61 interleaved rounds of 2 ms batches: the notes give "
        "the median of the per-round ratios and the ratio of the fastest rounds). Each "
        "timed row restarts its estimator every 2048 updates. Before the issue-10 "
        "refactor (load 0.4, 21 rounds of 10 ms, 'plain' then the literal eq. 5) the "
        "paired ratios to the literal P were: n = 4: UD 0.65, UD numpy 2.03, UD + gap "
        "1.80; n = 7: 0.85, 2.03, 2.02; n = 14: UD numpy 2.05, loop 2.42, gap 3.79; "
        "n = 28: 2.13, 5.75, 3.88; n = 56: 2.44, 13.50, 4.33; Panda shape: UD 0.84, "
        "UD + gap 2.18, with the servo's reads 2.34.\n\n"
        + BEFORE_AFTER
        + "\n\n"
        + REFACTOR
        + "\n\n"
        + detection_notes()
        + "\n\n"
        + robustness_notes()
    )
    print(notes)
    bench = Bench(
        "estimator",
        "Jacobian estimator: one step, 8-row J (UD vs plain P), detection, wind-up",
        notes=notes,
    )
    step_rows(bench)
    if "--quick" not in argv:
        print(windup_row(bench))
    if "--record" in argv:
        bench.write()


if __name__ == "__main__":
    main(sys.argv[1:])
