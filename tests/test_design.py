"""Design tools: LQR with output weights and cross terms, circle criterion (23)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import solve_continuous_lyapunov

from controller_fmu.gains import PAPER_GAINS
from orchestrator.design.lqr import design_model, lqr_gain, output_lqr
from orchestrator.design.stability import PAPER_P, check_lyapunov, circle_criterion, find_cqlf, vertices
from plant_fmu.errors import InputError


@pytest.mark.parametrize(("q", "r"), [(1.0, 1.0), (4.0, 0.25), (1e4, 3.0)])
def test_scalar_integrator_has_the_closed_form_solution(q, r):
    # ẋ = u, J = ∫ q x² + r u²: S = √(q r), k = √(q / r)
    K, S, E = output_lqr([[0.0]], [[1.0]], [[1.0]], [[0.0]], [[q]], [[r]])
    assert S[0, 0] == pytest.approx(np.sqrt(q * r), rel=1e-10)
    assert K[0, 0] == pytest.approx(np.sqrt(q / r), rel=1e-10)


def test_feedthrough_cross_term_is_accounted_for():
    # y = x + u on ẋ = u with Q_y = 1, R = 1: J = ∫ x² + 2xu + 2u²; Riccati: S² + 2S - 1 = 0
    K, S, _ = output_lqr([[0.0]], [[1.0]], [[1.0]], [[1.0]], [[1.0]], [[1.0]])
    assert S[0, 0] == pytest.approx(np.sqrt(2) - 1, rel=1e-10)
    assert K[0, 0] == pytest.approx((S[0, 0] + 1) / 2, rel=1e-10)


def _cost(k, eta, x0, R=1.0):
    A, b, C, D = design_model()
    Qy = np.diag(eta)
    Acl = A - np.outer(b, k)
    Ccl = C - np.outer(D, k)
    Qk = Ccl.T @ Qy @ Ccl + R * np.outer(k, k)  # yᵀ Q_y y + R u² with u = -kᵀ x
    P = solve_continuous_lyapunov(Acl.T, -Qk)
    return float(x0 @ P @ x0)


def test_lqr_gain_minimises_the_cost():
    eta = [1.0, 1e-4, 1e5]
    k, S, E = lqr_gain(eta)
    assert np.all(E.real < 0)
    x0 = np.array([0.01, 0.1, 0.002, -0.2])
    best = _cost(k, eta, x0)
    assert best == pytest.approx(float(x0 @ S @ x0), rel=1e-6)
    rng = np.random.default_rng(3)
    for _ in range(20):
        assert _cost(k * (1 + 0.05 * rng.standard_normal(4)), eta, x0) > best


@pytest.mark.parametrize("name", list(PAPER_GAINS))
def test_paper_gains_pass_the_circle_criterion(name):
    res = circle_criterion(PAPER_GAINS[name])
    assert res.passed and res.hurwitz and res.margin > 0
    assert res.sector == pytest.approx((365.0, 900.0))


def test_a_destabilising_gain_fails():
    res = circle_criterion([0.0, 0.0, 0.0, 2000.0])  # pushes the wheel along its own velocity
    assert not res.passed


@pytest.mark.parametrize(
    ("call", "words"),
    [
        (lambda: lqr_gain([1.0, 0.0, 1.0]), "must be finite and > 0"),
        (lambda: lqr_gain([1.0, 1.0]), "need 3 weights"),
        (lambda: circle_criterion(PAPER_GAINS["k_comf"], sector=(900.0, 365.0)), "d_c,min < d_c,max"),
        (lambda: circle_criterion([1.0, 2.0, 3.0]), "need 4 finite gains"),
    ],
)
def test_bad_design_input_is_refused(call, words):
    with pytest.raises(InputError, match=words):
        call()


# --- common quadratic Lyapunov function ---------------------------------------------------

def test_the_paper_gains_have_a_cqlf_close_to_the_papers_P():
    res = find_cqlf(PAPER_GAINS)
    assert res.feasible and res.status == "optimal"
    assert res.check.passed and res.check.min_eig_P > 0 and res.check.margin >= 0
    # minimum-trace P on our model against (39): within 0.1 % (Frobenius; measured 0.014 %), same signs
    assert np.linalg.norm(res.P - PAPER_P) / np.linalg.norm(PAPER_P) < 1e-3
    assert np.array_equal(np.sign(res.P), np.sign(PAPER_P))


def test_the_papers_P_satisfies_24_up_to_its_rounding():
    chk = check_lyapunov(PAPER_P, PAPER_GAINS, epsilon=0.99)  # (39) is rounded to 1e-4
    assert chk.passed and chk.min_eig_P > 0
    assert max(chk.worst.values()) < -0.99


def test_vertices_are_the_six_matrices_25_to_27():
    v = vertices(PAPER_GAINS)
    assert list(v) == [f"{n}@{d}" for n in PAPER_GAINS for d in ("d_min", "d_max")]
    A_min, b, _, _ = design_model(d_c=365.0)
    A_max, _, _, _ = design_model(d_c=900.0)
    k = PAPER_GAINS["k_safe"]
    np.testing.assert_allclose(v["k_safe@d_min"], A_min - np.outer(b, k), rtol=0, atol=0)
    np.testing.assert_allclose(v["k_safe@d_max"], A_max - np.outer(b, k), rtol=0, atol=0)


def test_a_destabilising_gain_set_is_reported_infeasible():
    bad = {**PAPER_GAINS, "k_bad": np.array([0.0, 0.0, 0.0, 2000.0])}
    assert max(np.linalg.eigvals(vertices(bad)["k_bad@d_min"]).real) > 0  # not even Hurwitz
    res = find_cqlf(bad)
    assert not res.feasible and res.status == "infeasible" and res.P is None


def test_a_found_P_is_checked_independently():
    res = find_cqlf({"k_comf": PAPER_GAINS["k_comf"]})
    assert res.feasible
    # the same P does not certify a different, slower gain: the check sees it
    other = check_lyapunov(res.P, {"k": np.asarray(PAPER_GAINS["k_comf"]) * 0.2})
    assert not other.passed or other.margin < res.check.margin


@pytest.mark.parametrize(
    ("call", "words"),
    [
        (lambda: check_lyapunov(np.eye(3), PAPER_GAINS), "4×4"),
        (lambda: check_lyapunov(np.triu(np.ones((4, 4))), PAPER_GAINS), "symmetric"),
        (lambda: check_lyapunov(PAPER_P, PAPER_GAINS, epsilon=0.0), "epsilon"),
        (lambda: vertices(PAPER_GAINS, sector=(500.0, 500.0)), "d_c,min < d_c,max"),
        (lambda: find_cqlf({"k": [1.0, 2.0]}), "need 4 finite gains"),
        (lambda: find_cqlf(PAPER_GAINS, solver="NOSUCH"), "not installed"),
        (lambda: find_cqlf({}), "at least one"),
    ],
)
def test_bad_lyapunov_input_is_refused(call, words):
    with pytest.raises(InputError, match=words):
        call()
