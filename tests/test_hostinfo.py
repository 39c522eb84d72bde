"""The host facts every benchmark JSON carries (``harness.hostinfo``)."""

from __future__ import annotations

import torch  # noqa: F401  (host_facts reads torch's kernel set only once torch is imported)

from harness.hostinfo import cpuinfo, host_facts

CPUINFO = """processor\t: 0
model name\t: AMD EPYC 9B14
flags\t\t: fpu sse4_2 avx avx2 fma avx512f avx512bw
processor\t: 1
model name\t: some other name
flags\t\t: fpu sse4_2
"""


def test_cpuinfo_reads_the_first_cpus_model_and_its_simd_flags(tmp_path):
    p = tmp_path / "cpuinfo"
    p.write_text(CPUINFO)
    assert cpuinfo(str(p)) == ("AMD EPYC 9B14", ["sse4_2", "avx", "avx2", "fma", "avx512f", "avx512bw"])
    assert cpuinfo(str(tmp_path / "absent")) == (None, [])


def test_host_facts_name_the_cores_and_torchs_kernel_set():
    facts = host_facts()
    assert isinstance(facts["cpu_count"], int) and facts["cpu_count"] >= 1
    assert isinstance(facts["cpu_simd"], list)
    assert facts["torch_cpu_capability"] in {"DEFAULT", "NO AVX", "AVX2", "AVX512", "ZVECTOR", "VSX", "SVE256"}
