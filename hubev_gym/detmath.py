"""Deterministic scalar float64 math: the same bits on every x86-64 CPU, compiled or not.

Why: glibc (2.36) selects FMA/AVX2 variants of exp/log/pow/sin/cos/atan/atan2 at run time, and
numpy's ufuncs are SIMD-dispatched, so ``math.sin`` inside a numba kernel can differ in the last
bit between CPUs. These functions are ports of FDLIBM (Sun's freely distributable libm, the basis
of Java's ``StrictMath``), taken from the FreeBSD msun sources as carried by OpenLibm
(github.com/JuliaMath/openlibm, ``src/``):

========  ======================================================  ==========
function  source                                                  max error
========  ======================================================  ==========
exp       e_exp.c (FreeBSD 1.14: exp(1) returns the nearest e)    0.84 ulp
expm1     s_expm1.c                                               0.75 ulp
log       e_log.c                                                 0.81 ulp
sin, cos  s_sin.c, s_cos.c, k_sin.c, k_cos.c; e_rem_pio2.c        0.76 ulp
          (FreeBSD 1.22: Cody-Waite with a 3-part pi/2 for
          |x| < 2^20*pi/2), k_rem_pio2.c (Payne-Hanek beyond,
          so every finite x is reduced exactly)
atan      s_atan.c                                                0.79 ulp
atan2     e_atan2.c                                               1.48 ulp
tanh      s_tanh.c (via expm1)                                    2.14 ulp
hypot     e_hypot.c                                               0.86 ulp
pow       e_pow.c, with fdlibm 5.3's shortcuts only (y = +-1,     0.83 ulp
          y = 2: x*x, y = 0.5: sqrt); FreeBSD's y = 3, 4
          shortcuts x*x*x, (x*x)^2 are dropped (can exceed 1 ulp)
========  ======================================================  ==========

Max errors measured against mpmath at 60 digits (``tests/test_detmath.py``: >= 20,000 random
inputs per function over the simulator's ranges plus edge grids; maxima over a further
200,000-300,000-point sample). FDLIBM's guarantee is < 1 ulp except for atan2 (the rounding of
y/x passes into atan; Java's StrictMath.atan2, the same code, is specified within 2 ulps) and
tanh (-t/(t+2) with t = expm1(-2|x|): expm1's error plus two roundings; StrictMath.tanh: within
2.5 ulps). pow is exact for y = +-1, 2, 0.5 and for integer results that are representable.
Same coefficients, same range reductions and the same order of operations as the C sources.

Domain: all float64, special values as C99 Annex F (NaN in -> NaN out, signed zeros, overflow to
inf, gradual underflow, atan2's and pow's special cases); floating-point exceptions (flags) are
not raised on purpose. Rounding mode: round-to-nearest (the only one Python and numba use).

Determinism rule: the code uses only IEEE-754 correctly rounded operations (+ - * /, sqrt),
comparisons, ``abs``, ``math.floor``, ``math.isnan``, exact power-of-two scaling (:func:`_scalbn`)
and integer operations on the bit pattern of a double. No libm transcendental, no numpy ufunc,
no fused multiply-add: numba without ``fastmath`` emits separate ``fmul``/``fadd`` with no
``contract`` flag, which LLVM may not fuse (``tests/test_detmath.py`` checks the machine code for
``vfmadd`` and a product whose fused and unfused results differ). Reassociation is likewise off.

Word access: FDLIBM reads and writes the high/low 32-bit words of a double. Here that is an exact
bitcast float64 <-> int64: a numba ``@intrinsic`` (llvmlite ``bitcast``, free in machine code)
inside compiled code, ``struct`` in plain Python (:func:`_bits`, :func:`_float` are overloaded).
A bitcast keeps the port line-for-line checkable against the C source, which an arithmetic
rewrite (frexp/ldexp, comparisons on |x|) would not, and it costs nothing. All helpers are
``register_jitable``, so every public function's ``.py_func`` runs pure Python with the same
operations in the same order and returns the same bits as the compiled version.

Integer words are kept in int64 (never uint64: numba would turn int64 op uint64 into float64);
high words are sign-extended (``bits >> 32``), as FDLIBM's ``int32_t`` high words.

Division by zero never happens in this code (numba, like Python, raises on it); the C99 results
that FDLIBM gets from ``1/0`` or ``0/0`` are returned as constants.

Benchmark: ``python -m hubev_gym.detmath`` prints ns per call against ``math.*`` in an njit loop.
"""

from __future__ import annotations

import math
import struct

import numba
import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic, overload, register_jitable

__all__ = ["atan", "atan2", "cos", "dot", "exp", "expm1", "hypot", "log", "pow", "sin", "tanh"]

_D = struct.Struct("<d")
_Q = struct.Struct("<Q")
_SQ = struct.Struct("<q")
_MASK64 = 0xFFFFFFFFFFFFFFFF
_INF = math.inf
_NAN = math.nan

# ---------------------------------------------------------------------------------------------
# bit access


def _bits(x):
    """The IEEE-754 bit pattern of float64 ``x`` as a signed int64."""
    return _SQ.unpack(_D.pack(x))[0]


def _float(i):
    """The float64 whose bit pattern is the low 64 bits of integer ``i``."""
    return _D.unpack(_Q.pack(i & _MASK64))[0]


@intrinsic
def _bits_ir(typingctx, x):
    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.IntType(64))

    return types.int64(types.float64), codegen


@intrinsic
def _float_ir(typingctx, i):
    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.DoubleType())

    return types.float64(types.int64), codegen


@overload(_bits)
def _bits_ov(x):
    if isinstance(x, types.Float):
        return lambda x: _bits_ir(np.float64(x))
    return None


@overload(_float)
def _float_ov(i):
    if isinstance(i, types.Integer):
        return lambda i: _float_ir(np.int64(i))
    return None


@register_jitable
def _hi(x):
    """High word, sign-extended (FDLIBM's int32_t GET_HIGH_WORD)."""
    return _bits(x) >> 32


@register_jitable
def _lo(x):
    """Low word, 0 .. 2^32-1 (FDLIBM's u_int32_t GET_LOW_WORD)."""
    return _bits(x) & 0xFFFFFFFF


@register_jitable
def _words(hi, lo):
    """INSERT_WORDS: the double with high word ``hi`` and low word ``lo``."""
    return _float(((hi & 0xFFFFFFFF) << 32) | (lo & 0xFFFFFFFF))


@register_jitable
def _set_hi(x, hi):
    """SET_HIGH_WORD."""
    return _float(((hi & 0xFFFFFFFF) << 32) | (_bits(x) & 0xFFFFFFFF))


@register_jitable
def _clear_lo(x):
    """SET_LOW_WORD(x, 0): ``x`` with its 32 low mantissa bits cleared."""
    return _float(_bits(x) & -4294967296)


@register_jitable
def _scalbn(x, n):
    """x * 2^n with a single rounding (musl src/math/scalbn.c)."""
    y = x
    if n > 1023:
        y *= 8.98846567431158e307  # 2^1023
        n -= 1023
        if n > 1023:
            y *= 8.98846567431158e307
            n -= 1023
            if n > 1023:
                n = 1023
    elif n < -1022:
        # keep the final n < -53 so that the subnormal result is rounded once
        y *= 2.2250738585072014e-308 * 9007199254740992.0  # 2^-1022 * 2^53
        n += 1022 - 53
        if n < -1022:
            y *= 2.2250738585072014e-308 * 9007199254740992.0
            n += 1022 - 53
            if n < -1022:
                n = -1022
    return y * _float((0x3FF + n) << 52)


# ---------------------------------------------------------------------------------------------
# exp, expm1, log  (e_exp.c, s_expm1.c, e_log.c)

_HUGE = 1.0e300
_TINY = 1.0e-300
_O_THRESHOLD = 7.09782712893383973096e02  # 0x40862E42 FEFA39EF
_U_THRESHOLD = -7.45133219101941108420e02  # 0xC0874910 D52D3051
_LN2_HI = 6.93147180369123816490e-01  # 0x3FE62E42 FEE00000
_LN2_LO = 1.90821492927058770002e-10  # 0x3DEA39EF 35793C76
_INVLN2 = 1.44269504088896338700e00  # 0x3FF71547 652B82FE
_P1 = 1.66666666666666019037e-01  # 0x3FC55555 5555553E
_P2 = -2.77777777770155933842e-03  # 0xBF66C16C 16BEBD93
_P3 = 6.61375632143793436117e-05  # 0x3F11566A AF25DE2C
_P4 = -1.65339022054652515390e-06  # 0xBEBBBD41 C5D26BF1
_P5 = 4.13813679705723846039e-08  # 0x3E663769 72BEA4D0
_TWOM1000 = 9.33263618503218878990e-302  # 2^-1000
_TWO1023 = 8.98846567431158e307  # 2^1023


@register_jitable
def _reduce_ln2(x, hx, xsb):
    """FDLIBM's argument reduction of exp and expm1 for |x| > 0.5 ln2 (high word ``hx`` of |x|,
    sign ``xsb``): (hi, lo, k) with x = k ln2 + (hi - lo), hi exact."""
    if hx < 0x3FF0A2B2:  # and |x| < 1.5 ln2
        if xsb == 0:
            return x - _LN2_HI, _LN2_LO, 1
        return x + _LN2_HI, -_LN2_LO, -1
    k = int(_INVLN2 * x + (0.5 if xsb == 0 else -0.5))
    t = float(k)
    return x - t * _LN2_HI, t * _LN2_LO, k  # hi exact


@register_jitable
def _exp(x):
    hx = _hi(x)
    xsb = (hx >> 31) & 1
    hx &= 0x7FFFFFFF
    k = 0
    hi = 0.0
    lo = 0.0
    if hx >= 0x40862E42:  # |x| >= 709.78...
        if hx >= 0x7FF00000:
            if ((hx & 0xFFFFF) | _lo(x)) != 0:
                return x + x  # NaN
            return x if xsb == 0 else 0.0  # exp(+-inf) = inf, 0
        if x > _O_THRESHOLD:
            return _HUGE * _HUGE  # overflow
        if x < _U_THRESHOLD:
            return _TWOM1000 * _TWOM1000  # underflow
    if x == 1.0:
        return 2.718281828459045235360  # FreeBSD: the nearest double to e
    if hx > 0x3FD62E42:  # |x| > 0.5 ln2
        hi, lo, k = _reduce_ln2(x, hx, xsb)
        x = hi - lo
    elif hx < 0x3E300000:  # |x| < 2^-28
        return 1.0 + x
    t = x * x
    if k >= -1021:
        twopk = _words(0x3FF00000 + (k << 20), 0)
    else:
        twopk = _words(0x3FF00000 + ((k + 1000) << 20), 0)
    c = x - t * (_P1 + t * (_P2 + t * (_P3 + t * (_P4 + t * _P5))))
    if k == 0:
        return 1.0 - ((x * c) / (c - 2.0) - x)
    y = 1.0 - ((lo - (x * c) / (2.0 - c)) - hi)
    if k >= -1021:
        if k == 1024:
            return y * 2.0 * _TWO1023
        return y * twopk
    return y * twopk * _TWOM1000


_Q1 = -3.33333333333331316428e-02  # 0xBFA11111 111110F4
_Q2 = 1.58730158725481460165e-03  # 0x3F5A01A0 19FE5585
_Q3 = -7.93650757867487942473e-05  # 0xBF14CE19 9EAADBB7
_Q4 = 4.00821782732936239552e-06  # 0x3ED0CFCA 86E65239
_Q5 = -2.01099218183624371326e-07  # 0xBE8AFDB7 6E09C32D


@register_jitable
def _expm1(x):
    hx = _hi(x)
    xsb = hx & 0x80000000
    hx &= 0x7FFFFFFF
    if hx >= 0x4043687A:  # |x| >= 56 ln2
        if hx >= 0x40862E42:  # |x| >= 709.78...
            if hx >= 0x7FF00000:
                if ((hx & 0xFFFFF) | _lo(x)) != 0:
                    return x + x  # NaN
                return x if xsb == 0 else -1.0
            if x > _O_THRESHOLD:
                return _HUGE * _HUGE
        if xsb != 0:  # x < -56 ln2
            return _TINY - 1.0
    c = 0.0
    if hx > 0x3FD62E42:  # |x| > 0.5 ln2
        hi, lo, k = _reduce_ln2(x, hx, xsb)
        x = hi - lo
        c = (hi - x) - lo
    elif hx < 0x3C900000:  # |x| < 2^-54
        return x
    else:
        k = 0
    hfx = 0.5 * x
    hxs = x * hfx
    r1 = 1.0 + hxs * (_Q1 + hxs * (_Q2 + hxs * (_Q3 + hxs * (_Q4 + hxs * _Q5))))
    t = 3.0 - r1 * hfx
    e = hxs * ((r1 - t) / (6.0 - x * t))
    if k == 0:
        return x - (x * e - hxs)
    twopk = _words(0x3FF00000 + (k << 20), 0)
    e = x * (e - c) - c
    e -= hxs
    if k == -1:
        return 0.5 * (x - e) - 0.5
    if k == 1:
        if x < -0.25:
            return -2.0 * (e - (x + 0.5))
        return 1.0 + 2.0 * (x - e)
    if k <= -2 or k > 56:  # exp(x) - 1 suffices
        y = 1.0 - (e - x)
        if k == 1024:
            y = y * 2.0 * _TWO1023
        else:
            y = y * twopk
        return y - 1.0
    if k < 20:
        t = _words(0x3FF00000 - (0x200000 >> k), 0)  # 1 - 2^-k
        y = t - (e - x)
        y = y * twopk
    else:
        t = _words((0x3FF - k) << 20, 0)  # 2^-k
        y = x - (e + t)
        y += 1.0
        y = y * twopk
    return y


_TWO54 = 1.80143985094819840000e16
_LG1 = 6.666666666666735130e-01  # 3FE55555 55555593
_LG2 = 3.999999999940941908e-01  # 3FD99999 9997FA04
_LG3 = 2.857142874366239149e-01  # 3FD24924 94229359
_LG4 = 2.222219843214978396e-01  # 3FCC71C5 1D8E78AF
_LG5 = 1.818357216161805012e-01  # 3FC74664 96CB03DE
_LG6 = 1.531383769920937332e-01  # 3FC39A09 D078C69F
_LG7 = 1.479819860511658591e-01  # 3FC2F112 DF3E5244


@register_jitable
def _log(x):
    b = _bits(x)
    hx = b >> 32
    lx = b & 0xFFFFFFFF
    k = 0
    if hx < 0x00100000:  # x < 2^-1022
        if ((hx & 0x7FFFFFFF) | lx) == 0:
            return -_INF  # log(+-0) = -inf
        if hx < 0:
            return _NAN  # log(-#) = NaN
        k -= 54
        x *= _TWO54  # subnormal: scale up
        hx = _hi(x)
    if hx >= 0x7FF00000:
        return x + x
    k += (hx >> 20) - 1023
    hx &= 0x000FFFFF
    i = (hx + 0x95F64) & 0x100000
    x = _set_hi(x, hx | (i ^ 0x3FF00000))  # normalise x or x/2
    k += i >> 20
    f = x - 1.0
    if (0x000FFFFF & (2 + hx)) < 3:  # -2^-20 <= f < 2^-20
        if f == 0.0:
            if k == 0:
                return 0.0
            dk = float(k)
            return dk * _LN2_HI + dk * _LN2_LO
        R = f * f * (0.5 - 0.33333333333333333 * f)
        if k == 0:
            return f - R
        dk = float(k)
        return dk * _LN2_HI - ((R - dk * _LN2_LO) - f)
    s = f / (2.0 + f)
    dk = float(k)
    z = s * s
    i = hx - 0x6147A
    w = z * z
    j = 0x6B851 - hx
    t1 = w * (_LG2 + w * (_LG4 + w * _LG6))
    t2 = z * (_LG1 + w * (_LG3 + w * (_LG5 + w * _LG7)))
    i |= j
    R = t2 + t1
    if i > 0:
        hfsq = 0.5 * f * f
        if k == 0:
            return f - (hfsq - s * (hfsq + R))
        return dk * _LN2_HI - ((hfsq - (s * (hfsq + R) + dk * _LN2_LO)) - f)
    if k == 0:
        return f - s * (f - R)
    return dk * _LN2_HI - ((s * (f - R) - dk * _LN2_LO) - f)


# ---------------------------------------------------------------------------------------------
# sin, cos  (k_sin.c, k_cos.c, e_rem_pio2.c, k_rem_pio2.c, s_sin.c, s_cos.c)

_S1 = -1.66666666666666324348e-01  # 0xBFC55555 55555549
_S2 = 8.33333333332248946124e-03  # 0x3F811111 1110F8A6
_S3 = -1.98412698298579493134e-04  # 0xBF2A01A0 19C161D5
_S4 = 2.75573137070700676789e-06  # 0x3EC71DE3 57B1FE7D
_S5 = -2.50507602534068634195e-08  # 0xBE5AE5E6 8A2B9CEB
_S6 = 1.58969099521155010221e-10  # 0x3DE5D93A 5ACFD57C
_C1 = 4.16666666666666019037e-02  # 0x3FA55555 5555554C
_C2 = -1.38888888888741095749e-03  # 0xBF56C16C 16C15177
_C3 = 2.48015872894767294178e-05  # 0x3EFA01A0 19CB1590
_C4 = -2.75573143513906633035e-07  # 0xBE927E4F 809C52AD
_C5 = 2.08757232129817482790e-09  # 0x3E21EE9E BDB4B1C4
_C6 = -1.13596475577881948265e-11  # 0xBDA8FAE9 BE8838D4


@register_jitable
def _kernel_sin(x, y, iy):
    """sin(x + y) on ~[-pi/4, pi/4]; iy == 0 means y is 0."""
    z = x * x
    w = z * z
    r = _S2 + z * (_S3 + z * _S4) + z * w * (_S5 + z * _S6)
    v = z * x
    if iy == 0:
        return x + v * (_S1 + z * r)
    return x - ((z * (0.5 * y - v * r) - y) - v * _S1)


@register_jitable
def _kernel_cos(x, y):
    """cos(x + y) on ~[-pi/4, pi/4]."""
    z = x * x
    w = z * z
    r = z * (_C1 + z * (_C2 + z * _C3)) + w * w * (_C4 + z * (_C5 + z * _C6))
    hz = 0.5 * z
    w = 1.0 - hz
    return w + (((1.0 - w) - hz) + (z * r - x * y))


# 2/pi in 24-bit chunks: the 66 entries a double's exponent range needs
_IPIO2 = np.array(
    [
        0xA2F983, 0x6E4E44, 0x1529FC, 0x2757D1, 0xF534DD, 0xC0DB62,
        0x95993C, 0x439041, 0xFE5163, 0xABDEBB, 0xC561B7, 0x246E3A,
        0x424DD2, 0xE00649, 0x2EEA09, 0xD1921C, 0xFE1DEB, 0x1CB129,
        0xA73EE8, 0x8235F5, 0x2EBB44, 0x84E99C, 0x7026B4, 0x5F7E41,
        0x3991D6, 0x398353, 0x39F49C, 0x845F8B, 0xBDF928, 0x3B1FF8,
        0x97FFDE, 0x05980F, 0xEF2F11, 0x8B5A0A, 0x6D1F6D, 0x367ECF,
        0x27CB09, 0xB74F46, 0x3F669E, 0x5FEA2D, 0x7527BA, 0xC7EBE5,
        0xF17B3D, 0x0739F7, 0x8A5292, 0xEA6BFB, 0x5FB11F, 0x8D5D08,
        0x560330, 0x46FC7B, 0x6BABF0, 0xCFBC20, 0x9AF436, 0x1DA9E3,
        0x91615E, 0xE61B08, 0x659985, 0x5F14A0, 0x68408D, 0xFFD880,
        0x4D7327, 0x310606, 0x1556CA, 0x73A8C9, 0x60E27B, 0xC08C6B,
    ],
    dtype=np.int64,
)  # fmt: skip
# pi/2 in 24-bit chunks
_PIO2 = np.array(
    [
        1.57079625129699707031e00,  # 0x3FF921FB 40000000
        7.54978941586159635335e-08,  # 0x3E74442D 00000000
        5.39030252995776476554e-15,  # 0x3CF84698 80000000
        3.28200341580791294123e-22,  # 0x3B78CC51 60000000
        1.27065575308067607349e-29,  # 0x39F01B83 80000000
        1.22933308981111328932e-36,  # 0x387A2520 40000000
        2.73370053816464559624e-44,  # 0x36E38222 80000000
        2.16741683877804819444e-51,  # 0x3569F31D 00000000
    ]
)
_TWO24 = 1.67772160000000000000e07
_TWON24 = 5.96046447753906250000e-08


@register_jitable
def _rem_pio2_products(x, jx, jk, jv, f, q):
    """f[0..jx+jk]: the 24-bit chunks of 2/pi from chunk jv - jx on; q[0..jk]: the products
    q[i] = sum_j x[j] f[jx+i-j] (k_rem_pio2.c, before 'recompute')."""
    j = jv - jx
    m = jx + jk
    for i in range(m + 1):
        f[i] = 0.0 if j < 0 else float(_IPIO2[j])
        j += 1
    for i in range(jk + 1):
        fw = 0.0
        for j in range(jx + 1):
            fw += x[j] * f[jx + i - j]
        q[i] = fw


@register_jitable
def _rem_pio2_distill(q, iq, jz, q0):
    """q[0..jz] distilled into the 24-bit chunks iq[] (reversed); (z, n, ih): the fraction, the
    integer part mod 8 and the half indicator of k_rem_pio2.c."""
    i = 0
    j = jz
    z = q[jz]
    while j > 0:
        fw = float(int(_TWON24 * z))
        iq[i] = int(z - _TWO24 * fw)
        z = q[j - 1] + fw
        i += 1
        j -= 1
    z = _scalbn(z, q0)
    z -= 8.0 * math.floor(z * 0.125)  # trim off integer >= 8
    n = int(z)
    z -= float(n)
    ih = 0
    if q0 > 0:  # need iq[jz-1] to determine n
        i = iq[jz - 1] >> (24 - q0)
        n += i
        iq[jz - 1] -= i << (24 - q0)
        ih = iq[jz - 1] >> (23 - q0)
    elif q0 == 0:
        ih = iq[jz - 1] >> 23
    elif z >= 0.5:
        ih = 2
    return z, n, ih


@register_jitable
def _rem_pio2_complement(iq, jz, q0, z, ih):
    """1 - q for a fraction q > 0.5 (ih > 0): the chunks iq[0..jz-1] in place, and the returned
    fraction z when ih == 2 (k_rem_pio2.c)."""
    carry = 0
    for i in range(jz):  # 1 - q
        j = iq[i]
        if carry == 0:
            if j != 0:
                carry = 1
                iq[i] = 0x1000000 - j
        else:
            iq[i] = 0xFFFFFF - j
    if q0 == 1:
        iq[jz - 1] &= 0x7FFFFF
    elif q0 == 2:
        iq[jz - 1] &= 0x3FFFFF
    if ih == 2:
        z = 1.0 - z
        if carry != 0:
            z -= _scalbn(1.0, q0)
    return z


@register_jitable
def _rem_pio2_more_terms(x, f, q, iq, jx, jk, jv, jz):
    """For a zero fraction: the number k of terms to add when iq[jk..jz-1] are all zero (the C
    source's 'recompute'), with f and q extended by them; 0 when the result is exact as is."""
    j = 0
    for i in range(jz - 1, jk - 1, -1):
        j |= iq[i]
    if j != 0:
        return 0
    k = 1
    while iq[jk - k] == 0:
        k += 1
    for i in range(jz + 1, jz + k + 1):
        f[jx + i] = float(_IPIO2[jv + i])
        fw = 0.0
        for j in range(jx + 1):
            fw += x[j] * f[jx + i - j]
        q[i] = fw
    return k


@register_jitable
def _rem_pio2_chop(z, iq, jz, q0):
    """(jz, q0) after chopping off the zero chunks (z == 0) or breaking z into 24-bit chunks
    iq[jz], iq[jz + 1] (k_rem_pio2.c)."""
    if z == 0.0:
        jz -= 1
        q0 -= 24
        while iq[jz] == 0:
            jz -= 1
            q0 -= 24
    else:  # break z into 24-bit chunks if necessary
        z = _scalbn(z, -q0)
        if z >= _TWO24:
            fw = float(int(_TWON24 * z))
            iq[jz] = int(z - _TWO24 * fw)
            jz += 1
            q0 += 24
            iq[jz] = int(fw)
        else:
            iq[jz] = int(z)
    return jz, q0


@register_jitable
def _rem_pio2_sum(q, fq, iq, jz, q0, jp, ih):
    """(y0, y1): the chunks iq[0..jz] (scaled by 2^q0) times pi/2, summed in two pieces
    (prec = 1 of k_rem_pio2.c), negated when ih > 0."""
    fw = _scalbn(1.0, q0)
    for i in range(jz, -1, -1):
        q[i] = fw * float(iq[i])
        fw *= _TWON24
    for i in range(jz, -1, -1):  # PIo2[0..jp] * q[jz..0]
        fw = 0.0
        k = 0
        while k <= jp and k <= jz - i:
            fw += _PIO2[k] * q[i + k]
            k += 1
        fq[jz - i] = fw
    fw = 0.0
    for i in range(jz, -1, -1):
        fw += fq[i]
    y0 = fw if ih == 0 else -fw
    fw = fq[0] - fw
    for i in range(1, jz + 1):
        fw += fq[i]
    y1 = fw if ih == 0 else -fw
    return y0, y1


@register_jitable
def _kernel_rem_pio2(x, e0, nx):
    """Payne-Hanek: (n mod 8, y0, y1) with x*2^e0 - n*pi/2 = y0 + y1 (k_rem_pio2.c, prec = 1)."""
    jk = 4
    jp = jk
    jx = nx - 1
    jv = (e0 - 3) // 24 if e0 >= 3 else 0
    q0 = e0 - 24 * (jv + 1)
    f = np.zeros(20)
    q = np.zeros(20)
    fq = np.zeros(20)
    iq = np.zeros(20, dtype=np.int64)
    _rem_pio2_products(x, jx, jk, jv, f, q)
    jz = jk
    z = 0.0
    n = 0
    ih = 0
    while True:  # 'recompute' in the C source
        z, n, ih = _rem_pio2_distill(q, iq, jz, q0)
        if ih > 0:  # q > 0.5
            n += 1
            z = _rem_pio2_complement(iq, jz, q0, z, ih)
        if z == 0.0:  # recomputation needed?
            k = _rem_pio2_more_terms(x, f, q, iq, jx, jk, jv, jz)
            if k > 0:
                jz += k
                continue
        break
    jz, q0 = _rem_pio2_chop(z, iq, jz, q0)
    y0, y1 = _rem_pio2_sum(q, fq, iq, jz, q0, jp, ih)
    return n & 7, y0, y1


_INVPIO2 = 6.36619772367581382433e-01  # 0x3FE45F30 6DC9C883
_PIO2_1 = 1.57079632673412561417e00  # 0x3FF921FB 54400000
_PIO2_1T = 6.07710050650619224932e-11  # 0x3DD0B461 1A626331
_PIO2_2 = 6.07710050630396597660e-11  # 0x3DD0B461 1A600000
_PIO2_2T = 2.02226624879595063154e-21  # 0x3BA3198A 2E037073
_PIO2_3 = 2.02226624871116645580e-21  # 0x3BA3198A 2E000000
_PIO2_3T = 8.47842766036889956997e-32  # 0x397B839A 252049C1
_TOINT = 6755399441055744.0  # 0x1.8p52


@register_jitable
def _rem_pio2_small(x, n):
    """x - n*pi/2 for |n| <= 4 in two pieces (one round of pio2_1, good to 85 bits)."""
    fn = float(n)
    z = x - fn * _PIO2_1
    y0 = z - fn * _PIO2_1T
    y1 = (z - y0) - fn * _PIO2_1T
    return n, y0, y1


@register_jitable
def _rem_pio2(x):
    """(n, y0, y1) with x - n*pi/2 = y0 + y1, |y0| <~ pi/4 (e_rem_pio2.c)."""
    hx = _hi(x)
    ix = hx & 0x7FFFFFFF
    if ix <= 0x400F6A7A:  # |x| ~<= 5pi/4
        if (ix & 0xFFFFF) != 0x921FB:  # not |x| ~= pi/2 or 2pi/2 (those: medium case)
            if ix <= 0x4002D97C:  # |x| ~<= 3pi/4
                return _rem_pio2_small(x, 1 if hx > 0 else -1)
            return _rem_pio2_small(x, 2 if hx > 0 else -2)
    elif ix <= 0x401C463B:  # |x| ~<= 9pi/4
        if ix <= 0x4015FDBC:  # |x| ~<= 7pi/4
            if ix != 0x4012D97C:  # not |x| ~= 3pi/2
                return _rem_pio2_small(x, 3 if hx > 0 else -3)
        elif ix != 0x401921FB:  # not |x| ~= 4pi/2
            return _rem_pio2_small(x, 4 if hx > 0 else -4)
    if ix < 0x413921FB:  # |x| ~< 2^20*(pi/2): medium size, Cody-Waite with 3-part pi/2
        fn = x * _INVPIO2 + _TOINT
        fn = fn - _TOINT
        n = int(fn)
        r = x - fn * _PIO2_1
        w = fn * _PIO2_1T  # 1st round, good to 85 bits
        j = ix >> 20
        y0 = r - w
        i = j - ((_hi(y0) >> 20) & 0x7FF)
        if i > 16:  # 2nd round, good to 118 bits
            t = r
            w = fn * _PIO2_2
            r = t - w
            w = fn * _PIO2_2T - ((t - r) - w)
            y0 = r - w
            i = j - ((_hi(y0) >> 20) & 0x7FF)
            if i > 49:  # 3rd round, 151 bits, covers all cases
                t = r
                w = fn * _PIO2_3
                r = t - w
                w = fn * _PIO2_3T - ((t - r) - w)
                y0 = r - w
        y1 = (r - y0) - w
        return n, y0, y1
    if ix >= 0x7FF00000:  # inf or NaN
        y0 = x - x
        return 0, y0, y0
    # large: z = scalbn(|x|, ilogb(x) - 23) in three 24-bit pieces
    e0 = (ix >> 20) - 1046
    z = _words(ix - (e0 << 20), _lo(x))
    tx = np.zeros(3)
    for i in range(2):
        tx[i] = float(int(z))
        z = (z - tx[i]) * _TWO24
    tx[2] = z
    nx = 3
    while tx[nx - 1] == 0.0:
        nx -= 1
    n, y0, y1 = _kernel_rem_pio2(tx, e0, nx)
    if hx < 0:
        return -n, -y0, -y1
    return n, y0, y1


@register_jitable
def _sin(x):
    ix = _hi(x) & 0x7FFFFFFF
    if ix <= 0x3FE921FB:  # |x| ~<= pi/4
        if ix < 0x3E500000:  # |x| < 2^-26
            return x
        return _kernel_sin(x, 0.0, 0)
    if ix >= 0x7FF00000:
        return x - x  # sin(inf or NaN) is NaN
    n, y0, y1 = _rem_pio2(x)
    n &= 3
    if n == 0:
        return _kernel_sin(y0, y1, 1)
    if n == 1:
        return _kernel_cos(y0, y1)
    if n == 2:
        return -_kernel_sin(y0, y1, 1)
    return -_kernel_cos(y0, y1)


@register_jitable
def _cos(x):
    ix = _hi(x) & 0x7FFFFFFF
    if ix <= 0x3FE921FB:  # |x| ~<= pi/4
        if ix < 0x3E46A09E:  # |x| < 2^-27 * sqrt(2)
            return 1.0
        return _kernel_cos(x, 0.0)
    if ix >= 0x7FF00000:
        return x - x
    n, y0, y1 = _rem_pio2(x)
    n &= 3
    if n == 0:
        return _kernel_cos(y0, y1)
    if n == 1:
        return -_kernel_sin(y0, y1, 1)
    if n == 2:
        return -_kernel_cos(y0, y1)
    return _kernel_sin(y0, y1, 1)


# ---------------------------------------------------------------------------------------------
# atan, atan2  (s_atan.c, e_atan2.c)

_ATANHI = np.array(
    [
        4.63647609000806093515e-01,  # atan(0.5)hi 0x3FDDAC67 0561BB4F
        7.85398163397448278999e-01,  # atan(1.0)hi 0x3FE921FB 54442D18
        9.82793723247329054082e-01,  # atan(1.5)hi 0x3FEF730B D281F69B
        1.57079632679489655800e00,  # atan(inf)hi 0x3FF921FB 54442D18
    ]
)
_ATANLO = np.array(
    [
        2.26987774529616870924e-17,  # atan(0.5)lo 0x3C7A2B7F 222F65E2
        3.06161699786838301793e-17,  # atan(1.0)lo 0x3C81A626 33145C07
        1.39033110312309984516e-17,  # atan(1.5)lo 0x3C700788 7AF0CBBD
        6.12323399573676603587e-17,  # atan(inf)lo 0x3C91A626 33145C07
    ]
)
_AT0 = 3.33333333333329318027e-01  # 0x3FD55555 5555550D
_AT1 = -1.99999999998764832476e-01  # 0xBFC99999 9998EBC4
_AT2 = 1.42857142725034663711e-01  # 0x3FC24924 920083FF
_AT3 = -1.11111104054623557880e-01  # 0xBFBC71C6 FE231671
_AT4 = 9.09088713343650656196e-02  # 0x3FB745CD C54C206E
_AT5 = -7.69187620504482999495e-02  # 0xBFB3B0F2 AF749A6D
_AT6 = 6.66107313738753120669e-02  # 0x3FB10D66 A0D03D51
_AT7 = -5.83357013379057348645e-02  # 0xBFADDE2D 52DEFD9A
_AT8 = 4.97687799461593236017e-02  # 0x3FA97B4B 24760DEB
_AT9 = -3.65315727442169155270e-02  # 0xBFA2B444 2C6A6C2F
_AT10 = 1.62858201153657823623e-02  # 0x3F90AD3A E322DA11


@register_jitable
def _atan(x):
    hx = _hi(x)
    ix = hx & 0x7FFFFFFF
    if ix >= 0x44100000:  # |x| >= 2^66
        if ix > 0x7FF00000 or (ix == 0x7FF00000 and _lo(x) != 0):
            return x + x  # NaN
        if hx > 0:
            return _ATANHI[3] + _ATANLO[3]
        return -_ATANHI[3] - _ATANLO[3]
    if ix < 0x3FDC0000:  # |x| < 0.4375
        if ix < 0x3E400000:  # |x| < 2^-27
            return x
        idx = -1
    else:
        x = abs(x)
        if ix < 0x3FF30000:  # |x| < 1.1875
            if ix < 0x3FE60000:  # 7/16 <= |x| < 11/16
                idx = 0
                x = (2.0 * x - 1.0) / (2.0 + x)
            else:  # 11/16 <= |x| < 19/16
                idx = 1
                x = (x - 1.0) / (x + 1.0)
        elif ix < 0x40038000:  # |x| < 2.4375
            idx = 2
            x = (x - 1.5) / (1.0 + 1.5 * x)
        else:  # 2.4375 <= |x| < 2^66
            idx = 3
            x = -1.0 / x
    z = x * x
    w = z * z
    # odd and even parts of the sum aT[i] z^(i+1)
    s1 = z * (_AT0 + w * (_AT2 + w * (_AT4 + w * (_AT6 + w * (_AT8 + w * _AT10)))))
    s2 = w * (_AT1 + w * (_AT3 + w * (_AT5 + w * (_AT7 + w * _AT9))))
    if idx < 0:
        return x - x * (s1 + s2)
    z = _ATANHI[idx] - ((x * (s1 + s2) - _ATANLO[idx]) - x)
    return -z if hx < 0 else z


_PI_O_4 = 7.8539816339744827900e-01  # 0x3FE921FB 54442D18
_PI_O_2 = 1.5707963267948965580e00  # 0x3FF921FB 54442D18
_PI = 3.1415926535897931160e00  # 0x400921FB 54442D18
_PI_LO = 1.2246467991473531772e-16  # 0x3CA1A626 33145C07


@register_jitable
def _atan2(y, x):
    if math.isnan(x) or math.isnan(y):
        return x + y
    bx = _bits(x)
    hx = bx >> 32
    lx = bx & 0xFFFFFFFF
    ix = hx & 0x7FFFFFFF
    by = _bits(y)
    hy = by >> 32
    ly = by & 0xFFFFFFFF
    iy = hy & 0x7FFFFFFF
    if hx == 0x3FF00000 and lx == 0:
        return _atan(y)  # x = 1.0
    m = ((hy >> 31) & 1) | ((hx >> 30) & 2)  # 2*sign(x) + sign(y)
    if (iy | ly) == 0:  # y = 0
        if m == 0 or m == 1:
            return y  # atan(+-0, +anything) = +-0
        if m == 2:
            return _PI  # atan(+0, -anything) = pi
        return -_PI  # atan(-0, -anything) = -pi
    if (ix | lx) == 0:  # x = 0
        return -_PI_O_2 if hy < 0 else _PI_O_2
    if ix == 0x7FF00000:  # x = +-inf
        if iy == 0x7FF00000:
            if m == 0:
                return _PI_O_4
            if m == 1:
                return -_PI_O_4
            if m == 2:
                return 3.0 * _PI_O_4
            return -3.0 * _PI_O_4
        if m == 0:
            return 0.0
        if m == 1:
            return -0.0
        if m == 2:
            return _PI
        return -_PI
    if iy == 0x7FF00000:  # y = +-inf
        return -_PI_O_2 if hy < 0 else _PI_O_2
    k = (iy - ix) >> 20
    if k > 60:  # |y/x| > 2^60
        z = _PI_O_2 + 0.5 * _PI_LO
        m &= 1
    elif hx < 0 and k < -60:  # 0 > |y|/x > -2^-60
        z = 0.0
    else:
        z = _atan(abs(y / x))
    if m == 0:
        return z
    if m == 1:
        return -z
    if m == 2:
        return _PI - (z - _PI_LO)
    return (z - _PI_LO) - _PI


# ---------------------------------------------------------------------------------------------
# tanh, hypot  (s_tanh.c, e_hypot.c)


@register_jitable
def _tanh(x):
    jx = _hi(x)
    ix = jx & 0x7FFFFFFF
    if ix >= 0x7FF00000:  # inf or NaN
        if jx >= 0:
            return 1.0 / x + 1.0  # tanh(+inf) = 1
        return 1.0 / x - 1.0  # tanh(-inf) = -1, tanh(NaN) = NaN
    if ix < 0x40360000:  # |x| < 22
        if ix < 0x3E300000:  # |x| < 2^-28
            return x
        if ix >= 0x3FF00000:  # |x| >= 1
            t = _expm1(2.0 * abs(x))
            z = 1.0 - 2.0 / (t + 2.0)
        else:
            t = _expm1(-2.0 * abs(x))
            z = -t / (t + 2.0)
    else:  # |x| >= 22
        z = 1.0 - _TINY
    return z if jx >= 0 else -z


@register_jitable
def _hypot_medium(a, b, ha, hb):
    """sqrt(a*a + b*b) for a >= b of medium size with high words ha, hb (e_hypot.c, the exact
    products of the split a = t1 + t2)."""
    w = a - b
    if w > b:
        t1 = _words(ha, 0)
        t2 = a - t1
        return math.sqrt(t1 * t1 - (b * (-b) - t2 * (a + t1)))
    a = a + a
    y1 = _words(hb, 0)
    y2 = b - y1
    t1 = _words(ha + 0x00100000, 0)
    t2 = a - t1
    return math.sqrt(t1 * y1 - (w * (-w) - (t1 * y2 + t2 * b)))


@register_jitable
def _hypot(x, y):
    ha = _hi(x) & 0x7FFFFFFF
    hb = _hi(y) & 0x7FFFFFFF
    if hb > ha:
        a = y
        b = x
        j = ha
        ha = hb
        hb = j
    else:
        a = x
        b = y
    a = abs(a)
    b = abs(b)
    if (ha - hb) > 0x3C00000:  # a/b > 2^60
        return a + b
    k = 0
    if ha > 0x5F300000:  # a > 2^500
        if ha >= 0x7FF00000:  # inf or NaN
            # the original argument order if the result is NaN
            w = abs(x + 0.0) - abs(y + 0.0)
            if ((ha & 0xFFFFF) | _lo(a)) == 0:
                w = a
            if ((hb ^ 0x7FF00000) | _lo(b)) == 0:
                w = b
            return w
        # scale a and b by 2^-600
        ha -= 0x25800000
        hb -= 0x25800000
        k += 600
        a = _set_hi(a, ha)
        b = _set_hi(b, hb)
    if hb < 0x20B00000:  # b < 2^-500
        if hb <= 0x000FFFFF:  # subnormal b or 0
            if (hb | _lo(b)) == 0:
                return a
            t1 = _words(0x7FD00000, 0)  # 2^1022
            b *= t1
            a *= t1
            k -= 1022
        else:  # scale a and b by 2^600
            ha += 0x25800000
            hb += 0x25800000
            k -= 600
            a = _set_hi(a, ha)
            b = _set_hi(b, hb)
    w = _hypot_medium(a, b, ha, hb)  # medium size a and b
    if k != 0:
        return _words(0x3FF00000 + (k << 20), 0) * w
    return w


# ---------------------------------------------------------------------------------------------
# pow  (e_pow.c)

_BP1 = 1.5
_DP_H1 = 5.84962487220764160156e-01  # 0x3FE2B803 40000000
_DP_L1 = 1.35003920212974897128e-08  # 0x3E4CFDEB 43CFD006
_TWO53 = 9007199254740992.0
_L1 = 5.99999999999994648725e-01  # 0x3FE33333 33333303
_L2 = 4.28571428578550184252e-01  # 0x3FDB6DB6 DB6FABFF
_L3 = 3.33333329818377432918e-01  # 0x3FD55555 518F264D
_L4 = 2.72728123808534006489e-01  # 0x3FD17460 A91D4101
_L5 = 2.30660745775561754067e-01  # 0x3FCD864A 93C9DB65
_L6 = 2.06975017800338417784e-01  # 0x3FCA7E28 4A454EEF
_POW_LN2 = 6.93147180559945286227e-01  # 0x3FE62E42 FEFA39EF
_POW_LN2_H = 6.93147182464599609375e-01  # 0x3FE62E43 00000000
_POW_LN2_L = -1.90465429995776804525e-09  # 0xBE205C61 0CA86C39
_OVT = 8.0085662595372944372e-17  # -(1024 - log2(ovfl + .5ulp))
_CP = 9.61796693925975554329e-01  # 0x3FEEC709 DC3A03FD = 2/(3 ln2)
_CP_H = 9.61796700954437255859e-01  # 0x3FEEC709 E0000000
_CP_L = -7.02846165095275826516e-09  # 0xBE3E2FE0 145B01F5
_IVLN2 = 1.44269504088896338700e00  # 0x3FF71547 652B82FE
_IVLN2_H = 1.44269502162933349609e00  # 0x3FF71547 60000000
_IVLN2_L = 1.92596299112661746887e-08  # 0x3E54AE0B F85DDF44


@register_jitable
def _pow_yisint(hx, iy, ly):
    """For x < 0 (hx < 0): 0 if y is not an integer, 1 if odd, 2 if even; 0 for x >= 0."""
    yisint = 0
    if hx < 0:
        if iy >= 0x43400000:
            yisint = 2  # |y| >= 2^53: even
        elif iy >= 0x3FF00000:
            k = (iy >> 20) - 0x3FF  # exponent
            if k > 20:
                j = ly >> (52 - k)
                if (j << (52 - k)) == ly:
                    yisint = 2 - (j & 1)
            elif ly == 0:
                j = iy >> (20 - k)
                if (j << (20 - k)) == iy:
                    yisint = 2 - (j & 1)
    return yisint


@register_jitable
def _pow_special_y(x, y, hx, hy, ix, lx, iy):
    """(True, x**y) for y = +-inf, +-1, 2 and 0.5 (x >= +0), else (False, 0.0); y's low word is 0."""
    if iy == 0x7FF00000:  # y = +-inf
        if ((ix - 0x3FF00000) | lx) == 0:
            return True, 1.0  # (-1)**+-inf = 1 (C99)
        if ix >= 0x3FF00000:  # (|x| > 1)**+-inf = inf, 0
            return True, y if hy >= 0 else 0.0
        return True, -y if hy < 0 else 0.0  # (|x| < 1)**-,+inf = inf, 0
    if iy == 0x3FF00000:  # y = +-1
        if hy < 0:
            if x == 0.0:
                return True, math.copysign(_INF, x)
            return True, 1.0 / x
        return True, x
    if hy == 0x40000000:
        return True, x * x  # y = 2
    if hy == 0x3FE00000 and hx >= 0:
        return True, math.sqrt(x)  # y = 0.5, x >= +0
    return False, 0.0


@register_jitable
def _pow_special_x(ax, hx, hy, ix, yisint):
    """x**y for x = +-0, +-inf, +-1 (ax = |x|)."""
    z = ax
    if hy < 0:
        z = _INF if z == 0.0 else 1.0 / z
    if hx < 0:
        if ((ix - 0x3FF00000) | yisint) == 0:
            z = _NAN  # (-1)**non-int
        elif yisint == 1:
            z = -z  # (x < 0)**odd = -(|x|**odd)
    return z


@register_jitable
def _pow_log2_near_one(ax):
    """log2(ax) = t1 + t2 for |1 - ax| <= 2^-20, by x - x^2/2 + x^3/3 - x^4/4."""
    t = ax - 1.0  # 20 trailing zeros
    w = (t * t) * (0.5 - t * (0.3333333333333333333333 - t * 0.25))
    u = _IVLN2_H * t  # ivln2_h has 21 significant bits
    v = t * _IVLN2_L - w * _IVLN2
    t1 = _clear_lo(u + v)
    t2 = v - (t1 - u)
    return t1, t2


@register_jitable
def _pow_log2(ax, ix):
    """log2(ax) = t1 + t2 in extra precision (e_pow.c), ix the high word of ax."""
    n = 0
    if ix < 0x00100000:  # subnormal x
        ax *= _TWO53
        n -= 53
        ix = _hi(ax)
    n += (ix >> 20) - 0x3FF
    j = ix & 0x000FFFFF
    ix = j | 0x3FF00000  # normalise ix
    if j <= 0x3988E:  # |x| < sqrt(3/2)
        k = 0
    elif j < 0xBB67A:  # |x| < sqrt(3)
        k = 1
    else:
        k = 0
        n += 1
        ix -= 0x00100000
    ax = _set_hi(ax, ix)
    bp = _BP1 if k == 1 else 1.0
    dp_h = _DP_H1 if k == 1 else 0.0
    dp_l = _DP_L1 if k == 1 else 0.0
    # ss = s_h + s_l = (x - 1)/(x + 1) or (x - 1.5)/(x + 1.5)
    u = ax - bp
    v = 1.0 / (ax + bp)
    ss = u * v
    s_h = _clear_lo(ss)
    t_h = _words(((ix >> 1) | 0x20000000) + 0x00080000 + (k << 18), 0)  # ax + bp, high part
    t_l = ax - (t_h - bp)
    s_l = v * ((u - s_h * t_h) - s_h * t_l)
    # log(ax)
    s2 = ss * ss
    r = s2 * s2 * (_L1 + s2 * (_L2 + s2 * (_L3 + s2 * (_L4 + s2 * (_L5 + s2 * _L6)))))
    r += s_l * (s_h + ss)
    s2 = s_h * s_h
    t_h = _clear_lo(3.0 + s2 + r)
    t_l = r - ((t_h - 3.0) - s2)
    # u + v = ss*(1 + ...)
    u = s_h * t_h
    v = s_l * t_h + t_l * ss
    # 2/(3 log2)*(ss + ...)
    p_h = _clear_lo(u + v)
    p_l = v - (p_h - u)
    z_h = _CP_H * p_h  # cp_h + cp_l = 2/(3 log2)
    z_l = _CP_L * p_h + p_l * _CP + dp_l
    # log2(ax) = (ss + ...)*2/(3 log2) = n + dp_h + z_h + z_l
    t = float(n)
    t1 = _clear_lo(((z_h + z_l) + dp_h) + t)
    t2 = z_l - (((t1 - t) - dp_h) - z_h)
    return t1, t2


@register_jitable
def _pow_exp2(p_h, p_l, j):
    """2**(p_h + p_l), j the high word of p_h + p_l (neither overflows nor underflows here)."""
    i = j & 0x7FFFFFFF
    k = (i >> 20) - 0x3FF
    n = 0
    if i > 0x3FE00000:  # |z| > 0.5: n = [z + 0.5]
        n = j + (0x00100000 >> (k + 1))
        k = ((n & 0x7FFFFFFF) >> 20) - 0x3FF  # new k for n
        t = _words(n & ~(0x000FFFFF >> k), 0)
        n = ((n & 0x000FFFFF) | 0x00100000) >> (20 - k)
        if j < 0:
            n = -n
        p_h -= t
    t = _clear_lo(p_l + p_h)
    u = t * _POW_LN2_H
    v = (p_l - (t - p_h)) * _POW_LN2 + t * _POW_LN2_L
    z = u + v
    w = v - (z - u)
    t = z * z
    t1 = z - t * (_P1 + t * (_P2 + t * (_P3 + t * (_P4 + t * _P5))))
    r = (z * t1) / (t1 - 2.0) - (w + z * w)
    z = 1.0 - (r - z)
    j = _hi(z) + (n << 20)
    if (j >> 20) <= 0:
        return _scalbn(z, n)  # subnormal output
    return _set_hi(z, j)


@register_jitable
def _pow(x, y):
    bx = _bits(x)
    hx = bx >> 32
    lx = bx & 0xFFFFFFFF
    by = _bits(y)
    hy = by >> 32
    ly = by & 0xFFFFFFFF
    ix = hx & 0x7FFFFFFF
    iy = hy & 0x7FFFFFFF
    if (iy | ly) == 0:
        return 1.0  # x**0 = 1
    if hx == 0x3FF00000 and lx == 0:
        return 1.0  # 1**y = 1, even for NaN y
    if ix > 0x7FF00000 or (ix == 0x7FF00000 and lx != 0) or iy > 0x7FF00000 or (iy == 0x7FF00000 and ly != 0):
        return (x + 0.0) + (y + 0.0)  # NaN
    yisint = _pow_yisint(hx, iy, ly)  # 0 not an integer, 1 odd, 2 even (only needed for x < 0)
    if ly == 0:  # special y
        done, z = _pow_special_y(x, y, hx, hy, ix, lx, iy)
        if done:
            return z
    ax = abs(x)
    if lx == 0 and (ix == 0x7FF00000 or ix == 0 or ix == 0x3FF00000):  # special x: +-0, +-inf, +-1
        return _pow_special_x(ax, hx, hy, ix, yisint)
    n = 0 if hx < 0 else -1
    if (n | yisint) == 0:
        return _NAN  # (x < 0)**(non-int)
    s = 1.0  # sign of the result
    if (n | (yisint - 1)) == 0:
        s = -1.0  # (-ve)**(odd int)
    if iy > 0x41E00000:  # |y| > 2^31
        if iy > 0x43F00000:  # |y| > 2^64: must over/underflow
            if ix <= 0x3FEFFFFF:
                return _HUGE * _HUGE if hy < 0 else _TINY * _TINY
            if ix >= 0x3FF00000:
                return _HUGE * _HUGE if hy > 0 else _TINY * _TINY
        # over/underflow if x is not close to one
        if ix < 0x3FEFFFFF:
            return s * _HUGE * _HUGE if hy < 0 else s * _TINY * _TINY
        if ix > 0x3FF00000:
            return s * _HUGE * _HUGE if hy > 0 else s * _TINY * _TINY
        t1, t2 = _pow_log2_near_one(ax)
    else:
        t1, t2 = _pow_log2(ax, ix)
    return _pow_from_log2(y, t1, t2, s)


@register_jitable
def _pow_from_log2(y, t1, t2, s):
    """s * 2**(y (t1 + t2)), log2(x) = t1 + t2: the product with y split in two pieces, then
    overflow, underflow or :func:`_pow_exp2` (e_pow.c)."""
    y1 = _clear_lo(y)
    p_l = (y - y1) * t1 + y * t2
    p_h = y1 * t1
    z = p_l + p_h
    bz = _bits(z)
    j = bz >> 32
    i = bz & 0xFFFFFFFF
    if j >= 0x40900000:  # z >= 1024
        if ((j - 0x40900000) | i) != 0:
            return s * _HUGE * _HUGE  # overflow
        if p_l + _OVT > z - p_h:
            return s * _HUGE * _HUGE
    elif (j & 0x7FFFFFFF) >= 0x4090CC00:  # z <= -1075
        if (j & 0xFFFFFFFF) != 0xC090CC00 or i != 0:  # z < -1075
            return s * _TINY * _TINY  # underflow
        if p_l <= z - p_h:
            return s * _TINY * _TINY
    return s * _pow_exp2(p_h, p_l, j)


# ---------------------------------------------------------------------------------------------
# public entry points: compiled, cached, callable from njit code and from Python

_JIT = numba.njit(cache=True)


@_JIT
def exp(x: float) -> float:
    """e**x (FDLIBM e_exp.c), < 1 ulp; overflow to inf above 709.78, underflow to 0 below -745.13."""
    return _exp(x)


@_JIT
def expm1(x: float) -> float:
    """e**x - 1 (FDLIBM s_expm1.c), < 1 ulp; accurate near 0."""
    return _expm1(x)


@_JIT
def log(x: float) -> float:
    """Natural logarithm (FDLIBM e_log.c), < 1 ulp; log(+-0) = -inf, log(x < 0) = NaN."""
    return _log(x)


@_JIT
def sin(x: float) -> float:
    """sin(x) (FDLIBM s_sin.c), < 1 ulp for all finite x (Cody-Waite below 2^20*pi/2, Payne-Hanek
    above); sin(+-inf) = NaN."""
    return _sin(x)


@_JIT
def cos(x: float) -> float:
    """cos(x) (FDLIBM s_cos.c), < 1 ulp for all finite x; cos(+-inf) = NaN."""
    return _cos(x)


@_JIT
def atan(x: float) -> float:
    """Arc tangent in [-pi/2, pi/2] (FDLIBM s_atan.c), < 1 ulp."""
    return _atan(x)


@_JIT
def atan2(y: float, x: float) -> float:
    """Angle of (x, y) in [-pi, pi] (FDLIBM e_atan2.c), < 1.5 ulp (measured); C99 special cases."""
    return _atan2(y, x)


@_JIT
def tanh(x: float) -> float:
    """Hyperbolic tangent (FDLIBM s_tanh.c via expm1), 2.14 ulp max (measured, |x| < 0.55; 0.79 ulp for
    |x| >= 1)."""
    return _tanh(x)


@_JIT
def hypot(x: float, y: float) -> float:
    """sqrt(x*x + y*y) without undue overflow (FDLIBM e_hypot.c), < 1 ulp; hypot(+-inf, NaN) = inf."""
    return _hypot(x, y)


@_JIT
def pow(x: float, y: float) -> float:
    """x**y (FDLIBM e_pow.c), < 1 ulp; exact for y = +-1, 2 and 0.5 (sqrt); exact integer results
    when representable; C99 special cases (pow(x, 0) = 1, pow(1, y) = 1, (x < 0)**non-integer = NaN)."""
    return _pow(x, y)


@_JIT
def dot(a: np.ndarray, b: np.ndarray) -> float:
    """sum_i a_i b_i over 1-D arrays of one length, in index order from 0.0 (``a @ b`` calls BLAS,
    whose summation order depends on the CPU's kernel)."""
    s = 0.0
    for i in range(a.size):
        s = s + a[i] * b[i]
    return s


FUNCTIONS_1 = {"exp": exp, "expm1": expm1, "log": log, "sin": sin, "cos": cos, "atan": atan, "tanh": tanh}
"""The one-argument functions by name."""
FUNCTIONS_2 = {"atan2": atan2, "hypot": hypot, "pow": pow}
"""The two-argument functions by name."""


# ---------------------------------------------------------------------------------------------
# benchmark: python -m hubev_gym.detmath


def _libm_counterparts() -> dict:
    """The ``math`` counterpart of each function (``x ** y`` for pow), one njit wrapper each (numba
    inlines them into the timing loop)."""
    return {
        "exp": numba.njit(lambda x: math.exp(x)),
        "expm1": numba.njit(lambda x: math.expm1(x)),
        "log": numba.njit(lambda x: math.log(x)),
        "sin": numba.njit(lambda x: math.sin(x)),
        "cos": numba.njit(lambda x: math.cos(x)),
        "atan": numba.njit(lambda x: math.atan(x)),
        "tanh": numba.njit(lambda x: math.tanh(x)),
        "atan2": numba.njit(lambda y, x: math.atan2(y, x)),
        "hypot": numba.njit(lambda x, y: math.hypot(x, y)),
        "pow": numba.njit(lambda x, y: x**y),
    }


def _bench_inputs(n: int) -> tuple[dict, dict]:
    """``n`` inputs per function in the simulator's ranges: {name: xs} of the one-argument
    functions and {name: (xs, ys)} of the two-argument ones (seed 0)."""
    rng = np.random.default_rng(0)
    args1 = {
        "exp": rng.uniform(-20.0, 20.0, n),
        "expm1": rng.uniform(-2.0, 2.0, n),
        "log": 10.0 ** rng.uniform(-10.0, 10.0, n),
        "sin": rng.uniform(-100.0, 100.0, n),
        "cos": rng.uniform(-100.0, 100.0, n),
        "atan": rng.uniform(-30.0, 30.0, n),
        "tanh": rng.uniform(-5.0, 5.0, n),
    }
    args2 = {
        "atan2": (rng.uniform(-1e3, 1e3, n), rng.uniform(-1e3, 1e3, n)),
        "hypot": (rng.uniform(-1e3, 1e3, n), rng.uniform(-1e3, 1e3, n)),
        "pow": (rng.uniform(0.0, 1e3, n), rng.uniform(-5.0, 5.0, n)),
    }
    return args1, args2


def benchmark(n: int = 1_000_000, repeats: int = 5) -> dict[str, tuple[float, float]]:
    """ns per call of each function and of its ``math`` counterpart (``x ** y`` for pow) inside an
    njit loop over ``n`` inputs in the simulator's ranges, best of ``repeats``; printed as a table.
    Returns {name: (detmath_ns, libm_ns)}."""
    import time

    @numba.njit
    def loop1(f, xs):
        acc = 0.0
        for i in range(xs.size):
            acc += f(xs[i])
        return acc

    @numba.njit
    def loop2(f, xs, ys):
        acc = 0.0
        for i in range(xs.size):
            acc += f(xs[i], ys[i])
        return acc

    libm = _libm_counterparts()
    args1, args2 = _bench_inputs(n)

    def best(fn, *a):
        fn(*a)  # compile
        t = min(_timed(time.perf_counter, fn, *a) for _ in range(repeats))
        return 1e9 * t / n

    out: dict[str, tuple[float, float]] = {}
    print(f"{'function':8s} {'detmath ns':>11s} {'math ns':>9s} {'ratio':>6s}")
    for name, f in {**FUNCTIONS_1, **FUNCTIONS_2}.items():
        if name in args1:
            d, m = best(loop1, f, args1[name]), best(loop1, libm[name], args1[name])
        else:
            d, m = best(loop2, f, *args2[name]), best(loop2, libm[name], *args2[name])
        out[name] = (d, m)
        print(f"{name:8s} {d:11.1f} {m:9.1f} {d / m:6.2f}")
    return out


def _timed(clock, fn, *args):
    t0 = clock()
    fn(*args)
    return clock() - t0


if __name__ == "__main__":
    benchmark()
