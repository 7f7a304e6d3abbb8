"""The exercises' checks teach: each passes on its reference answer, says "not answered yet"
on the blank template, and recognises its typical mistakes, each with its own hint.

The mistakes an exercise lists (``exercises.mistakes``) are one half of the proof; the other
half are wrong answers written here, independently of the module, the way a student would
write them, each with the words of the hint it must get.
"""

import numpy as np
import pytest
import sympy as sp

from r50lib import exercises
from r50lib.model import r50

NAMES = exercises.names()


def test_there_are_at_least_twelve_exercises_and_two_per_chapter():
    assert len(NAMES) >= 12
    per_chapter = {c: [n for n in NAMES if exercises.chapter(n) == c] for c in exercises.CHAPTERS}
    assert set(exercises.CHAPTERS) == {"02", "03", "04", "06"}
    assert all(len(v) >= 2 for v in per_chapter.values()), per_chapter
    # In chapter order, as the notebooks ask them.
    assert [exercises.chapter(n) for n in NAMES] == sorted(exercises.chapter(n) for n in NAMES)


@pytest.mark.parametrize("name", NAMES)
def test_the_reference_answer_passes(name):
    result = exercises.check(name, exercises.solution(name))
    assert result.passed, result
    assert result.message == "correct" and result.hint == ""


@pytest.mark.parametrize("name", NAMES)
def test_the_blank_template_is_not_answered_yet(name):
    blank = (lambda u, lower, upper: None) if callable(exercises.solution(name)) else None
    result = exercises.check(name, blank)
    assert not result.passed
    assert result.message == exercises.NOT_ANSWERED
    assert result.hint                                          # the generic hint
    assert result.hint not in {m.hint for m in exercises.mistakes(name)}


@pytest.mark.parametrize("name", NAMES)
def test_every_listed_mistake_gets_its_own_hint(name):
    listed = exercises.mistakes(name)
    assert listed, f"{name} lists no mistake"
    assert len({m.hint for m in listed}) == len(listed)
    for mistake in listed:
        result = exercises.check(name, mistake.answer)
        assert not result.passed, mistake.label
        assert result.hint == mistake.hint, mistake.label
        assert result.message not in ("correct", exercises.NOT_ANSWERED)


# --- wrong answers written the way a student writes them, with the hint each must get -------

def _regulator():
    g = exercises.given("stationary_control")
    return g["x"], g["lam"], g["A"], g["B"], g["Q"], g["R"], g["K"], g["H"]


#: Bryson's rule for the exercise's maxima, by hand: the errors eta d = 5 ft, u and v 5 ft/s,
#: w (state 9, index 3 + 8) 2 ft/s, psi (index 3 + 13) 0.5 rad, the other states unweighted.
Q_bryson = np.array([1 / 25] * 5 + [0.0] * 6 + [1 / 4] + [0.0] * 4 + [4.0])
R_bryson = np.diag(1 / np.deg2rad([5.0, 5.0, 22.0, 10.0]) ** 2)


def _student_answers():
    x, lam, A, B, Q, R, K, H = _regulator()
    di = exercises.given("are_double_integrator")
    q1, q2, r = di["q1"], di["q2"], di["r"]
    P = sp.Matrix([[sp.sqrt(q1 * (q2 + 2 * sp.sqrt(q1 * r))), sp.sqrt(q1 * r)],
                   [sp.sqrt(q1 * r), sp.sqrt(r * (q2 + 2 * sp.sqrt(q1 * r)))]])
    p22_low = sp.sqrt(r * (q2 - 2 * sp.sqrt(q1 * r)))     # the root of (2,2) with p12 < 0
    hover = r50("hover")
    A_r50, B_r50 = np.asarray(hover.A), np.asarray(hover.B)
    printed = np.zeros((17, 17))
    printed[3:, 3:] = A_r50
    printed[[0, 1, 2], [3, 4, 5]] = -2.0                 # -eta I_3 on u, v, p
    no_eta = np.zeros((17, 17))
    no_eta[3:, 3:] = A_r50
    no_eta[[0, 1, 2], [3, 4, 11]] = -1.0                 # u, v, w but -1
    B_aug = np.vstack([np.zeros((3, 4)), B_r50])
    Kdot = -(Q + K * A + A.T * K - K * B * R.inv() * B.T * K)
    return [
        ("stationary_control", R.inv() * B.T * lam, "Sign error"),
        ("stationary_control", -R.inv() * B * lam, "transposed B"),
        ("min_hamiltonian", (x.T * Q * x / 2 + lam.T * A * x + lam.T * B * R.inv() * B.T * lam / 2)[0, 0],
         "sign error in the cross term"),
        ("riccati_ode", -Kdot, "Erratum 11"),
        ("riccati_ode", Kdot.subs(dict(zip(K, H, strict=True))), "misprinted with H"),
        ("hjb_sign", 1, "Erratum 11"),
        ("are_double_integrator", P.subs(r, 1), "R = r is missing"),
        ("are_double_integrator", sp.Matrix([[-sp.sqrt(q1 * r) * p22_low / r, -sp.sqrt(q1 * r)],
                                             [-sp.sqrt(q1 * r), p22_low]]), "not positive definite"),
        ("lqr_gain", P * sp.Matrix([0, 1]) / r, "A transposed B"),
        ("closed_loop_poles", np.array([0.0, 0.0]), "open loop"),
        ("closed_loop_poles", np.roots([1, -np.sqrt(3), 1]), "positive real part"),
        ("augmented_matrices", (printed, B_aug), "misprinted (erratum 1)"),
        ("augmented_matrices", (no_eta, B_aug), "eta is missing"),
        ("velocity_selector", np.eye(3, 14), "u, v, p"),
        ("velocity_selector", np.eye(14)[[1, 2, 9]], "Off by one"),
        ("integrator_poles_eta", np.roots([1, np.sqrt(3), 1]), "eta = 1"),
        ("bryson_weights", (np.diag(Q_bryson * np.array([0.25] * 3 + [1] * 14)), R_bryson), "eta is missing"),
        ("bryson_weights", (np.diag(Q_bryson), np.diag(1 / np.array([5.0, 5.0, 22.0, 10.0]) ** 2)),
         "Degrees instead of radians"),
        ("limits_radians", np.array([5, 5, 22, 10]), "Degrees instead of radians"),
        ("limits_radians", np.deg2rad([5, 5, 10, 22]), "pedal before collective"),
        ("saturation", lambda u, lo, hi: np.clip(u, -hi, hi), "two bounds"),
        ("box_minimizer", np.clip(-np.linalg.solve([[2, 1], [1, 2]], [-4, -1]), -1, 1),
         "not the minimizer over the box"),
        ("switching_time", 3.0, "not at x = 0"),
        ("switching_time", np.log(3.0), "unbounded LQR trajectory"),
    ]


@pytest.mark.parametrize(("name", "answer", "words"), _student_answers(),
                         ids=lambda v: v if isinstance(v, str) else "")
def test_a_student_s_wrong_answer_gets_the_intended_hint(name, answer, words):
    result = exercises.check(name, answer)
    assert not result.passed
    assert words in result.hint, result


def test_every_exercise_has_a_student_written_wrong_answer():
    assert {name for name, _, _ in _student_answers()} == set(NAMES)


def test_a_student_s_right_answer_passes_in_another_form():
    x, lam, A, B, Q, R, K, _ = _regulator()
    di = exercises.given("are_double_integrator")
    q1, q2, r = di["q1"], di["q2"], di["r"]
    s = sp.sqrt(q2 + 2 * sp.sqrt(q1 * r))
    P = sp.Matrix([[sp.sqrt(q1) * s, sp.sqrt(q1 * r)], [sp.sqrt(q1 * r), sp.sqrt(r) * s]])
    assert exercises.check("are_double_integrator", P).passed
    assert exercises.check("lqr_gain", sp.Matrix([[sp.sqrt(q1 / r), s / sp.sqrt(r)]])).passed
    hjb = (x.T * Q * x / 2 + lam.T * A * x - lam.T * B * R.inv() * B.T * lam / 2)[0, 0]
    assert exercises.check("min_hamiltonian", hjb).passed
    # dK/dt entry by entry is the same matrix written as Q + K A + A'K - K B R^-1 B'K, negated
    assert exercises.check("riccati_ode", -(K * A + (K * A).T + Q - K * B * (K * B * R.inv()).T)).passed
    hover = r50("hover")
    A_aug = np.zeros((17, 17))
    A_aug[3:, 3:] = hover.A
    A_aug[[0, 1, 2], [3, 4, 11]] = -2.0                       # u, v, w at indices 3 + 0, 1, 8
    assert exercises.check("augmented_matrices", (A_aug, np.vstack([np.zeros((3, 4)), hover.B]))).passed
    assert exercises.check("velocity_selector", np.eye(14)[[0, 1, 8]]).passed
    assert exercises.check("switching_time", 2).passed
    assert exercises.check("box_minimizer", [1, 0]).passed
    assert exercises.check("stationary_control", -(R.inv() * B.T) * lam).passed
    assert exercises.check("limits_radians", [np.pi / 36, np.pi / 36, 22 * np.pi / 180, np.pi / 18]).passed
    assert exercises.check("saturation", lambda u, lo, hi: np.clip(u, lo, hi)).passed
    assert exercises.check("closed_loop_poles", np.roots([1, np.sqrt(3), 1])[::-1]).passed
    assert exercises.check("hjb_sign", -1.0).passed
    assert exercises.check("bryson_weights", (np.diag(Q_bryson), R_bryson)).passed
    # eta = 2 by hand: z = -e/2 is a double integrator with q1 = 4, q2 = r = 1, so
    # K = [2, sqrt(5)] and the poles are the roots of s^2 + sqrt(5) s + 2.
    assert exercises.check("integrator_poles_eta", np.roots([1, np.sqrt(5), 2])).passed
    # The stabilizing P of the double integrator at q1 = q2 = r = 1 gives K = [1, sqrt(3)].
    assert exercises.check("closed_loop_poles", np.roots([1, np.sqrt(3), 1])).passed


@pytest.mark.parametrize("answer", ["P", 7, [[1, 2]], np.zeros((5, 5)), object(), float("nan"),
                                    lambda *a: 1 / 0])
@pytest.mark.parametrize("name", NAMES)
def test_a_wrong_kind_or_shape_fails_without_raising(name, answer):
    result = exercises.check(name, answer)
    assert not result.passed
    assert result.message not in ("correct", exercises.NOT_ANSWERED)
    assert result.hint == exercises.check(name, None).hint      # no mistake is claimed


def test_a_wrong_shape_says_so():
    assert "2 x 2" in exercises.check("riccati_ode", sp.eye(3)).message
    assert "shape (4,)" in exercises.check("limits_radians", [1.0, 2.0]).message
    assert "expected a function" in exercises.check("saturation", 3).message
    assert "raised ZeroDivisionError" in exercises.check("saturation", lambda u, lo, hi: 1 / 0).message


def test_an_unknown_name_is_refused_listing_the_exercises():
    with pytest.raises(ValueError, match="stationary_control.*switching_time.*got 'riccati'"):
        exercises.check("riccati", None)
    for f in (exercises.prompt, exercises.solution, exercises.given, exercises.mistakes,
              exercises.chapter):
        with pytest.raises(ValueError, match="name must be one of"):
            f("nope")
    with pytest.raises(TypeError, match="name must be a str"):
        exercises.check(3, None)


def test_a_result_reads_in_one_line_and_as_text():
    result = exercises.check("limits_radians", [5, 5, 22, 10])
    assert "\n" not in repr(result) and repr(result).startswith("Result(name='limits_radians', passed=False")
    assert str(result).splitlines()[1].startswith("hint: Degrees instead of radians")
    assert str(exercises.check("hjb_sign", -1)) == "hjb_sign: passed (correct)"


def test_prompts_cite_the_paper():
    for name in NAMES:
        assert "eq" in exercises.prompt(name), name


def test_given_is_fresh_on_every_call():
    g = exercises.given("bryson_weights")
    g["eta"] = 99.0
    assert exercises.given("bryson_weights")["eta"] == 0.5
    assert exercises.check("bryson_weights", exercises.solution("bryson_weights")).passed
