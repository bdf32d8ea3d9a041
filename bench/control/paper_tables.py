"""``bench design --paper-tables``: recompute the paper's Kalman and closed-loop poles.

Usage: ``print(format_table(paper_tables()))`` (what ``bench design --paper-tables`` prints).

Nine rows: Table 3 (roll/pitch, yaw Kalman filters), Table 4 (altitude Kalman filter), Table 8
(two rows), Table 9 (two rows), Table 10 (two rows).  Everything is recomputed from the models as
*printed* (eq. 28-31: 2687, 220.6, -313.5 over s^2 (s + 15.36); eq. 18-19 with g = 9.81) and the
printed weights and noise values, with python-control's ``lqe``/``lqr``.

Verdict: a row is *reproduced* when every published pole matches one computed pole one-to-one
(optimal assignment) within 2 % of its magnitude, or equals it after rounding to the published
digits.  A published number is never adjusted; where a row does not reproduce, the note says what
differs and, when a single changed input reproduces the print, which one (computed here, not
asserted).

Table 8/9 labels: the paper prints the 3-weight row as "LQG" and the 4-weight row as "LQR"; the
dimensions decide the design model (docs/design.md): 3 weights = angle, rate, integral (``rigid``);
4 weights = angle, rate, motor acceleration, integral (``motor``).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

#: the printed plant numerators (eq. 28-31) and motor cut-off
PRINTED = {"roll": 2687.0, "yaw": 220.6, "altitude": -313.5, "w_m": 15.36, "g": 9.81}


@dataclass
class Row:
    """One row of the comparison (the JSON object of ``--paper-tables --json``)."""

    table: int
    row: str
    design_model: str
    weights: dict
    published: list
    computed: list
    reproduced: bool
    note: str

    def as_dict(self) -> dict:
        """Plain JSON types (``--paper-tables --json``)."""
        return asdict(self)


def _p(text: str) -> list[tuple[complex, int, int]]:
    """Parse printed poles like "-3.6 +- 4.8i, -4.4" into (value, re digits, im digits), pairs expanded."""
    out = []
    for item in text.split(","):
        item = item.strip()
        if "+-" in item:
            re_s, im_s = (x.strip() for x in item.split("+-"))
            im_s = im_s.rstrip("i").strip()
            dr = len(re_s.split(".")[1]) if "." in re_s else 0
            di = len(im_s.split(".")[1]) if "." in im_s else 0
            out += [(complex(float(re_s), float(im_s)), dr, di),
                    (complex(float(re_s), -float(im_s)), dr, di)]
        else:
            dr = len(item.split(".")[1]) if "." in item else 0
            out.append((complex(float(item), 0.0), dr, 0))
    return out


def match(published: list[tuple[complex, int, int]], computed) -> tuple[bool, list[str]]:
    """One-to-one match of published poles to computed ones; (all matched, per-pole problems)."""
    from scipy.optimize import linear_sum_assignment

    comp = np.asarray(computed, complex)
    pub = np.array([p for p, _, _ in published])
    if comp.size < pub.size:
        return False, [f"{pub.size} poles published, {comp.size} computed"]
    cost = np.abs(pub[:, None] - comp[None, :])
    rows, cols = linear_sum_assignment(cost)
    problems = []
    for r, c in zip(rows, cols):
        p, dr, di = published[r]
        z = comp[c]
        close = abs(z - p) <= 0.02 * abs(p)
        rounded = (round(z.real, dr) == round(p.real, dr)
                   and round(abs(z.imag), di) == round(abs(p.imag), di))
        if not (close or rounded):
            problems.append(f"published {_fmt(p)} vs computed {_fmt(z)}")
    return not problems, problems


def _fmt(z: complex) -> str:
    if abs(z.imag) < 1e-9:
        return f"{z.real:.4g}"
    return f"{z.real:.4g}{'+' if z.imag >= 0 else '-'}{abs(z.imag):.4g}i"


def _poles_json(poles) -> list[dict]:
    ps = sorted(np.asarray(poles, complex), key=lambda z: (round(z.real, 9), z.imag))
    return [{"re": float(z.real), "im": float(z.imag)} for z in ps]


def _pub_json(published) -> list[dict]:
    return [{"re": p.real, "im": p.imag} for p, _, _ in published]


def kalman_poles(K: float, Qw: float, R, C) -> np.ndarray:
    """eig(A - L C) of the eq. (22)-(25) filter with python-control's lqe."""
    from bench.control.design import kalman_gain

    w = PRINTED["w_m"]
    A = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, -w]])
    G = np.array([[0.0], [0.0], [K]])
    return kalman_gain(A, G, np.asarray(C, float), Qw, R)[1]


def lq_poles(design_model: str, K: float, Q, R: float = 1000.0, integrator: bool = True):
    """eig(A - B K) of the LQ servo on the printed model (``K``: printed numerator, or g)."""
    from bench.control.design import lqr_gain, servo_model

    w = PRINTED["w_m"]
    if design_model == "motor":
        A = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, -w]])
        B = np.array([[0.0], [0.0], [K]])
        C = np.array([[1.0, 0.0, 0.0]])
    else:  # rigid (K / w_m over s^2) or double integrator (g over s^2)
        b = K / w if design_model == "rigid" else K
        A = np.array([[0.0, 1.0], [0.0, 0.0]])
        B = np.array([[0.0], [b]])
        C = np.array([[1.0, 0.0]])
    Aa, Ba = servo_model(A, B, C, integrator)
    return lqr_gain(Aa, Ba, Q, R)[1]


C_ATT = [[1, 0, 0], [0, 1, 0]]
C_ALT = [[1, 0, 0], [0, 0, 1]]
R_ATT = [2.5e-4, 5e-2]
R_ALT = [3.385e-5, 0.505]

#: (table, row label, design model, weights, published poles, compute(weights) -> poles, alternative)
#: ``alternative``: (description, weights) of one changed input tried when a row does not reproduce
SPECS = [
    (3, "Roll and Pitch", "kalman eq. (22)-(23), K = 2687", {"Q": 1e-2, "R": R_ATT},
     "-14.2, -24.6 +- 24.4i", lambda w: kalman_poles(PRINTED["roll"], w["Q"], w["R"], C_ATT), None),
    (3, "Yaw", "kalman eq. (24), K = 220.6", {"Q": 1e-2, "R": R_ATT},
     "-15.2, -6.9 +- 6.7i", lambda w: kalman_poles(PRINTED["yaw"], w["Q"], w["R"], C_ATT), None),
    (4, "Altitude", "kalman eq. (25), K = -313.5, C_Z = [1 0 0; 0 0 1]", {"Q": 3e-3, "R": R_ALT},
     "-28.8, -6.9 +- 7.4i", lambda w: kalman_poles(PRINTED["altitude"], w["Q"], w["R"], C_ALT), None),
    (8, "LQG", "rigid: angle, rate, integral (3 weights; printed 'LQG')",
     {"Q": [30, 0, 800], "R": 1000}, "-3.6 +- 4.8i, -4.4",
     lambda w: lq_poles("rigid", PRINTED["roll"], w["Q"], w["R"]), None),
    (8, "LQR", "motor: angle, rate, motor acceleration, integral (4 weights; printed 'LQR')",
     {"Q": [80, 0, 0, 3000], "R": 1000}, "-4.3 +- 6.1i, -5.4, -15.6",
     lambda w: lq_poles("motor", PRINTED["roll"], w["Q"], w["R"]), None),
    (9, "LQG", "rigid: angle, rate, integral (3 weights; printed 'LQG')",
     {"Q": [40, 0, 800], "R": 1000}, "-1.1 +- 1.5i, -1.3",
     lambda w: lq_poles("rigid", PRINTED["yaw"], w["Q"], w["R"]),
     ("an integral weight of 100 instead of 800", {"Q": [40, 0, 100], "R": 1000})),
    (9, "LQR", "motor: angle, rate, motor acceleration, integral (4 weights; printed 'LQR')",
     {"Q": [40, 0, 0, 3000], "R": 1000}, "-1.1 +- 1.5i, -1.3, -15.4",
     lambda w: lq_poles("motor", PRINTED["yaw"], w["Q"], w["R"]),
     ("an integral weight of 100 instead of 3000", {"Q": [40, 0, 0, 100], "R": 1000})),
    (10, "LQG without integrator", "double integrator: position, velocity (g = 9.81)",
     {"Q": [10, 8], "R": 1000}, "-0.83 +- 0.55i",
     lambda w: lq_poles("double_integrator", PRINTED["g"], w["Q"], w["R"], integrator=False), None),
    (10, "LQG with integrator", "double integrator + integral: position, velocity, integral",
     {"Q": [13, 0, 10], "R": 1000}, "-0.7 +- 0.89i, -0.77",
     lambda w: lq_poles("double_integrator", PRINTED["g"], w["Q"], w["R"]), None),
]


def paper_tables() -> list[Row]:
    """Compute the nine rows (published vs computed, verdict, note)."""
    rows = []
    for table, label, model, weights, printed, compute, alt in SPECS:
        published = _p(printed)
        computed = compute(weights)
        ok, problems = match(published, computed)
        if ok:
            note = "reproduced"
            if table in (3, 4) and label != "Roll and Pitch":
                note += ("; the text says the Kalman poles are 'smaller than -10', but this "
                         "filter has a slower complex pair (as printed)")
        else:
            note = "not reproduced: " + "; ".join(problems)
            if alt is not None:
                desc, w2 = alt
                ok2, _ = match(published, compute(w2))
                if ok2:
                    note += (f". With {desc} (Q = diag({', '.join(f'{q:g}' for q in w2['Q'])})) "
                             f"the computed poles {', '.join(_fmt(z) for z in compute(w2))} "
                             f"match the print")
                else:
                    note += f". {desc} does not reproduce it either"
        rows.append(Row(table, label, model, weights, _pub_json(published),
                        _poles_json(computed), bool(ok), note))
    return rows


def format_table(rows: list[Row]) -> str:
    """Human table: published vs computed side by side, one verdict per row."""
    def pl(ps):
        return ", ".join(_fmt(complex(p["re"], p["im"])) for p in ps
                         if p["im"] >= 0 or abs(p["im"]) < 1e-12)

    lines = [f"{'table':<6}{'row':<24}{'published':<34}{'computed':<44}verdict"]
    for r in rows:
        lines.append(f"{r.table:<6}{r.row:<24}{pl(r.published):<34}{pl(r.computed):<44}"
                     f"{'reproduced' if r.reproduced else 'NOT reproduced'}")
    notes = [f"  Table {r.table} {r.row}: {r.note}" for r in rows if not r.reproduced
             or r.note != "reproduced"]
    if notes:
        lines += ["", "notes (complex pairs shown once, +im):"] + notes
    return "\n".join(lines)
