"""Tests of orienttrack.experiments.reproduce_claims: the verdicts on the paper's claims."""

from orienttrack import metrics
from orienttrack.experiments import reproduce_claims as C
from orienttrack.experiments.components import PAPER_METHODS
from orienttrack.metrics import FilterRow


def _tables(nonsym, sym):
    keys = [m.key for m in PAPER_METHODS]
    ll = {"Non-Symmetric": dict(zip(keys, nonsym)), "Symmetric": dict(zip(keys, sym))}
    ll["All"] = {k: (ll["Non-Symmetric"][k] + ll["Symmetric"][k]) / 2 for k in keys}
    return {"loglik_grouped": ll}


U = metrics.LOG_UNIFORM_DENSITY
# keys: uniform conf reg comp cosine cosine_tempered fixed mix dropout reg_iso reg_full
NONSYM = [U, 0.0, 0.5, 1.5, -1.0, 3.0, 1.0, 0.8, 0.2, 2.5, 2.4]
SYM = [U, -1.0, -0.5, 1.0, -1.5, 2.0, -4.0, -3.0, -5.0, -6.0, -5.5]


def test_claims_verdicts_follow_the_numbers():
    rows = [FilterRow(None, 0.0, 100, 0.0, {"angle_deg": 30.0}), FilterRow(10.0, 1.0, 50, 0.5, {"angle_deg": 20.0}),
            FilterRow(100.0, 10.0, 2, 0.98, {"angle_deg": 90.0})]  # too few kept: not compared
    claims = {c["id"]: c for c in C.check_claims(_tables(NONSYM, SYM), {("comparison", "symmetric"): rows},
                                                  list(PAPER_METHODS))}
    # the uniform claim is true by construction: listed, not counted
    assert claims["uniform"]["verdict"] == "by construction" and claims["uniform"]["counted"] is False
    # the tempered cosine (an addition) is best in both rows but never ranked
    assert claims["bingham_nonsym"]["verdict"] == "agrees"
    assert claims["comparison_sym"]["verdict"] == "agrees"
    assert claims["comparison_all"]["verdict"] == "agrees"  # (1.5 + 1.0) / 2 beats (2.5 - 6) / 2
    assert claims["learned_vs_fixed"]["verdict"] == "agrees"  # 2.5 - 1.0 >= 0.3
    assert claims["bingham_family"]["verdict"] == "agrees"
    assert claims["comparison_vs_confusion"]["verdict"] == "agrees"
    assert claims["comparison_vs_cosine"]["verdict"] == "agrees"
    assert claims["sym_lower"]["verdict"] == "agrees"
    assert "Dropout" in claims["below_uniform"]["here"] and claims["below_uniform"]["verdict"] == "agrees"
    assert claims["comparison_vs_regression"]["verdict"] == "agrees"
    assert claims["thresholds"]["verdict"] == "agrees" and "30.0 -> 20.0" in claims["thresholds"]["here"]
    assert all(c["every_seed"] is None for c in claims.values())  # one seed
    assert "not counted" in C.claims_tally(list(claims.values()))
    # the reverse ordering differs
    claims2 = {c["id"]: c for c in C.check_claims(_tables(SYM, NONSYM), {}, list(PAPER_METHODS))}
    assert claims2["bingham_nonsym"]["verdict"] == "differs"
    assert claims2["sym_lower"]["verdict"] == "differs"
    assert claims2["learned_vs_fixed"]["verdict"] == "differs"


def test_learned_vs_fixed_needs_the_margin():
    nonsym = list(NONSYM)
    nonsym[9] = nonsym[6] + 0.2  # better than fixed by less than 0.3 nats
    claims = {c["id"]: c for c in C.check_claims(_tables(nonsym, SYM), {}, list(PAPER_METHODS))}
    assert claims["learned_vs_fixed"]["verdict"].startswith("partly")


def test_threshold_verdict_needs_a_monotone_curve():
    def rows(errs):
        n = 100
        return [FilterRow(None if i == 0 else float(i), float(i), n - 10 * i, 0.1 * i, {"angle_deg": e})
                for i, e in enumerate(errs)]

    falling = rows([30.0, 25.0, 25.5, 20.0])  # one rise of 0.5 deg: within the 1-degree tolerance
    bumpy = rows([30.0, 20.0, 28.0, 19.0])  # first > last, but a rise of 8 deg
    claims = {c["id"]: c for c in C.check_claims(_tables(NONSYM, SYM), {("comparison", "symmetric"): falling},
                                                  list(PAPER_METHODS))}
    assert claims["thresholds"]["verdict"] == "agrees"
    claims = {c["id"]: c for c in C.check_claims(_tables(NONSYM, SYM), {("comparison", "symmetric"): falling,
                                                                          ("comparison", "non-symmetric"): bumpy},
                                                  list(PAPER_METHODS))}
    assert claims["thresholds"]["verdict"] == "partly" and "not monotone" in claims["thresholds"]["here"]
    assert C.monotone([3.0, 3.9, 2.0], 1.0) and not C.monotone([3.0, 4.1, 2.0], 1.0)
    assert not C.monotone([3.0, 3.0], 1.0)  # flat is not falling


def test_orderings_are_checked_in_every_seed():
    good, bad = _tables(NONSYM, SYM)["loglik_grouped"], _tables(SYM, NONSYM)["loglik_grouped"]
    claims = {c["id"]: c for c in C.check_claims({"loglik_grouped": good}, {}, list(PAPER_METHODS), [good, good, bad])}
    assert claims["learned_vs_fixed"]["every_seed"] is False and "2 of 3 seeds" in claims["learned_vs_fixed"]["here"]
    claims = {c["id"]: c for c in C.check_claims({"loglik_grouped": good}, {}, list(PAPER_METHODS), [good, good])}
    assert claims["comparison_sym"]["every_seed"] is True and "every seed" in claims["comparison_sym"]["here"]
