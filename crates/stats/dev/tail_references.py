"""Reference upper-tail probabilities for the tests of laserprof_stats::dist.

Prints Rust array rows `(statistic, dof..., p)` computed with mpmath at 50 significant
digits, for F, two-sided t and chi-square at statistics whose tail is near 1e-5, 1e-50,
1e-160 and 1e-300, and near the centre. Each statistic is rounded to 6 significant digits
first and then used as the f64 the test passes, so the reference is exact for that input.

Run: python3 tail_references.py   (needs mpmath)
"""
import mpmath as mp

mp.mp.dps = 50


def f_sf(x, d1, d2):
    # P(F > x) = I_{d2/(d2 + d1 x)}(d2/2, d1/2)
    return mp.betainc(mp.mpf(d2) / 2, mp.mpf(d1) / 2, 0, d2 / (d2 + d1 * x), regularized=True)


def t_two_sided(t, nu):
    # P(|T| > t) = I_{nu/(nu + t^2)}(nu/2, 1/2)
    return mp.betainc(mp.mpf(nu) / 2, mp.mpf(1) / 2, 0, nu / (nu + t * t), regularized=True)


def chi2_sf(x, k):
    # P(X > x) = Q(k/2, x/2), the regularized upper incomplete gamma
    return mp.gammainc(mp.mpf(k) / 2, x / 2, mp.inf, regularized=True)


def at_target(sf, target, guess):
    """The statistic (rounded to 6 digits, as an f64) whose tail is near `target`."""
    log_target = mp.log(target)
    root = mp.findroot(lambda s: mp.log(sf(mp.exp(s))) - log_target, mp.log(guess))
    return float(mp.nstr(mp.exp(root), 6))


def row(name, stat, dofs, p):
    dof_text = ", ".join(f"{d:.1f}" for d in dofs)
    print(f"    // {name}\n    ({stat!r}, {dof_text}, {float(p)!r}),")


TARGETS = [mp.mpf("1e-5"), mp.mpf("1e-50"), mp.mpf("1e-160"), mp.mpf("1e-300")]

for d1, d2 in [(5, 40), (1, 10), (3, 200)]:
    print(f"// F({d1}, {d2})")
    for target, guess in zip(TARGETS, [10.0, 1e3, 1e8, 1e14]):
        x = at_target(lambda s: f_sf(s, d1, d2), target, guess if d2 < 100 else guess ** 0.25 * 10)
        row(f"betainc({d2}/2, {d1}/2, 0, {d2}/({d2} + {d1}*x), regularized=True)", x, (d1, d2),
            f_sf(mp.mpf(x), d1, d2))
    row("centre", 1.0, (d1, d2), f_sf(mp.mpf(1.0), d1, d2))

for nu in [10, 200]:
    print(f"// t({nu}), two-sided")
    for target, guess in zip(TARGETS, [10.0, 1e5, 1e16, 1e30]):
        t = at_target(lambda s: t_two_sided(s, nu), target, guess if nu < 100 else guess ** 0.1 * 3)
        row(f"betainc({nu}/2, 1/2, 0, {nu}/({nu} + t^2), regularized=True)", t, (nu,),
            t_two_sided(mp.mpf(t), nu))
    row("centre", 0.5, (nu,), t_two_sided(mp.mpf(0.5), nu))

for k in [2, 7, 300]:
    print(f"// chi-square({k})")
    for target, guess in zip(TARGETS, [25.0, 230.0, 740.0, 1380.0]):
        x = at_target(lambda s: chi2_sf(s, k), target, guess + k)
        row(f"gammainc({k}/2, x/2, inf, regularized=True)", x, (k,), chi2_sf(mp.mpf(x), k))
    row("centre", float(k), (k,), chi2_sf(mp.mpf(k), k))
