"""hubev_gym.detmath: accuracy against mpmath, C99 special values, Python == compiled bit for bit,
no FMA in the machine code, and the same bits under a generic-CPU numba and glibc's non-FMA libm."""

from __future__ import annotations

import hashlib
import json
import math
import os
import struct
import subprocess
import sys
import textwrap

import mpmath
import numba
import numpy as np
import pytest

from hubev_gym import detmath as dm

mpmath.mp.dps = 60

# Max error (ulps) allowed over the inputs below. FDLIBM guarantees < 1 ulp except for atan2 and
# tanh. Measured here (test inputs; a wider 200,000-300,000-point sample in brackets): exp 0.81
# [0.84], expm1 0.75, log 0.74 [0.81], sin 0.74 [0.76], cos 0.75 [0.75], atan 0.79 [0.75],
# hypot 0.86, pow 0.78 [0.83], atan2 1.42 [1.48], tanh 1.90 [2.14 on (0, 0.55), 1.70 on
# [0.55, 1), 0.79 on [1, 22)].
# atan2 computes atan(|y/x|): the rounding of y/x passes into the result (Java's StrictMath.atan2,
# the same fdlibm code, is specified as within 2 ulps). tanh is -t/(t+2), t = expm1(-2|x|), for
# |x| < 1: expm1's error plus two roundings (StrictMath.tanh: within 2.5 ulps; glibc lists 2 ulps).
ULP_BOUNDS = {
    "exp": 1.0,
    "expm1": 1.0,
    "log": 1.0,
    "sin": 1.0,
    "cos": 1.0,
    "atan": 1.0,
    "atan2": 2.0,
    "tanh": 2.5,
    "hypot": 1.0,
    "pow": 1.0,
}

_MP = {
    "exp": mpmath.exp,
    "expm1": mpmath.expm1,
    "log": mpmath.log,
    "sin": mpmath.sin,
    "cos": mpmath.cos,
    "atan": mpmath.atan,
    "tanh": mpmath.tanh,
    "atan2": mpmath.atan2,
    "hypot": mpmath.hypot,
    "pow": mpmath.power,
}

_DBL_MAX = mpmath.mpf(np.finfo(np.float64).max)


def _ulp_error(got: float, exact) -> float:
    """|got - exact| in units of the last place of ``exact`` (2^-1074 in the subnormal range)."""
    if exact == 0:
        return abs(got) / 2.0**-1074
    _, e = mpmath.frexp(exact)  # exact = m*2^e, 0.5 <= |m| < 1
    ulp = mpmath.ldexp(1, max(int(e) - 53, -1074))
    return float(abs(mpmath.mpf(got) - exact) / ulp)


_LOG2_10 = 3.321928094887362  # log2(10), written out: no libm call at import
_LN2 = 0.6931471805599453  # ln 2, correctly rounded


def _log_uniform(rng, lo_exp: float, hi_exp: float, n: int, signed: bool = True) -> np.ndarray:
    """|x| spread log-uniformly over about [10^lo_exp, 10^hi_exp]: a uniform mantissa in [1, 2)
    scaled by a uniform power of two, both exact. ``10.0 ** u`` would not do: where numpy has no
    SIMD loop for float64 ``power`` it calls the C library's ``pow``, whose last bit follows the
    CPU (glibc's FMA and non-FMA variants), so the inputs would differ between the environments
    that :func:`test_same_bits_across_cpus` compares."""
    exponents = rng.integers(math.floor(lo_exp * _LOG2_10), math.ceil(hi_exp * _LOG2_10), n)
    x = np.ldexp(rng.uniform(1.0, 2.0, n), exponents)
    return x * rng.choice([-1.0, 1.0], n) if signed else x


def _near(values: np.ndarray, ulps: int = 3) -> np.ndarray:
    """``values`` and their neighbours up to ``ulps`` ulps away."""
    out = [values]
    up = values.copy()
    down = values.copy()
    for _ in range(ulps):
        up = np.nextafter(up, np.inf)
        down = np.nextafter(down, -np.inf)
        out += [up, down]
    return np.concatenate(out)


_SUBNORMALS = np.array([5e-324, 1e-320, 2.2e-308, 2.2250738585072014e-308, 1e-310, 4.9e-322])


def inputs_1(name: str, rng: np.random.Generator) -> np.ndarray:
    """>= 20,000 random inputs over the simulator's ranges, then edge grids."""
    n = 20_000
    if name in ("sin", "cos"):
        k = np.arange(-64, 65, dtype=np.float64)
        big_k = np.round(rng.uniform(-(2.0**20), 2.0**20, 300))
        return np.concatenate(
            [
                rng.uniform(-100.0, 100.0, n),
                rng.uniform(-4.0, 4.0, 2000),
                _near(k * (np.pi / 2)),  # near multiples of pi/2
                _near(big_k * (np.pi / 2), 1),
                _log_uniform(rng, -300, -1, 1000),
                _log_uniform(rng, 2, 300, 1500),  # Payne-Hanek beyond 2^20*pi/2
                _SUBNORMALS,
                -_SUBNORMALS,
                [1e22, 2.0**1023, 1.7976931348623157e308, 2.0**20 * np.pi / 2, 1.0, -1.0],
            ]
        )
    if name == "atan":
        return np.concatenate(
            [
                _log_uniform(rng, -10, 6, n),
                rng.uniform(-3.0, 3.0, 4000),  # tire slips and the reduction intervals
                _near(
                    np.array([7 / 16, 11 / 16, 19 / 16, 39 / 16, 0.4375, 2.0**66, 2.0**-27]) * [[1], [-1]], 2
                ).ravel(),
                _log_uniform(rng, 6, 300, 500),
                _log_uniform(rng, -300, -10, 500),
                _SUBNORMALS,
                -_SUBNORMALS,
            ]
        )
    if name == "exp":
        return np.concatenate(
            [
                rng.uniform(-745.0, 709.0, n),
                rng.uniform(-2.0, 2.0, 3000),
                _log_uniform(rng, -20, 0, 1000),
                _near(
                    np.array(
                        [709.78, 7.09782712893383973096e02, -745.13, -7.45133219101941108420e02, -708.4]
                    ),
                    2,
                ),
                _near(np.array([0.5, 1.5]) * _LN2 * [[1], [-1]], 2).ravel(),
                [1.0, -1.0, 5e-324, -5e-324],
            ]
        )
    if name == "expm1":
        return np.concatenate(
            [
                rng.uniform(-40.0, 709.0, n),
                rng.uniform(-2.0, 2.0, 3000),
                _log_uniform(rng, -20, 0, 2000),
                _near(np.array([56 * _LN2, -56 * _LN2, 0.5 * _LN2, -0.5 * _LN2]), 2),
                _SUBNORMALS,
                -_SUBNORMALS,
                [709.78, -709.0, 1e-16],
            ]
        )
    if name == "log":
        return np.concatenate(
            [
                _log_uniform(rng, -300, 300, n, signed=False),
                1.0 + rng.uniform(-1e-3, 1e-3, 2000),
                1.0 + _log_uniform(rng, -16, -5, 1000),
                rng.uniform(0.5, 2.0, 2000),
                _near(np.array([1.0, 2.0, 0.5, np.sqrt(2), np.sqrt(0.5)]), 3),
                _SUBNORMALS,
                [1.7976931348623157e308, 2.0**-1022],
            ]
        )
    if name == "tanh":
        return np.concatenate(
            [
                rng.uniform(-25.0, 25.0, n),
                rng.uniform(-1.5, 1.5, 3000),
                _log_uniform(rng, -20, 0, 1000),
                _near(np.array([1.0, -1.0, 22.0, -22.0, 2.0**-28, -(2.0**-28)]), 2),
                _SUBNORMALS,
            ]
        )
    raise KeyError(name)


def inputs_2(name: str, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    n = 20_000
    if name == "atan2":
        y = np.concatenate(
            [rng.uniform(-1e3, 1e3, n), _log_uniform(rng, -300, 300, 3000), rng.uniform(-1, 1, 2000)]
        )
        x = np.concatenate(
            [rng.uniform(-1e3, 1e3, n), _log_uniform(rng, -300, 300, 3000), rng.uniform(-1, 1, 2000)]
        )
        return y, x
    if name == "hypot":
        a = np.concatenate([rng.uniform(-1e3, 1e3, n), _log_uniform(rng, -320, 307, 4000), _SUBNORMALS])
        b = np.concatenate([rng.uniform(-1e3, 1e3, n), _log_uniform(rng, -320, 307, 4000), _SUBNORMALS[::-1]])
        c = rng.uniform(0.5, 2.0, 2000)  # x ~ y: the second branch
        return np.concatenate([a, c, 1e300 * c]), np.concatenate(
            [b, c * rng.uniform(0.4, 1.0, 2000), 3e299 * c]
        )
    if name == "pow":
        base = rng.uniform(0.0, 1e3, n)
        expo = rng.uniform(-5.0, 5.0, n)
        b2 = _log_uniform(rng, -300, 300, 3000, signed=False)
        e2 = rng.uniform(-1.0, 1.0, 3000)
        b3 = -np.round(rng.uniform(0.0, 50.0, 2000))  # negative bases with integer exponents
        e3 = np.round(rng.uniform(-10.0, 10.0, 2000))
        b4 = 1.0 + rng.uniform(-1e-7, 1e-7, 1000)  # near 1 with huge exponents
        e4 = rng.uniform(-1e9, 1e9, 1000)
        b5 = rng.uniform(0.0, 1e3, 1500)
        e5 = rng.choice([2.0, 0.5, 1.5, 3.0, 4.0, -2.0, -0.5, 2.5, -1.5], 1500)
        b6 = np.array([2.0, 10.0, 3.0, 7.0, 0.5, 1e-300, 1e300, 5e-324, 2.0])
        e6 = np.array([-1074.0, 22.0, 33.0, 18.0, 1074.0, 1.01, -1.01, 0.5, 1023.5])
        return np.concatenate([base, b2, b3, b4, b5, b6]), np.concatenate([expo, e2, e3, e4, e5, e6])
    raise KeyError(name)


@numba.njit
def _map1(f, xs):
    out = np.empty_like(xs)
    for i in range(xs.size):
        out[i] = f(xs[i])
    return out


@numba.njit
def _map2(f, xs, ys):
    out = np.empty_like(xs)
    for i in range(xs.size):
        out[i] = f(xs[i], ys[i])
    return out


def _max_ulps(name, got, exact_args):
    mp = _MP[name]
    worst, where = 0.0, None
    for g, args in zip(got, exact_args, strict=True):
        try:
            exact = mp(*[mpmath.mpf(float(a)) for a in args])
        except ZeroDivisionError:  # pow(0, y < 0): a pole
            assert math.isinf(g), (name, args, g)
            continue
        if abs(exact) > _DBL_MAX:  # overflow: must be inf
            assert math.isinf(g), (name, args, g)
            continue
        err = _ulp_error(float(g), exact)
        if err > worst:
            worst, where = err, args
    return worst, where


@pytest.mark.parametrize("name", sorted(dm.FUNCTIONS_1))
def test_accuracy_1(name):
    xs = inputs_1(name, np.random.default_rng(20240601))
    got = _map1(dm.FUNCTIONS_1[name], xs)
    worst, where = _max_ulps(name, got, [(x,) for x in xs])
    print(f"{name}: max {worst:.3f} ulp at {where} over {xs.size} inputs")
    assert worst <= ULP_BOUNDS[name], (name, worst, where)


@pytest.mark.parametrize("name", sorted(dm.FUNCTIONS_2))
def test_accuracy_2(name):
    a, b = inputs_2(name, np.random.default_rng(20240602))
    got = _map2(dm.FUNCTIONS_2[name], a, b)
    worst, where = _max_ulps(name, got, list(zip(a, b, strict=True)))
    print(f"{name}: max {worst:.3f} ulp at {where} over {a.size} inputs")
    assert worst <= ULP_BOUNDS[name], (name, worst, where)


def test_pow_exact_cases():
    """pow is exact where the result is representable: integer powers, squares, square roots."""
    for b in range(-30, 31):
        for e in range(0, 12):
            assert dm.pow(float(b), float(e)) == float(b**e), (b, e)
    rng = np.random.default_rng(3)
    for x in rng.uniform(0.0, 1e3, 2000):
        assert dm.pow(x, 2.0) == x * x
        assert dm.pow(x, 0.5) == math.sqrt(x)
        assert dm.pow(x, 1.0) == x
        assert dm.pow(x, -1.0) == 1.0 / x
    for k in range(-1074, 1024):
        assert dm.pow(2.0, float(k)) == math.ldexp(1.0, k)


# ---------------------------------------------------------------------------------------------
# special values: C99 Annex F, via Python's math where it returns a value

_INF = math.inf
_NAN = math.nan
_SPECIAL_1 = [
    0.0,
    -0.0,
    _INF,
    -_INF,
    _NAN,
    1e308,
    -1e308,
    1.7976931348623157e308,
    5e-324,
    -5e-324,
    1e-310,
    1.0,
    -1.0,
]
_SPECIAL_2 = _SPECIAL_1 + [2.0, -2.0, 0.5, -0.5, 3.0, -3.0, 1.5, 1e300, -1e300]

# C99 results where Python's math raises (domain error -> NaN, pole/overflow -> inf)
_C99_OVERRIDES = {
    ("log", 0.0): -_INF,
    ("exp", 1e308): _INF,
    ("exp", 1.7976931348623157e308): _INF,
    ("expm1", 1e308): _INF,
    ("expm1", 1.7976931348623157e308): _INF,
}


def _c99(name, args):
    try:
        return getattr(math, name)(*args)
    except ValueError:
        if name == "pow" and args[0] == 0.0 and args[1] < 0:  # pole: +-inf
            odd = args[1] == int(args[1]) and int(args[1]) % 2 == 1 if math.isfinite(args[1]) else False
            return math.copysign(_INF, args[0]) if odd else _INF
        if (name, *args) in _C99_OVERRIDES:
            return _C99_OVERRIDES[(name, *args)]
        return _NAN
    except OverflowError:
        if (name, *args) in _C99_OVERRIDES:
            return _C99_OVERRIDES[(name, *args)]
        if name == "pow":
            x, y = args
            neg = x < 0 and y == int(y) and int(y) % 2 == 1
            return -_INF if neg else _INF
        return _INF


def _same(a: float, b: float, args) -> bool:
    """Exact (sign of zero included, NaN by isnan) where the result is special or an argument is
    (NaN, inf, 0); otherwise, between two libms, within the accuracy bound."""
    if math.isnan(a) or math.isnan(b):
        return math.isnan(a) and math.isnan(b)
    special = not all(math.isfinite(v) and v != 0.0 for v in (*args, b))
    if special or not math.isfinite(a):
        return a == b and math.copysign(1.0, a) == math.copysign(1.0, b)
    return abs(a - b) <= 2 * math.ulp(b)


def test_special_values():
    bad = []
    for name, f in dm.FUNCTIONS_1.items():
        for x in _SPECIAL_1:
            want = _C99_OVERRIDES.get((name, x), None)
            want = _c99(name, (x,)) if want is None else want
            for impl in (f, f.py_func):
                got = impl(x)
                if not _same(got, want, (x,)):
                    bad.append((name, x, got, want))
    for name, f in dm.FUNCTIONS_2.items():
        for x in _SPECIAL_2:
            for y in _SPECIAL_2:
                want = _c99(name, (x, y))
                for impl in (f, f.py_func):
                    got = impl(x, y)
                    if not _same(got, want, (x, y)):
                        bad.append((name, x, y, got, want))
    assert not bad, bad[:20]


def test_special_values_explicit():
    assert dm.hypot(_INF, _NAN) == _INF and dm.hypot(_NAN, -_INF) == _INF
    assert math.isnan(dm.hypot(_NAN, 1.0))
    assert dm.atan2(0.0, -0.0) == math.pi and dm.atan2(-0.0, -0.0) == -math.pi
    assert math.copysign(1.0, dm.atan2(-0.0, 0.0)) == -1.0
    assert dm.atan2(_INF, -_INF) == 3 * math.pi / 4 and dm.atan2(-_INF, _INF) == -math.pi / 4
    assert dm.pow(_NAN, 0.0) == 1.0 and dm.pow(1.0, _NAN) == 1.0 and dm.pow(-1.0, _INF) == 1.0
    assert math.isnan(dm.pow(-2.0, 0.5)) and dm.pow(-0.0, -3.0) == -_INF and dm.pow(0.0, -0.5) == _INF
    assert dm.exp(-746.0) == 0.0 and dm.exp(710.0) == _INF and 0.0 < dm.exp(-745.0) < 1e-320
    assert dm.tanh(-_INF) == -1.0 and math.copysign(1.0, dm.tanh(-0.0)) == -1.0
    assert dm.expm1(-_INF) == -1.0 and dm.log(_INF) == _INF and math.isnan(dm.log(-_INF))


# ---------------------------------------------------------------------------------------------
# Python == compiled; no FMA


def _bits(a: np.ndarray) -> np.ndarray:
    a = np.asarray(a, dtype=np.float64).copy()
    a[np.isnan(a)] = np.nan  # one NaN pattern
    return a.view(np.uint64)


def test_py_func_matches_compiled():
    rng = np.random.default_rng(7)
    for name, f in dm.FUNCTIONS_1.items():
        xs = inputs_1(name, rng)
        xs = np.concatenate([rng.choice(xs, 1500), _SPECIAL_1])
        compiled = _map1(f, xs)
        py = np.array([f.py_func(float(x)) for x in xs])
        assert np.array_equal(_bits(compiled), _bits(py)), name
    for name, f in dm.FUNCTIONS_2.items():
        a, b = inputs_2(name, rng)
        idx = rng.integers(0, a.size, 1500)
        a, b = a[idx], b[idx]
        compiled = _map2(f, a, b)
        py = np.array([f.py_func(float(x), float(y)) for x, y in zip(a, b, strict=True)])
        assert np.array_equal(_bits(compiled), _bits(py)), name


@numba.njit
def _mul_add(a, b, c):
    return a * b + c


@pytest.mark.slow
def test_no_fma_contraction():
    """numba without fastmath does not fuse a*b + c: with FMA, (1+2^-30)(1-2^-30) - 1 = -2^-60."""
    a, b = 1.0 + 2.0**-30, 1.0 - 2.0**-30
    assert _mul_add(a, b, -1.0) == 0.0
    for name, f in {**dm.FUNCTIONS_1, **dm.FUNCTIONS_2}.items():
        fresh = numba.njit(f.py_func)  # uncached: numba cannot show cached machine code
        fresh(*(0.5,) * (1 if name in dm.FUNCTIONS_1 else 2))
        asm = fresh.inspect_asm(fresh.signatures[0]).lower()
        assert "mulsd" in asm, name  # the scalar SSE/AVX multiply is there ...
        assert "vfmadd" not in asm and "vfmsub" not in asm and "vfnmadd" not in asm, name  # ... fused never


# ---------------------------------------------------------------------------------------------
# determinism across CPUs

_HASH_SCRIPT = textwrap.dedent(
    """
    import hashlib, json, math, sys
    import numba, numpy as np
    sys.path.insert(0, sys.argv[1])
    from tests.test_detmath import inputs_1, inputs_2
    from hubev_gym import detmath as dm

    @numba.njit
    def map1(f, xs):
        out = np.empty_like(xs)
        for i in range(xs.size):
            out[i] = f(xs[i])
        return out

    @numba.njit
    def map2(f, xs, ys):
        out = np.empty_like(xs)
        for i in range(xs.size):
            out[i] = f(xs[i], ys[i])
        return out

    @numba.njit
    def libm1(code, xs):
        out = np.empty_like(xs)
        for i in range(xs.size):
            x = xs[i]
            if code == 0:
                out[i] = math.exp(x)
            elif code == 1:
                out[i] = math.expm1(x)
            elif code == 2:
                out[i] = math.log(x) if x > 0 else 0.0
            elif code == 3:
                out[i] = math.sin(x)
            elif code == 4:
                out[i] = math.cos(x)
            elif code == 5:
                out[i] = math.atan(x)
            else:
                out[i] = math.tanh(x)
        return out

    @numba.njit
    def libm2(code, xs, ys):
        out = np.empty_like(xs)
        for i in range(xs.size):
            if code == 0:
                out[i] = math.atan2(xs[i], ys[i])
            elif code == 1:
                out[i] = math.hypot(xs[i], ys[i])
            else:
                out[i] = xs[i] ** ys[i]
        return out

    def h(a):
        return hashlib.sha256(np.ascontiguousarray(a, dtype=np.float64).tobytes()).hexdigest()

    res = {"detmath": {}, "libm": {}}
    for code, (name, f) in enumerate(dm.FUNCTIONS_1.items()):
        xs = inputs_1(name, np.random.default_rng(11))
        res["detmath"][name] = h(map1(f, xs))
        res["libm"][name] = h(libm1(code, xs))
    for code, (name, f) in enumerate(dm.FUNCTIONS_2.items()):
        a, b = inputs_2(name, np.random.default_rng(12))
        res["detmath"][name] = h(map2(f, a, b))
        res["libm"][name] = h(libm2(code, a, b))
    print(json.dumps(res))
    """
)


def _cpu_has_fma() -> bool:
    try:
        with open("/proc/cpuinfo") as fh:
            flags = fh.read()
    except OSError:
        return False
    return " fma " in flags and " avx2 " in flags


@pytest.mark.slow
def test_same_bits_across_cpus(tmp_path):
    """sha256 of every function's outputs on fixed inputs (the accuracy test's generators, ~25,000
    per function) under (a) the default environment, (b) ``NUMBA_CPU_NAME=generic`` (numba
    compiles for a plain x86-64: no AVX, no FMA) and (c) ``GLIBC_TUNABLES=glibc.cpu.hwcaps=-AVX2,-FMA``
    (glibc's non-FMA libm variants): detmath's hashes must be identical.

    The same script hashes ``math.*`` / ``x ** y`` inside an njit loop, to show the test can fail:
    measured on this machine (Xeon with AVX-512/FMA, glibc 2.36), (c) changes the libm hashes of
    exp, expm1, sin, cos, atan, tanh, atan2 and pow (log and hypot happen to agree on these
    inputs), while (b) changes none (LLVM's math calls go to the same ifunc-selected glibc
    routines). On a CPU without FMA, (a) and (c) are the same and that check is skipped.
    """
    repo = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    base = dict(os.environ, HUBEV_COMPILE_NOTICE="0", PYTHONPATH=repo)
    base.pop("GLIBC_TUNABLES", None)
    base.pop("NUMBA_CPU_NAME", None)
    base.pop("NUMBA_CPU_FEATURES", None)
    cache_host, cache_generic = str(tmp_path / "host"), str(tmp_path / "generic")
    envs = {
        "default": dict(base, NUMBA_CACHE_DIR=cache_host),
        "generic": dict(base, NUMBA_CACHE_DIR=cache_generic, NUMBA_CPU_NAME="generic"),
        "nofma": dict(base, NUMBA_CACHE_DIR=cache_host, GLIBC_TUNABLES="glibc.cpu.hwcaps=-AVX2,-FMA"),
    }

    def start(env):
        return subprocess.Popen(
            [sys.executable, "-c", _HASH_SCRIPT, repo],
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )

    def finish(p):
        out, err = p.communicate(timeout=120)
        assert p.returncode == 0, err
        return json.loads(out.strip().splitlines()[-1])

    # (a) and (b) compile in parallel; (c) reuses (a)'s cache: the same machine code, another libm
    pa, pb = start(envs["default"]), start(envs["generic"])
    res = {"default": finish(pa), "generic": finish(pb)}
    res["nofma"] = finish(start(envs["nofma"]))

    for key in ("generic", "nofma"):
        assert res[key]["detmath"] == res["default"]["detmath"], key
    if _cpu_has_fma():
        changed = [n for n in res["default"]["libm"] if res["nofma"]["libm"][n] != res["default"]["libm"][n]]
        generic = [
            n for n in res["default"]["libm"] if res["generic"]["libm"][n] != res["default"]["libm"][n]
        ]
        print("libm bits changed by (c) glibc without FMA:", changed, "by (b) generic numba:", generic)
        assert changed, "glibc's non-FMA libm gave the same bits: the test could not have failed"


def test_hash_is_of_float64_bytes():
    h = hashlib.sha256(np.array([1.0]).tobytes()).hexdigest()
    assert h == hashlib.sha256(struct.pack("<d", 1.0)).hexdigest()


def test_constants_match_their_hex_words():
    """Every coefficient's decimal literal rounds to the bit pattern in its comment (the FDLIBM
    hex words), and the 2/pi table is 2/pi."""
    import re

    src = open(dm.__file__).read()
    pat = re.compile(
        r"^\s*(?:_\w+ = )?(-?[0-9.]+e[-+]?\d+),?\s+#.*?(?:0x)?([0-9A-Fa-f]{8}),? (?:0x)?([0-9A-Fa-f]{8})"
    )
    checked = 0
    for line in src.splitlines():
        m = pat.match(line)
        if m:
            value, hi, lo = float(m.group(1)), int(m.group(2), 16), int(m.group(3), 16)
            assert struct.unpack("<Q", struct.pack("<d", abs(value)))[0] == ((hi & 0x7FFFFFFF) << 32) | lo, (
                line
            )
            assert (value < 0) == bool(hi >> 31), line
            checked += 1
    assert checked >= 70, checked
    with mpmath.workdps(600):
        two_over_pi = mpmath.mpf(2) / mpmath.pi
        frac = sum(mpmath.mpf(int(c)) * mpmath.mpf(2) ** (-24 * (i + 1)) for i, c in enumerate(dm._IPIO2))
        assert abs(frac - two_over_pi) < mpmath.mpf(2) ** (-24 * dm._IPIO2.size)


@numba.njit
def _tire_like(alpha, kappa):
    # direct global calls from another kernel, as the plant will make them
    return dm.sin(1.3 * dm.atan(alpha)) * dm.cos(kappa) + dm.exp(-dm.hypot(alpha, kappa)) + dm.pow(kappa, 1.5)


def test_callable_from_other_kernels():
    for a, k in [(0.1, 0.2), (-0.3, 0.05), (2.0, 0.9)]:
        want = dm.sin.py_func(1.3 * dm.atan.py_func(a)) * dm.cos.py_func(k)
        want = want + dm.exp.py_func(-dm.hypot.py_func(a, k))
        want = want + dm.pow.py_func(k, 1.5)
        assert _tire_like(a, k) == want
