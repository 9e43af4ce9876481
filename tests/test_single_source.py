"""Each model equation is written once: no copy of (2.30) or (2.37) outside the model package.

The gap reluctance (2.30) R_g = R_g0 + R'_g0 z / (1 + k1 z ln(k2/z)) and the Fröhlich-Kennelly core
reluctance (2.37) R_c0 / (1 − |φ|/φ_sat) are defined in ``softlanding/model/`` (numba and numpy in
``reluctance.py`` and ``saturation.py``, the sympy/CasADi form in ``symbolic.py``). Everything
else must call them. Allowed besides ``model/``: the deliberately independent scipy simulator
``sim/reference.py`` and the generated files (printed from ``model/symbolic.py``).

How it works and its limits: every source file is tokenized, its comments and string literals
(docstrings, messages; not identifier-like keys such as ``P["phi_sat"]``) are blanked, and the
remaining code text is searched for the usual spellings of the two formulas:

* (2.30): a logarithm whose argument contains ``k2`` and a division (``math.log(k2 / z)``,
  ``np.log(self.k2 / zz)``, ``sp.log(P["k2"] / z)``, ``np.log(P[:, K.P_K2] / z)``), or a
  precomputed ln k2 minus a logarithm (``p[P_LNK2] - math.log(z)``);
* (2.37): ``1 -`` followed by names, ``*`` and simple calls such as ``abs(phi)``, then ``/`` or
  ``*`` and a name ending in "sat" or "phis" (case-insensitive), e.g. ``1.0 - abs(phi) / phi_sat``,
  ``1 - np.abs(lam) / self.lambda_sat``, ``1 - s * lam / P["lambda_sat"]``,
  ``1.0 - abs(phi) * p[P_INV_PHISAT]``.

A copy written under other names (``ln(c / x)``, a saturation flux called ``ps``), spread over
several statements through intermediate variables, or split across lines is not found; the test
catches the copies that are typed the way the thesis writes them, which is how they arose.
"""

import io
import re
import tokenize
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1] / "src" / "softlanding"

#: Where the formulas may be written: the model package, the independent scipy reference and the
#: generated code.
ALLOWED = {"sim/reference.py", "design/_optimal_generated.py", "estimation/_model_generated.py"}
ALLOWED_DIRS = ("model/",)

#: Copies in the compiled simulator that the simulator's own rework removes; this list shrinks to
#: empty when that lands (then delete it). Each entry is a file that still matches today.
PENDING_SIM: set[str] = set()

_NAME = r"[\w.\[\]\"']"
GAP_DENOMINATOR = re.compile(
    r"(?i)\blog\s*\([^()\n]*k2\b[^()\n]*/"  # ln(k2 / z)
    r"|lnk2\b" + _NAME + r"*\s*-\s*[\w.]*log\s*\("
)  # ln k2 - ln z, with ln k2 precomputed
SATURATION = re.compile(
    r"(?i)\b1(?:\.0)?\s*-\s*(?:" + _NAME + r"|[ *]|\(" + _NAME + r"*\))*?"  # 1 - |phi| (abs(...) allowed)
    r"[*/]\s*" + _NAME + r"*(?:sat|phis)\b"
)  # / phi_sat or * (1/phi_sat)
PATTERNS = {"(2.30) 1 + k1 z ln(k2/z)": GAP_DENOMINATOR, "(2.37) 1 - |phi|/phi_sat": SATURATION}


_KEY = re.compile(r"""^[rbuRBU]?(["'])[A-Za-z_]\w*\1$""")


def _code_text(path: Path) -> list[str]:
    """Lines of ``path`` with comments and string literals replaced by blanks; identifier-like
    strings (parameter keys such as ``P["phi_sat"]``) are kept."""
    src = path.read_text(encoding="utf-8")
    lines = src.splitlines()
    out = [list(line) for line in lines]
    for tok in tokenize.generate_tokens(io.StringIO(src).readline):
        if tok.type == tokenize.STRING and _KEY.match(tok.string):
            continue
        if tok.type not in (tokenize.COMMENT, tokenize.STRING) and tok.type != getattr(tokenize, "FSTRING_MIDDLE", -1):
            continue
        (r0, c0), (r1, c1) = tok.start, tok.end
        for r in range(r0, r1 + 1):
            row = out[r - 1]
            a = c0 if r == r0 else 0
            b = c1 if r == r1 else len(row)
            row[a:b] = " " * (b - a)
    return ["".join(row) for row in out]


def _matches(text_lines, pattern):
    return [(k + 1, line.strip()) for k, line in enumerate(text_lines) if pattern.search(line)]


def _sources():
    for path in sorted(ROOT.rglob("*.py")):
        rel = path.relative_to(ROOT).as_posix()
        if rel in ALLOWED or rel.startswith(ALLOWED_DIRS):
            continue
        yield rel, path


def test_no_copy_of_the_gap_or_saturation_law_outside_the_model():
    found = []
    for rel, path in _sources():
        if rel in PENDING_SIM:
            continue
        lines = _code_text(path)
        for label, pattern in PATTERNS.items():
            found += [f"{rel}:{n}: {label}: {text}" for n, text in _matches(lines, pattern)]
    assert not found, "call softlanding.model instead of retyping the formula:\n" + "\n".join(found)


def test_pending_simulator_entries_still_match():
    """Every allow-listed simulator file still holds a copy (else remove it from PENDING_SIM)."""
    stale = []
    for rel in sorted(PENDING_SIM):
        path = ROOT / rel
        if not path.exists():
            stale.append(f"{rel} (no such file)")
            continue
        lines = _code_text(path)
        if not any(_matches(lines, p) for p in PATTERNS.values()):
            stale.append(rel)
    assert not stale, f"no copy left in {stale}: remove them from PENDING_SIM"


@pytest.mark.parametrize(
    "code",
    [
        "D = 1.0 + k1 * z * math.log(k2 / z)",
        "D = 1 + self.k1 * zz * np.log(self.k2 / zz)",
        "Rg = a.R_g0 + a.dR_g0 * z / (1 + a.k1 * z * ca.log(a.k2 / z))",
        "L = numpy.log(p.k2/x)",
        "D = 1.0 + P[:, K.P_K1] * z * np.log(P[:, K.P_K2] / z)",
        "invD = 1.0 / (1.0 + k1z * (p[P_LNK2] - math.log(z)))",
    ],
)
def test_the_gap_pattern_finds_the_usual_spellings(code):
    assert GAP_DENOMINATOR.search(code)


@pytest.mark.parametrize(
    "code",
    [
        "d = max(1.0 - abs(phi) / a.phi_sat, 1e-9)",
        "return self.R_c0 / (1.0 - np.abs(lam) / self.lambda_sat)",
        'Rc = P["R_c0"] / (1 - sp.Abs(phi) / P["phi_sat"])',
        'Rc = P["R_c0"] / (1 - s * lam / P["lambda_sat"])',
        "s = 1.0 - p / phis",
        "Rc = a.R_c0 / (1 - phi / a.phi_sat)",
        "d = 1.0 - abs(phi) * p[P_INV_PHISAT]",
    ],
)
def test_the_saturation_pattern_finds_the_usual_spellings(code):
    assert SATURATION.search(code)


@pytest.mark.parametrize(
    "code",
    [
        "x = math.log(v)",
        "k = np.log(k1)",
        "hi = model.lambda_sat * (1.0 - 1e-12)",
        "if np.abs(phi) >= actuator.phi_sat:",
        "y = 1.0 - t / tau",
        "phi_max = (1.0 - margin) * a.phi_sat",
        "q[P_LNK2] = math.log(p[P_K2])",
    ],
)
def test_the_patterns_leave_other_code_alone(code):
    assert not GAP_DENOMINATOR.search(code) and not SATURATION.search(code)


def test_comments_and_strings_are_not_code(tmp_path):
    f = tmp_path / "m.py"
    f.write_text('"""R_c0 / (1 - abs(phi) / phi_sat)"""\nx = 1  # math.log(k2 / z)\nmsg = f"1 - {a} / phi_sat"\n')
    lines = _code_text(f)
    assert not any(p.search(line) for p in PATTERNS.values() for line in lines)
    # parameter keys are code
    f.write_text('Rc = P["R_c0"] / (1 - sp.Abs(phi) / P["phi_sat"])\nD = 1 + P["k1"] * z * sp.log(P["k2"] / z)\n')
    lines = _code_text(f)
    assert SATURATION.search(lines[0]) and GAP_DENOMINATOR.search(lines[1])
