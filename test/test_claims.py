"""The claims registry one check at a time: each claim decides only from the runs it needs."""
import pytest

from quad_psmc.analysis.claims import CLAIMS, evaluate_claims


def _one(check, runs, gain_set='tuned'):
    out = []
    from quad_psmc.analysis.claims import ClaimContext, u_span

    def done(c, verdict, evidence, missing=()):
        out.append(dict(c, verdict=verdict, evidence=evidence, not_included=list(missing)))
    check(ClaimContext(gain_set, u_span(), runs, lambda s, k: None, done, lambda s, *k: []))
    return out


def test_registry_holds_the_papers_fifteen_claims_once_each_in_order():
    claims = evaluate_claims([], 'tuned')
    ids = [c['id'] for c in claims]
    assert len(CLAIMS) == 15 and len(ids) == 15 and len(set(ids)) == 15
    assert ids == [check.__name__.removeprefix('claim_') for check in CLAIMS]


@pytest.mark.parametrize('check', CLAIMS, ids=[c.__name__ for c in CLAIMS])
def test_each_claim_without_its_runs_is_not_tested_and_names_them(check):
    (claim,) = _one(check, [])
    assert claim['verdict'] == 'not tested'
    assert claim['not_included'], 'a claim that was not tested must say which runs it lacked'
    assert all(('not run' in m) or ('failed' in m) for m in claim['not_included'])
    assert claim['criterion']   # every claim states its criterion next to it
