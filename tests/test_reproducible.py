"""Numbers that reproduce on any x86-64 machine (docs/design.md, "Numbers that reproduce").

The episode metrics of every shipped agent and of the model-based policies on both paper
scenarios, and of the reference and one agent on two held-out draws and every other registered
id, are computed in subprocesses (``tests/episode_digest.py``)
under BLAS kernels and thread counts the machine would not pick by itself, with numpy's SIMD
loops switched off, with glibc's libm on its non-FMA code paths, and with numba compiling for a
generic x86-64; every float must be identical to the last bit (``repr``), which is stricter than
the 1e-9 the issue asks for. Before the fixed-order inference kernel, the SkylakeX kernel moved
``bc_oracle_pattern/seed0``'s motor loss on HubEV-DLC-HighMu-v0 from 22.3145 to 22.3252 kJ;
before the portable piqp build, an AVX2 CPU moved the reference's LowMu motor loss by 1.6e-4.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numba
import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
DIGEST = ROOT / "tests" / "episode_digest.py"
CLEARED = ("OPENBLAS_CORETYPE", "OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "NPY_DISABLE_CPU_FEATURES",
           "GLIBC_TUNABLES", "NUMBA_CPU_NAME", "NUMBA_CPU_FEATURES")


def _numpy_simd_off() -> str:
    """Every SIMD target numpy dispatches to on this CPU (beyond its baseline), for
    ``NPY_DISABLE_CPU_FEATURES``."""
    try:
        from numpy._core import _multiarray_umath as umath
    except ImportError:  # numpy < 2
        from numpy.core import _multiarray_umath as umath
    found = umath.__cpu_features__
    return ",".join(t for t in umath.__cpu_dispatch__ if found.get(t))


SETTINGS = {
    "blas Haswell, 1 thread": {"OPENBLAS_CORETYPE": "Haswell", "OPENBLAS_NUM_THREADS": "1"},
    "blas SkylakeX, 2 threads": {"OPENBLAS_CORETYPE": "SkylakeX", "OPENBLAS_NUM_THREADS": "2"},
    "blas Prescott, 1 thread": {"OPENBLAS_CORETYPE": "Prescott", "OPENBLAS_NUM_THREADS": "1"},
    "blas Haswell, 2 threads": {"OPENBLAS_CORETYPE": "Haswell", "OPENBLAS_NUM_THREADS": "2"},
    "numpy without SIMD": {"NPY_DISABLE_CPU_FEATURES": _numpy_simd_off()},
    "glibc libm without FMA/AVX2": {"GLIBC_TUNABLES": "glibc.cpu.hwcaps=-AVX2,-FMA,-AVX512F"},
    "numba for a generic x86-64": {"NUMBA_CPU_NAME": "generic"},
}


BLAS_CPU_FLAGS = {"Prescott": {"pni"}, "Haswell": {"avx2", "fma"},
                  "SkylakeX": {"avx512f", "avx512dq", "avx512bw", "avx512vl"}}
"""The CPU flags (``/proc/cpuinfo``) each forced OpenBLAS kernel executes: on a CPU without them
the kernel dies of an illegal instruction (SIGILL), so that setting cannot be tried there."""


def _cpu_flags() -> set[str]:
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        return set()
    line = next((ln for ln in text.splitlines() if ln.startswith("flags")), "")
    return set(line.partition(":")[2].split())


CPU_FLAGS = _cpu_flags()


def missing_flags(setting: str) -> set[str]:
    """The CPU flags that ``setting``'s BLAS kernel needs and this CPU lacks (empty: it runs)."""
    core = SETTINGS[setting].get("OPENBLAS_CORETYPE")
    return BLAS_CPU_FLAGS.get(core, set()) - CPU_FLAGS if core else set()


RUNNABLE = [name for name in SETTINGS if not missing_flags(name)]


def run_digest(extra: dict, tmp: Path, quick: bool = False) -> dict:
    env = {k: v for k, v in os.environ.items() if k not in CLEARED}
    env.update(extra, HUBEV_COMPILE_NOTICE="0", PYTHONPATH=str(ROOT))
    if "NUMBA_CPU_NAME" in extra:  # its own cache: code compiled for another CPU
        env["NUMBA_CACHE_DIR"] = str(tmp / "numba-generic")
    args = [sys.executable, str(DIGEST), *(["--quick"] if quick else [])]
    proc = subprocess.run(args, env=env, capture_output=True, text=True, timeout=900, cwd=tmp)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return json.loads(proc.stdout)


@pytest.fixture(scope="module")
def digests(tmp_path_factory):
    pytest.importorskip("stable_baselines3")
    tmp = tmp_path_factory.mktemp("digest")
    with ThreadPoolExecutor(2) as pool:
        futures = {name: pool.submit(run_digest, extra, tmp) for name, extra in
                   {"machine default": {}, **{k: SETTINGS[k] for k in RUNNABLE}}.items()}
        return {name: f.result() for name, f in futures.items()}


@pytest.mark.slow
@pytest.mark.parametrize("setting", list(SETTINGS))
def test_every_episode_is_identical_to_the_last_bit(digests, setting):
    if missing_flags(setting):
        pytest.skip(f"{setting}: this CPU lacks {', '.join(sorted(missing_flags(setting)))} "
                    "(the kernel would die of an illegal instruction)")
    base, other = digests["machine default"], digests[setting]
    assert other.keys() == base.keys()
    changed = [k for k in base if other[k] != base[k]]
    assert not changed, f"{setting}: {changed[:4]} differ, e.g. {other[changed[0]]} vs {base[changed[0]]}"


@pytest.mark.slow
def test_the_digest_covers_every_shipped_agent_on_the_compiled_path(digests):
    from agents import pretrained_dir

    base = digests["machine default"]
    shipped = {str(p.relative_to(pretrained_dir())) for p in pretrained_dir().glob("*/seed*/model.zip")}
    assert len(shipped) >= 12 and set(base["inference"]) == shipped
    assert set(base["inference"].values()) == {"numpy"}   # the fixed-order kernel, not torch
    for model in shipped:
        for env_id in ("HubEV-DLC-HighMu-v0", "HubEV-DLC-LowMu-v0"):
            ep = base[f"{model} {env_id} 0"][0]
            assert float(ep["motor_loss_kj"]) > 0 and float(ep["battery_energy_kj"]) > 0


@pytest.mark.slow
def test_the_settings_take_effect():
    """Each setting changes what it claims to, so an identical digest is not a setting ignored:
    the BLAS kernel changes a float32 matrix product, numpy's switch its float32 ``exp``, the glibc
    tunable ``math.exp`` inside numba, the numba CPU the compiled code."""
    probe = r"""
import hashlib, math, sys, numpy as np, numba
rng = np.random.default_rng(0)
a, b = rng.standard_normal((64, 256), np.float32), rng.standard_normal((256, 256), np.float32)
x = rng.uniform(-700.0, 700.0, 200_000)
x32 = rng.uniform(-80.0, 80.0, 200_000).astype(np.float32)  # numpy has SIMD float32 exp on AVX2 and AVX-512
@numba.njit
def libm(x):
    out = np.empty_like(x)
    for i in range(x.size):
        out[i] = math.exp(x[i]) + math.sin(x[i])
    return out
h = lambda arr: hashlib.sha256(np.ascontiguousarray(arr).tobytes()).hexdigest()[:12]
print(h(a @ b), h(np.exp(x32)), h(libm(x)), numba.config.CPU_NAME or "host")
"""
    def run(extra: dict) -> list[str]:
        env = {k: v for k, v in os.environ.items() if k not in CLEARED} | extra
        out = subprocess.run([sys.executable, "-c", probe], env=env, capture_output=True, text=True,
                             timeout=300, check=True)
        return out.stdout.split()

    base = run({})
    widest = next(k for k in ("blas SkylakeX, 2 threads", "blas Haswell, 1 thread", "blas Prescott, 1 thread")
                  if k in RUNNABLE)
    if widest == "blas Prescott, 1 thread":
        pytest.skip("this CPU runs no BLAS kernel but Prescott's: nothing to compare it with")
    assert run(SETTINGS[widest])[0] != run(SETTINGS["blas Prescott, 1 thread"])[0]
    assert run(SETTINGS["numpy without SIMD"])[1] != base[1]
    assert run(SETTINGS["glibc libm without FMA/AVX2"])[2] != base[2]
    assert run(SETTINGS["numba for a generic x86-64"])[3] == "generic"


def test_the_inference_kernel_has_no_fused_multiply_add():
    """The rule's "no FMA contraction", checked in the machine code numba emits for this CPU (a
    fresh compile: cached code cannot be inspected)."""
    from agents.fast_mlp import mlp_forward

    fresh = numba.njit(mlp_forward.py_func)
    one = np.zeros(1, np.int64)
    fresh(np.ones((1, 1)), np.ones(1), np.ones(1), np.array([[1, 1, 1]]), one, one, np.array([0, 1]),
          np.array([2]), np.zeros(1), np.zeros((1, 1)))
    asm = next(iter(fresh.inspect_asm().values()))
    assert "mulpd" in asm or "mulsd" in asm
    assert not re.search(r"\bvf(n)?m(add|sub)", asm)


def test_the_simulator_solves_with_the_portable_piqp_build():
    import gymnasium as gym

    import hubev_gym  # noqa: F401
    from hubev_gym.control.piqp_build import BUILD
    from hubev_gym.registry import make_policy

    env = gym.make("HubEV-DLC-LowMu-v0")
    policy = make_policy("reference", env)
    env.reset(seed=0)
    # the reference's QP with allocation.solver: piqp (its default, exact, has no piqp workspace)
    piqp_qp = policy.qp.with_solver("piqp")
    assert env.unwrapped.loop.mpc.solver_build == piqp_qp.solver_build == f"piqp.{BUILD}"
    assert policy.qp.solver_build == ""
    assert BUILD == "piqp_python"   # the build for any x86-64 CPU, not the avx2 / avx512 one
